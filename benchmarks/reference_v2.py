"""An afdsc controller on the clean-room contract-v2 plant (tests/reference_v2), seeds vectorised, one table.

The plant was written from the spec alone (see the top of tests/reference_v2/plant.py for its modelling choices),
so this is a check of the project's controller against a plant the project did not write.

Run (from the repository root, after ``maturin develop --release``):

    python benchmarks/reference_v2.py --controller default --scenario paper-a --seeds 0-9
    python benchmarks/reference_v2.py --controller paper --scenario paper-a,paper-b50,slip
    python benchmarks/reference_v2.py --set heading_weight=0.01 --set c2=1.0 --scenario slip
    python benchmarks/reference_v2.py --contact-z 2 --substep 5e-5 --seeds 0-2   # contact-model sensitivity

Columns: maxima and RMS of abs(e_x), abs(e_y) (mm) and abs(e_θ) (mrad) over t ∈ [2, 20] s on the true pose; settling
time (s); peak applied and commanded torque (N·m); chattering = mean abs(Δτ) of the command per period (N·m); the RMS of
the command minus its 20 ms moving average (N·m); slip = share of periods with a sliding wheel (all / dry floor
only, %); v2 = "meets Table 2 under v2", with the failed conditions (x y t maxima, s settling, p slip, c chattering).
The median row holds the median over seeds of every column, and its verdict is that of the medians.
"""

from __future__ import annotations

import argparse
import ast
import json
import platform
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))

from reference_v2.closed_loop import SCENARIOS, failed, run, verdict  # noqa: E402
from reference_v2.plant import Plant, PlantParams  # noqa: E402

CONTROLLERS = {
    "default": {},  # afdsc.Controller(): the current default (preset "v2")
    "paper": {"preset": "paper"},  # the paper's gains and printed law
    "paper-dsc": {"preset": "paper", "fuzzy": None, "c3": 30.0},  # the paper's fixed-gain baseline
    "dsc": {"fuzzy": None, "c3": 45.0},  # the default with the fuzzy system off, c3 at its surface value
    "v1": {"preset": "v1"},  # the gains tuned under contract v1
}

COLUMNS = [
    ("max_ex", "max ex", 1e3, "{:7.3f}"),
    ("max_ey", "max ey", 1e3, "{:7.3f}"),
    ("max_eth", "max eθ", 1e3, "{:7.3f}"),
    ("rms_ex", "rms ex", 1e3, "{:7.3f}"),
    ("rms_ey", "rms ey", 1e3, "{:7.3f}"),
    ("rms_eth", "rms eθ", 1e3, "{:7.3f}"),
    ("settle", "settle", 1.0, "{:7.3f}"),
    ("peak_applied", "τ appl", 1.0, "{:7.2f}"),
    ("peak_command", "τ cmd", 1.0, "{:7.2f}"),
    ("chattering", "chatter", 1.0, "{:7.3f}"),
    ("hf_rms", "hf rms", 1.0, "{:7.3f}"),
    ("slip_fraction", "slip%", 100.0, "{:7.2f}"),
    ("slip_fraction_dry", "dry%", 100.0, "{:7.2f}"),
]


def parse_seeds(text: str):
    seeds = []
    for part in text.split(","):
        if "-" in part:
            a, b = part.split("-")
            seeds.extend(range(int(a), int(b) + 1))
        else:
            seeds.append(int(part))
    return seeds


def parse_sets(items):
    out = {}
    for item in items or []:
        key, _, value = item.partition("=")
        try:
            out[key] = ast.literal_eval(value)
        except (ValueError, SyntaxError):
            out[key] = value
    return out


def commit() -> str:
    try:
        rev = subprocess.run(
            ["git", "rev-parse", "--short", "HEAD"], cwd=ROOT, capture_output=True, text=True, check=True
        ).stdout.strip()
        dirty = subprocess.run(
            ["git", "status", "--porcelain", "--untracked-files=no"], cwd=ROOT, capture_output=True, text=True
        ).stdout.strip()
        return rev + ("+dirty" if dirty else "")
    except (OSError, subprocess.CalledProcessError):
        return "unknown"


def row(label, m, i, case):
    cells = [fmt.format(float(m[key][i]) * scale) for key, _, scale, fmt in COLUMNS]
    one = {key: m[key][i] for key, *_ in COLUMNS}
    ok = "yes" if bool(m["meets_v2"][i]) else "no"
    flag = " DIVERGED" if bool(m["diverged"][i]) else ""
    return f"{label:>6} " + " ".join(cells) + f"  {ok:>3} {failed(one, case)}{flag}"


