"""The floors of docs (architecture): a module imports only from its own floor or below, and the named rules."""

from __future__ import annotations

import ast
from pathlib import Path

import afdsc

PACKAGE = Path(afdsc.__file__).parent

# floor of each module (sub-packages by their prefix); the command and the experiment sit on top
FLOORS = {
    "afdsc._core": 0, "afdsc.checks": 0,
    "afdsc.references": 1, "afdsc.maps": 1, "afdsc.protocol": 1, "afdsc.metrics": 1, "afdsc.plots": 1,
    "afdsc.log_mcap": 1, "afdsc.mission_plots": 1,
    "afdsc.sim": 2, "afdsc.planning": 2, "afdsc.robot_io": 2,
    "afdsc.loop": 3, "afdsc.emulator": 3, "afdsc.emulator_process": 3,
    "afdsc.mission": 4, "afdsc.bench": 4, "afdsc.campaign": 4, "afdsc.tuning": 4, "afdsc.montecarlo": 4,
    "afdsc.campaign_plots": 4, "afdsc.simloop": 4,
    "afdsc.cli": 5,
}


def floor_of(module: str) -> int:
    best = None
    for prefix, floor in FLOORS.items():
        if module == prefix or module.startswith(prefix + "."):
            if best is None or len(prefix) > len(best[0]):
                best = (prefix, floor)
    assert best is not None, f"{module} has no floor: add it to FLOORS (and to the architecture page)"
    return best[1]


def imports_of(path: Path):
    """afdsc modules a file imports; `from afdsc import x` counts as afdsc.x."""
    found = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.ImportFrom) and node.module and node.module.split(".")[0] == "afdsc":
            if node.module == "afdsc":
                # a submodule counts as itself; a re-exported core name (Controller, plan, ...) as floor 0
                for a in node.names:
                    is_module = (PACKAGE / f"{a.name}.py").exists() or (PACKAGE / a.name).is_dir()
                    found.add(f"afdsc.{a.name}" if is_module else "afdsc")
            else:
                found.add(node.module)
        elif isinstance(node, ast.Import):
            found.update(a.name for a in node.names if a.name.split(".")[0] == "afdsc")
    return found


def modules():
    for path in sorted(PACKAGE.rglob("*.py")):
        parts = path.relative_to(PACKAGE).with_suffix("").parts
        if parts[-1] == "__init__":
            parts = parts[:-1]
        yield ".".join(("afdsc",) + parts), path


def test_no_module_imports_from_a_floor_above_it():
    violations = []
    for module, path in modules():
        if module == "afdsc":  # __init__ only re-exports
            continue
        own = floor_of(module)
        for imported in imports_of(path):
            if imported != "afdsc":  # `import afdsc` reaches floor 0 through the re-exports
                if floor_of(imported) > own:
                    violations.append(f"{module} (floor {own}) imports {imported} (floor {floor_of(imported)})")
    assert not violations, "\n".join(violations)


def test_named_rules():
    imports = {module: imports_of(path) for module, path in modules()}
    # the emulator is an independent peer of the host's link
    assert not any(i.startswith("afdsc.robot_io") for i in imports["afdsc.emulator"])
    # the simulator never reaches for the link, the experiment or the command
    for module, found in imports.items():
        if module.startswith("afdsc.sim"):
            assert not any(i.split(".")[1:2] in (["robot_io"], ["mission"], ["cli"]) for i in found), module
    # the sinks import nothing above floor 1
    for sink in ("afdsc.plots", "afdsc.log_mcap"):
        assert all(floor_of(i) <= 1 for i in imports[sink] if i != "afdsc"), sink


def test_protocol_does_no_io():
    source = (PACKAGE / "protocol.py").read_text(encoding="utf-8")
    tree = ast.parse(source)
    names = {a.name for n in ast.walk(tree) if isinstance(n, (ast.Import, ast.ImportFrom)) for a in n.names}
    modules_imported = {n.module for n in ast.walk(tree) if isinstance(n, ast.ImportFrom)} | names
    for io_module in ("serial", "socket", "os", "threading", "select"):
        assert io_module not in modules_imported, f"protocol.py imports {io_module}"