def table(name, m, case):
    head = f"{'seed':>6} " + " ".join(f"{h:>7}" for _, h, _, _ in COLUMNS) + "   v2 fails"
    lines = [head, "-" * len(head)]
    for i, s in enumerate(m["seed"]):
        lines.append(row(str(s), m, i, case))
    med = {key: np.array([np.median(m[key])]) for key, *_ in COLUMNS}
    med["meets_v2"] = np.atleast_1d(verdict({k: v[0] for k, v in med.items()}, case))
    med["diverged"] = np.array([False])
    lines.append("-" * len(head))
    lines.append(row("median", med, 0, case))
    lines.append(f"seeds meeting v2: {int(np.sum(m['meets_v2']))}/{len(m['seed'])}")
    return "\n".join(lines), med


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--controller", default="default", choices=sorted(CONTROLLERS))
    ap.add_argument("--set", action="append", metavar="KEY=VALUE", help="extra afdsc.Controller keyword (repeatable)")
    ap.add_argument("--scenario", default="paper-a", help="one or a comma list of: " + ", ".join(SCENARIOS))
    ap.add_argument("--seeds", default="0-9")
    ap.add_argument("--duration", type=float, default=20.0)
    ap.add_argument("--feedforward", action="store_true", help="pass q̈_d to the controller (ref_accel)")
    ap.add_argument("--batch", action="store_true", help="one afdsc.BatchController instead of N afdsc.Controller")
    ap.add_argument("--json", type=Path, help="write the per-seed metrics and medians here")
    ap.add_argument(
        "--contact-z",
        type=float,
        default=1.0,
        help="sensitivity only (not contract v2): contact slope k = z / (h λ_max), default 1",
    )
    ap.add_argument("--substep", type=float, default=1e-4, help="sensitivity only (not contract v2): RK4 step, s")
    args = ap.parse_args(argv)

    import afdsc

    kwargs = dict(CONTROLLERS[args.controller])
    kwargs.update(parse_sets(args.set))
    seeds = parse_seeds(args.seeds)
    scenarios = args.scenario.split(",")
    for s in scenarios:
        if s not in SCENARIOS:
            ap.error(f"unknown scenario {s!r}")

    print("contract v2 on the clean-room reference plant (tests/reference_v2)")
    print(
        f"commit {commit()}  afdsc {afdsc.__version__}  machine {platform.node()} {platform.machine()} "
        f"python {platform.python_version()} numpy {np.__version__}"
    )
    print("command: python " + " ".join([Path(sys.argv[0]).as_posix()] + (argv if argv is not None else sys.argv[1:])))
    print(
        f"controller {args.controller}: afdsc.Controller(**{kwargs!r})"
        + ("  [BatchController]" if args.batch else "")
        + ("  [feedforward q̈_d]" if args.feedforward else "")
    )
    scs = [SCENARIOS[s] for s in scenarios]
    n = len(scs) * len(seeds)  # every (scenario, seed) is one robot of a single vectorised batch
    params = [
        PlantParams(mass=sc.mass, wet_band=sc.wet_band, contact_z=args.contact_z, substep=args.substep)
        for sc in scs
        for _ in seeds
    ]
    deviates = args.contact_z != 1.0 or args.substep != 1e-4
    for sc in scs:
        probe = Plant(np.zeros((1, 3)), PlantParams(mass=sc.mass, contact_z=args.contact_z, substep=args.substep))
        print(
            f"plant {sc.name}: regularised Coulomb contact k = {probe.contact_stiffness[0]:.0f} N·s/m, stick band "
            f"ε = {1e3 * probe.creep()[0]:.2f} mm/s on the dry floor; RK4 h = {1e3 * args.substep:g} ms"
            + ("  [NOT contract v2: sensitivity run]" if deviates else "")
        )
    ctl = afdsc.BatchController(n, **kwargs) if args.batch else [afdsc.Controller(**kwargs) for _ in range(n)]
    began = time.perf_counter()
    m_all = run(ctl, scs, seeds, duration=args.duration, feedforward=args.feedforward, batch=args.batch, params=params)
    total = time.perf_counter() - began
    print(
        f"{len(scs)} scenario(s) x {len(seeds)} seeds x {args.duration:g} s in one batch of {n} robots: "
        f"{total:.1f} s wall"
    )
    report = {}
    for sc in scs:
        sel = m_all["scenario"] == sc.name
        m = {k: v[sel] for k, v in m_all.items()}
        text, med = table(sc.name, m, sc.case)
        print()
        print(
            f"scenario {sc.name}: {sc.mass:g} kg, Table 2 case {sc.case}"
            + (", B50 disturbance" if sc.disturbance else "")
            + (
                f", wet band μ = {sc.wet_band[2]} over x ∈ [{sc.wet_band[0]}, {sc.wet_band[1]}] m"
                if sc.wet_band
                else ", dry floor μ = 0.8"
            )
            + f"; seeds {args.seeds}"
        )
        print(text)
        report[sc.name] = {
            "contract": "v2-reference" if not deviates else "v2-reference-sensitivity",
            "seeds": [int(s) for s in m["seed"]],
            "per_seed": {k: np.asarray(v).tolist() for k, v in m.items() if k not in ("seed", "scenario")},
            "median": {k: float(v[0]) for k, v in med.items() if k not in ("meets_v2", "diverged")},
            "median_meets_v2": bool(med["meets_v2"][0]),
        }
    print(f"\ntotal wall time {total:.1f} s")
    if args.json:
        args.json.write_text(
            json.dumps(
                {
                    "controller": args.controller,
                    "kwargs": repr(kwargs),
                    "commit": commit(),
                    "wall_s": total,
                    "scenarios": report,
                },
                indent=1,
            )
        )


if __name__ == "__main__":
    main()
