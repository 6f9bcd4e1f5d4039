"""Monte Carlo campaigns: a YAML spec → deterministic tasks → Dask → one Parquet row per run.

``afdsc campaign SPEC.yaml --out DIR`` (see :data:`SPEC_HELP` for the YAML). Each task is one
:class:`afdsc.montecarlo.RunBatch`: one scenario, one controller configuration, a few plant points and a
chunk of seeds, stepped together. A task's id is a hash of everything that determines its rows, so a
rerun of the same spec finds the same ids.

Exactly-once, resumable output: only the client writes, one part file per task
(``DIR/parts/TASK_ID.parquet``), written under a temporary name and renamed into place when the task's
result arrives. A rerun skips every task whose part exists; a task that was running when the client was
interrupted simply has no part yet and runs again. A worker that dies mid-task loses only its in-memory
result: the scheduler reruns the task elsewhere (``retries`` covers tasks that raise), and since the part is
written by the client once per task id, no row is lost or written twice. At the end every part of the
spec's tasks is consolidated into ``DIR/results.parquet`` (also written atomically).
"""

from __future__ import annotations

import hashlib
import itertools
import json
import math
import os
import re
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Dict, List, Mapping, Optional, Sequence, Tuple

import numpy as np

from afdsc.montecarlo import CONTRACT_VERSION, METRIC_COLUMNS, PLANT_PARAMETERS, SIMULATORS, RunBatch, metric_window, run_batch

SAMPLING_METHODS = ("grid", "random", "lhs")
AXIS_NAMES = {"x": 0, "y": 1, "theta": 2}
TASK_RETRIES = 2

SPEC_HELP = """\
name: mass-friction          # names the campaign (a column of every row)
simulator: contract-v1       # the only one: afdsc.sim under benchmark contract v1
duration: 20.0               # simulated seconds per run (contract v1: 20)
batch_size: 100              # at most this many runs stepped together in one task
scenarios: [paper-a]         # contract v1 scenarios
controllers:                 # name: gains variant ('tuned', 'start', 'paper'), or a mapping
  afdsc: tuned               #   {variant: tuned, heading_weight: 0.02, ...} (variant + overrides)
  dsc: tuned
seeds: 0-9                   # '0-9', a list [0, 3, 7], or a count (10 = seeds 0..9)
sweep:
  method: grid               # grid | random | lhs (Latin hypercube, scipy.stats.qmc)
  samples: 32                # random / lhs: number of points
  seed: 0                    # random / lhs: sampler seed
  parameters:                # plant.NAME or gains.NAME[.x|.y|.theta] or gains.fuzzy.NAME
    plant.mass: [5, 10, 20, 40, 60]            # grid: a list of values ...
    plant.mu: {low: 0.1, high: 1.0, num: 10}   # ... or a range (num points, log: true for geometric)
"""


# ----------------------------------------------------------------------------------------------------- spec

def _fail(field_name: str, message: str) -> None:
    raise ValueError(f"{field_name}: {message}")


def parse_seeds(value: Any, field_name: str = "seeds") -> Tuple[int, ...]:
    """'0-9' → 0..9; '0-4,10' → 0..4 and 10; a list of integers; an integer count n → 0..n-1."""
    if isinstance(value, bool):
        _fail(field_name, f"expected a range like '0-9', a list or a count, got {value!r}")
    if isinstance(value, int):
        if value < 1:
            _fail(field_name, f"a count must be >= 1, got {value}")
        return tuple(range(value))
    seeds: List[int] = []
    if isinstance(value, str):
        for part in value.split(","):
            match = re.fullmatch(r"\s*(\d+)\s*(?:-\s*(\d+)\s*)?", part)
            if match is None:
                _fail(field_name, f"cannot read {part!r} as a seed or a range like '0-9'")
            low, high = int(match.group(1)), int(match.group(2) or match.group(1))
            if high < low:
                _fail(field_name, f"range {part.strip()!r} runs backwards")
            seeds.extend(range(low, high + 1))
    elif isinstance(value, (list, tuple)):
        for item in value:
            if isinstance(item, bool) or not isinstance(item, int):
                _fail(field_name, f"every seed must be an integer, got {item!r}")
            seeds.append(item)
    else:
        _fail(field_name, f"expected a range like '0-9', a list or a count, got {value!r}")
    if not seeds:
        _fail(field_name, "no seeds given")
    if min(seeds) < 0:
        _fail(field_name, f"seeds must be >= 0, got {min(seeds)}")
    if len(set(seeds)) != len(seeds):
        _fail(field_name, "a seed is listed twice")
    return tuple(seeds)


@dataclass(frozen=True)
class SweepParameter:
    """One swept parameter: explicit ``values`` (grid) or a range ``low``..``high`` (``num`` points on a grid;
    sampled uniformly, or log-uniformly with ``log``, by random and lhs)."""

    name: str
    values: Optional[Tuple[float, ...]] = None
    low: Optional[float] = None
    high: Optional[float] = None
    num: Optional[int] = None
    log: bool = False

    def __post_init__(self) -> None:
        where = f"sweep.parameters.{self.name}"
        if self.values is not None:
            if not self.values:
                _fail(where, "an empty list of values")
            for v in self.values:
                if not (isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)):
                    _fail(where, f"every value must be a finite number, got {v!r}")
            return
        for end in ("low", "high"):
            value = getattr(self, end)
            if value is None or isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
                _fail(f"{where}.{end}", f"needs a finite number, got {value!r}")
        if not self.high > self.low:
            _fail(where, f"high must exceed low, got low={self.low}, high={self.high}")
        if self.log and not self.low > 0:
            _fail(f"{where}.low", f"a log range needs low > 0, got {self.low}")
        if self.num is not None and (isinstance(self.num, bool) or not isinstance(self.num, int) or self.num < 2):
            _fail(f"{where}.num", f"needs an integer >= 2, got {self.num!r}")

    def grid(self) -> Tuple[float, ...]:
        if self.values is not None:
            return tuple(float(v) for v in self.values)
        if self.num is None:
            _fail(f"sweep.parameters.{self.name}.num", "a grid over a range needs num (the number of points)")
        space = np.geomspace if self.log else np.linspace
        return tuple(float(v) for v in space(self.low, self.high, self.num))

    def scale(self, unit: np.ndarray) -> np.ndarray:
        """Maps samples in [0, 1) onto the range."""
        if self.values is not None:
            _fail(f"sweep.parameters.{self.name}", "random and lhs sampling need a range {low, high}, not a list")
        if self.log:
            return np.exp(np.log(self.low) + unit * (np.log(self.high) - np.log(self.low)))
        return self.low + unit * (self.high - self.low)


@dataclass(frozen=True)
class ControllerEntry:
    """A controller of the campaign: its kind, the gains variant it starts from and overrides of it."""

    kind: str
    variant: str = "tuned"
    overrides_json: str = "{}"

    def __post_init__(self) -> None:
        if not self.kind:
            _fail("controllers", "a controller needs a name")


@dataclass(frozen=True)
class CampaignSpec:
    name: str
    scenarios: Tuple[str, ...]
    controllers: Tuple[ControllerEntry, ...]
    seeds: Tuple[int, ...]
    parameters: Tuple[SweepParameter, ...] = ()
    method: str = "grid"
    samples: Optional[int] = None
    sampler_seed: int = 0
    duration: float = 20.0
    batch_size: int = 100
    simulator: str = "contract-v1"

    def __post_init__(self) -> None:
        if not self.name or not isinstance(self.name, str):
            _fail("name", f"needs a non-empty string, got {self.name!r}")
        if not self.scenarios:
            _fail("scenarios", "name at least one scenario")
        if len(set(self.scenarios)) != len(self.scenarios):
            _fail("scenarios", "a scenario is listed twice")
        if not self.controllers:
            _fail("controllers", "name at least one controller")
        if self.simulator not in SIMULATORS:
            _fail("simulator", f"expected one of {SIMULATORS}, got {self.simulator!r}")
        if self.method not in SAMPLING_METHODS:
            _fail("sweep.method", f"expected one of {SAMPLING_METHODS}, got {self.method!r}")
        if self.method != "grid":
            if isinstance(self.samples, bool) or not isinstance(self.samples, int) or self.samples < 1:
                _fail("sweep.samples", f"{self.method} sampling needs an integer number of samples >= 1, got {self.samples!r}")
            if not self.parameters:
                _fail("sweep.parameters", f"{self.method} sampling needs at least one parameter range")
        names = [p.name for p in self.parameters]
        if len(set(names)) != len(names):
            _fail("sweep.parameters", "a parameter is listed twice")
        for p in self.parameters:
            section, _, rest = p.name.partition(".")
            if section == "plant":
                if rest not in PLANT_PARAMETERS:
                    _fail(f"sweep.parameters.{p.name}", f"unknown plant parameter, expected one of "
                                                        f"{['plant.' + k for k in sorted(PLANT_PARAMETERS)]}")
            elif section != "gains" or not rest:
                _fail(f"sweep.parameters.{p.name}", "a parameter is plant.NAME or gains.NAME")
        if not (isinstance(self.duration, (int, float)) and math.isfinite(self.duration) and self.duration >= 0.05):
            _fail("duration", f"needs a number of seconds >= 0.05, got {self.duration!r}")
        if isinstance(self.batch_size, bool) or not isinstance(self.batch_size, int) or self.batch_size < 1:
            _fail("batch_size", f"needs an integer >= 1, got {self.batch_size!r}")

    @property
    def gain_parameters(self) -> Tuple[SweepParameter, ...]:
        return tuple(p for p in self.parameters if p.name.startswith("gains."))

    @property
    def plant_parameters(self) -> Tuple[SweepParameter, ...]:
        return tuple(p for p in self.parameters if p.name.startswith("plant."))


_SPEC_KEYS = {"name", "simulator", "duration", "batch_size", "scenarios", "controllers", "seeds", "sweep", "contract"}
_SWEEP_KEYS = {"method", "samples", "seed", "parameters"}
_RANGE_KEYS = {"low", "high", "num", "log"}


def spec_from_mapping(data: Any) -> CampaignSpec:
    """Validates a parsed YAML document; every error names the field."""
    if not isinstance(data, Mapping):
        _fail("spec", "the YAML document must be a mapping (see `afdsc campaign --help-spec`)")
    unknown = set(data) - _SPEC_KEYS
    if unknown:
        _fail(sorted(unknown)[0], f"unknown field; known fields: {sorted(_SPEC_KEYS)}")
    for required in ("name", "scenarios", "controllers", "seeds"):
        if required not in data:
            _fail(required, "missing (required)")
    if "contract" in data and str(data["contract"]) != CONTRACT_VERSION:
        _fail("contract", f"this version runs contract {CONTRACT_VERSION}, the spec asks for {data['contract']!r}")
    scenarios = data["scenarios"]
    if isinstance(scenarios, str):
        scenarios = [scenarios]
    if not isinstance(scenarios, list) or not all(isinstance(s, str) for s in scenarios):
        _fail("scenarios", f"expected a list of scenario names, got {scenarios!r}")
    controllers_data = data["controllers"]
    if isinstance(controllers_data, list):
        controllers_data = {name: "tuned" for name in controllers_data}
    if not isinstance(controllers_data, Mapping):
        _fail("controllers", f"expected a mapping name: gains variant (or a list of names), got {controllers_data!r}")
    controllers = []
    for kind, entry in controllers_data.items():
        where = f"controllers.{kind}"
        if entry is None or isinstance(entry, str):
            controllers.append(ControllerEntry(str(kind), entry or "tuned"))
        elif isinstance(entry, Mapping):
            entry = dict(entry)
            variant = entry.pop("variant", "tuned")
            if not isinstance(variant, str):
                _fail(f"{where}.variant", f"expected a variant name, got {variant!r}")
            controllers.append(ControllerEntry(str(kind), variant, json.dumps(entry, sort_keys=True)))
        else:
            _fail(where, f"expected a gains variant name or a mapping, got {entry!r}")
    sweep = data.get("sweep") or {}
    if not isinstance(sweep, Mapping):
        _fail("sweep", f"expected a mapping, got {sweep!r}")
    unknown = set(sweep) - _SWEEP_KEYS
    if unknown:
        _fail(f"sweep.{sorted(unknown)[0]}", f"unknown field; known fields: {sorted(_SWEEP_KEYS)}")
    parameters = []
    raw_parameters = sweep.get("parameters") or {}
    if not isinstance(raw_parameters, Mapping):
        _fail("sweep.parameters", f"expected a mapping NAME: values or range, got {raw_parameters!r}")
    for name, value in raw_parameters.items():
        where = f"sweep.parameters.{name}"
        if isinstance(value, (list, tuple)):
            parameters.append(SweepParameter(str(name), values=tuple(value)))
        elif isinstance(value, (int, float)) and not isinstance(value, bool):
            parameters.append(SweepParameter(str(name), values=(value,)))
        elif isinstance(value, Mapping):
            unknown = set(value) - _RANGE_KEYS
            if unknown:
                _fail(f"{where}.{sorted(unknown)[0]}", f"unknown field; a range has {sorted(_RANGE_KEYS)}")
            parameters.append(SweepParameter(str(name), low=value.get("low"), high=value.get("high"),
                                             num=value.get("num"), log=bool(value.get("log", False))))
        else:
            _fail(where, f"expected a list of values or a range {{low, high, num}}, got {value!r}")
    sampler_seed = sweep.get("seed", 0)
    if isinstance(sampler_seed, bool) or not isinstance(sampler_seed, int):
        _fail("sweep.seed", f"expected an integer, got {sampler_seed!r}")
    return CampaignSpec(
        name=data["name"], scenarios=tuple(scenarios), controllers=tuple(controllers),
        seeds=parse_seeds(data["seeds"]), parameters=tuple(parameters), method=sweep.get("method", "grid"),
        samples=sweep.get("samples"), sampler_seed=sampler_seed, duration=data.get("duration", 20.0),
        batch_size=data.get("batch_size", 100), simulator=data.get("simulator", "contract-v1"),
    )


def load_spec(path: "str | os.PathLike[str]") -> CampaignSpec:
    import yaml  # noqa: PLC0415

    try:
        with open(path, encoding="utf-8") as handle:
            data = yaml.safe_load(handle)
    except yaml.YAMLError as error:
        raise ValueError(f"spec: {path} is not valid YAML: {error}") from None
    return spec_from_mapping(data)


# ------------------------------------------------------------------------------------------------ sampling

def sweep_points(spec: CampaignSpec) -> List[Dict[str, float]]:
    """The parameter points of the sweep, in a fixed order (the grid's row-major order, or sample order)."""
    if not spec.parameters:
        return [{}]
    names = [p.name for p in spec.parameters]
    if spec.method == "grid":
        return [dict(zip(names, combo)) for combo in itertools.product(*(p.grid() for p in spec.parameters))]
    d, n = len(spec.parameters), spec.samples
    if spec.method == "random":
        unit = np.random.default_rng(spec.sampler_seed).random((n, d))
    else:
        from scipy.stats import qmc  # noqa: PLC0415

        try:
            sampler = qmc.LatinHypercube(d=d, rng=np.random.default_rng(spec.sampler_seed))
        except TypeError:  # SciPy < 1.15 names the generator `seed`
            sampler = qmc.LatinHypercube(d=d, seed=np.random.default_rng(spec.sampler_seed))
        unit = sampler.random(n)
    columns = [p.scale(unit[:, i]) for i, p in enumerate(spec.parameters)]
    return [{name: float(columns[i][j]) for i, name in enumerate(names)} for j in range(n)]


# --------------------------------------------------------------------------------------------------- gains

def base_gains(kind: str, variant: str, simulator: str) -> dict:
    """The gains dict a controller starts from: the simulator's named variant (``afdsc.sim.baselines``)."""
    from afdsc.sim import baselines  # noqa: PLC0415

    try:
        return json.loads(json.dumps(baselines.gains_for(kind, variant)))
    except ValueError as error:
        raise ValueError(f"controllers.{kind}: {error}") from None


def set_gain(gains: dict, path: str, value: Any, where: str) -> None:
    """Sets ``gains[path]`` in place: 'c1' (a vector gain gets the value on every axis), 'c1.x' (one axis),
    'fuzzy.e_range' (nested). The key must exist in the controller's gains: a typo is an error, not a no-op."""
    keys = path.split(".")
    node: Any = gains
    for i, key in enumerate(keys):
        last = i == len(keys) - 1
        if isinstance(node, list):
            if key not in AXIS_NAMES or not last:
                _fail(where, f"a vector gain takes an axis suffix .x, .y or .theta, got {key!r}")
            if len(node) != 3:
                _fail(where, f"the gain has {len(node)} components, not one per axis")
            node[AXIS_NAMES[key]] = float(value)
            return
        if not isinstance(node, dict) or key not in node:
            known = sorted(node) if isinstance(node, dict) else []
            _fail(where, f"the controller has no gain {'.'.join(keys[:i + 1])!r}; its gains are {known}")
        if last:
            if isinstance(node[key], list):
                if isinstance(value, (list, tuple)):
                    node[key] = [float(v) for v in value]
                else:
                    node[key] = [float(value)] * len(node[key])
            else:
                node[key] = value
            return
        node = node[key]


def resolved_gains(entry: ControllerEntry, simulator: str, point: Mapping[str, float]) -> dict:
    gains = base_gains(entry.kind, entry.variant, simulator)
    for key, value in json.loads(entry.overrides_json).items():
        set_gain(gains, key, value, f"controllers.{entry.kind}.{key}")
    for name, value in point.items():
        if name.startswith("gains."):
            set_gain(gains, name[len("gains."):], value, f"sweep.parameters.{name}")
    return gains


# --------------------------------------------------------------------------------------------------- tasks

@dataclass(frozen=True)
class Task:
    task_id: str
    batch: RunBatch
    point_indices: Tuple[int, ...]  # index of each batch point in the sweep

    @property
    def runs(self) -> int:
        return self.batch.runs


def task_id_of(batch: RunBatch) -> str:
    """A hash of everything that determines the task's rows: rerunning a spec finds the same ids, and a
    changed parameter, seed, duration or simulator gives a new one (never a stale part reused)."""
    content = {"contract": CONTRACT_VERSION, "scenario": batch.scenario, "controller": batch.controller,
               "gains": json.loads(batch.gains_json), "points": [list(map(list, p)) for p in batch.points],
               "seeds": list(batch.seeds), "duration": batch.duration, "simulator": batch.simulator}
    return hashlib.sha256(json.dumps(content, sort_keys=True).encode()).hexdigest()[:16]


def run_id_of(task: Task, point_index: int, seed: int) -> str:
    """A hash of what fixes one run's row, independent of how runs were batched into tasks."""
    point = task.batch.points[task.point_indices.index(point_index)]
    content = {"contract": CONTRACT_VERSION, "scenario": task.batch.scenario, "controller": task.batch.controller,
               "gains": json.loads(task.batch.gains_json), "point": [list(p) for p in point], "seed": int(seed),
               "duration": task.batch.duration, "simulator": task.batch.simulator}
    return hashlib.sha256(json.dumps(content, sort_keys=True).encode()).hexdigest()[:20]


def plan_tasks(spec: CampaignSpec) -> List[Task]:
    """Splits the campaign into batches: runs that share a controller configuration are stepped together,
    up to ``batch_size`` runs (seeds first, then several plant points per batch)."""
    points = sweep_points(spec)
    seeds = spec.seeds
    tasks: List[Task] = []
    for scenario in spec.scenarios:
        for entry in spec.controllers:
            groups: Dict[str, List[int]] = {}
            for index, point in enumerate(points):
                gains = resolved_gains(entry, spec.simulator, point)
                groups.setdefault(json.dumps(gains, sort_keys=True, separators=(",", ":")), []).append(index)
            for gains_json, indices in groups.items():
                if len(seeds) >= spec.batch_size:
                    chunks = [([i], seeds[s:s + spec.batch_size]) for i in indices
                              for s in range(0, len(seeds), spec.batch_size)]
                else:
                    per_task = max(1, spec.batch_size // len(seeds))
                    chunks = [(indices[s:s + per_task], seeds) for s in range(0, len(indices), per_task)]
                for chunk_indices, chunk_seeds in chunks:
                    plant_points = tuple(
                        tuple(sorted((name[len("plant."):], float(value)) for name, value in points[i].items()
                                     if name.startswith("plant.")))
                        for i in chunk_indices)
                    batch = RunBatch(scenario=scenario, controller=entry.kind, gains_json=gains_json,
                                     points=plant_points, seeds=tuple(chunk_seeds), duration=float(spec.duration),
                                     simulator=spec.simulator)
                    tasks.append(Task(task_id_of(batch), batch, tuple(chunk_indices)))
    ids = [t.task_id for t in tasks]
    if len(set(ids)) != len(ids):
        raise ValueError("sweep: two tasks are identical (a parameter value repeats); remove the duplicate")
    return tasks


# ------------------------------------------------------------------------------------------------- Parquet

@dataclass(frozen=True)
class Provenance:
    package_version: str
    git_commit: str
    contract: str = CONTRACT_VERSION

    @staticmethod
    def here() -> "Provenance":
        from afdsc import __version__  # noqa: PLC0415

        return Provenance(__version__, git_commit())


def git_commit() -> str:
    """The commit of the checkout the package was built from ('+dirty' when it has changes), or 'unknown'."""
    root = Path(__file__).resolve().parent
    try:
        commit = subprocess.run(["git", "rev-parse", "HEAD"], cwd=root, capture_output=True, text=True, timeout=10)
        if commit.returncode != 0:
            return os.environ.get("AFDSC_GIT_COMMIT", "unknown")
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], cwd=root, capture_output=True,
                               text=True, timeout=10).stdout.strip()
        return commit.stdout.strip() + ("+dirty" if dirty else "")
    except (OSError, subprocess.SubprocessError):
        return os.environ.get("AFDSC_GIT_COMMIT", "unknown")


def result_schema(spec: CampaignSpec):
    import pyarrow as pa  # noqa: PLC0415

    fields = [
        ("run_id", pa.string()), ("task_id", pa.string()), ("campaign", pa.string()), ("scenario", pa.string()),
        ("controller", pa.string()), ("variant", pa.string()), ("point_index", pa.int64()), ("seed", pa.int64()),
    ]
    fields += [(p.name, pa.float64()) for p in spec.parameters]
    fields += [("gains_json", pa.string()), ("duration_s", pa.float64()), ("metric_window_start_s", pa.float64())]
    fields += [(m, pa.bool_() if m == "diverged" else pa.float64()) for m in METRIC_COLUMNS]
    fields += [("wall_time_s", pa.float64()), ("task_wall_time_s", pa.float64()), ("task_cpu_time_s", pa.float64()),
               ("robot_steps", pa.int64()),
               ("simulator", pa.string()), ("contract", pa.string()), ("package_version", pa.string()),
               ("git_commit", pa.string())]
    return pa.schema(fields)


def task_rows(spec: CampaignSpec, task: Task, raw_rows: Sequence[Mapping[str, Any]], provenance: Provenance,
              points: Sequence[Mapping[str, float]]) -> List[Dict[str, Any]]:
    variants = {e.kind: e.variant for e in spec.controllers}
    start, _ = metric_window(task.batch.duration)
    rows = []
    n_seeds = len(task.batch.seeds)
    for i, raw in enumerate(raw_rows):
        point_index = task.point_indices[i // n_seeds]
        row: Dict[str, Any] = {
            "run_id": run_id_of(task, point_index, raw["seed"]), "task_id": task.task_id, "campaign": spec.name,
            "scenario": task.batch.scenario, "controller": task.batch.controller,
            "variant": variants[task.batch.controller], "point_index": point_index, "seed": raw["seed"],
        }
        row.update({p.name: points[point_index][p.name] for p in spec.parameters})
        row.update({"gains_json": task.batch.gains_json, "duration_s": task.batch.duration, "metric_window_start_s": start})
        row.update({m: raw[m] for m in METRIC_COLUMNS})
        row.update({"wall_time_s": raw["wall_time_s"], "task_wall_time_s": raw["task_wall_time_s"],
                    "task_cpu_time_s": raw["task_cpu_time_s"],
                    "robot_steps": raw["robot_steps"], "simulator": task.batch.simulator,
                    "contract": provenance.contract, "package_version": provenance.package_version,
                    "git_commit": provenance.git_commit})
        rows.append(row)
    return rows


def write_parquet_atomically(rows: Sequence[Mapping[str, Any]], schema, path: Path) -> None:
    """Writes under a temporary name in the same folder, then renames: a reader (or a rerun) sees the whole
    file or none of it, even if this process is killed halfway."""
    import pyarrow as pa  # noqa: PLC0415
    import pyarrow.parquet as pq  # noqa: PLC0415

    table = pa.Table.from_pylist(list(rows), schema=schema)
    temporary = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    pq.write_table(table, temporary)
    os.replace(temporary, path)


def part_path(out: Path, task_id: str) -> Path:
    return out / "parts" / f"{task_id}.parquet"


def completed_tasks(out: Path, tasks: Sequence[Task]) -> Dict[str, int]:
    """Task ids whose part file exists and holds the task's number of rows (anything else runs again)."""
    import pyarrow.parquet as pq  # noqa: PLC0415

    done = {}
    for task in tasks:
        path = part_path(out, task.task_id)
        if path.exists():
            try:
                rows = pq.read_metadata(path).num_rows
            except Exception:  # noqa: BLE001 - an unreadable part is rerun, not trusted
                continue
            if rows == task.runs:
                done[task.task_id] = rows
    return done


def consolidate(out: Path, tasks: Sequence[Task], schema) -> Path:
    """All parts of the spec's tasks, in task order, into DIR/results.parquet (atomically)."""
    import pyarrow as pa  # noqa: PLC0415
    import pyarrow.parquet as pq  # noqa: PLC0415

    tables = [pq.read_table(part_path(out, t.task_id)).cast(schema) for t in tasks]
    table = pa.concat_tables(tables) if tables else schema.empty_table()
    path = out / "results.parquet"
    temporary = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    pq.write_table(table, temporary)
    os.replace(temporary, path)
    return path


# ---------------------------------------------------------------------------------------------- execution

class Progress:
    """A one-line progress bar on stderr (redrawn in place on a terminal, every 10 % otherwise)."""

    def __init__(self, total_tasks: int, total_runs: int, done_tasks: int = 0, done_runs: int = 0, stream=sys.stderr):
        self.total_tasks, self.total_runs = total_tasks, total_runs
        self.done_tasks, self.done_runs = done_tasks, done_runs
        self.start = time.perf_counter()
        self.stream = stream
        self.tty = hasattr(stream, "isatty") and stream.isatty()
        self._last_decile = -1
        self._last_line = ""
        self.skipped = done_tasks

    def advance(self, runs: int) -> None:
        self.done_tasks += 1
        self.done_runs += runs
        self.draw()

    def draw(self, final: bool = False) -> None:
        fraction = self.done_runs / self.total_runs if self.total_runs else 1.0
        decile = int(fraction * 10)
        if not self.tty and not final and decile == self._last_decile:
            return
        self._last_decile = decile
        elapsed = time.perf_counter() - self.start
        fresh = self.done_tasks - self.skipped
        remaining_tasks = self.total_tasks - self.done_tasks
        eta = elapsed / fresh * remaining_tasks if fresh else float("nan")
        bar = "#" * int(30 * fraction)
        line = (f"[{bar:<30}] {self.done_tasks}/{self.total_tasks} tasks, {self.done_runs}/{self.total_runs} runs, "
                f"{elapsed:.0f} s" + (f", ETA {eta:.0f} s" if math.isfinite(eta) and remaining_tasks else ""))
        if final and not self.tty and line.split(" runs,")[0] == self._last_line.split(" runs,")[0]:
            return
        self._last_line = line
        self.stream.write(("\r" + line) if self.tty else (line + "\n"))
        if final and self.tty:
            self.stream.write("\n")
        self.stream.flush()


@dataclass(frozen=True)
class ClusterOptions:
    """Where tasks run: ``scheduler`` an address tcp://HOST:PORT of a running Dask scheduler, or None for a
    LocalCluster of ``workers`` single-threaded worker processes (default: this machine's cores)."""

    scheduler: Optional[str] = None
    workers: Optional[int] = None

    def __post_init__(self) -> None:
        if self.scheduler is not None and "://" not in self.scheduler:
            _fail("--scheduler", f"expected an address like tcp://HOST:PORT, got {self.scheduler!r}")
        if self.workers is not None and self.workers < 1:
            _fail("--workers", f"needs >= 1, got {self.workers}")
        if self.scheduler is not None and self.workers is not None:
            _fail("--workers", "sizes the LocalCluster; an existing cluster (--scheduler) has its own workers")


def dask_client(options: ClusterOptions):
    """A distributed.Client on the requested cluster; closing it also closes a LocalCluster it started."""
    from distributed import Client, LocalCluster  # noqa: PLC0415

    if options.scheduler is not None:
        return Client(options.scheduler, timeout="30s")
    workers = options.workers or os.cpu_count() or 1
    # One single-threaded process per core: the batches release the GIL in the controller, but the plant
    # loop and NumPy glue do not, so processes rather than threads. No dashboard port: other users of the
    # machine may hold the default one.
    cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=None,
                           host="127.0.0.1")
    client = Client(cluster)
    client._afdsc_cluster = cluster  # closed with the client in run_campaign
    return client


def _execute_task(batch: RunBatch) -> List[Dict[str, Any]]:
    """What a worker runs: the rows of one batch (the client writes them)."""
    return run_batch(batch)


@dataclass
class CampaignResult:
    out: Path
    results_path: Path
    tasks: int
    runs: int
    skipped_tasks: int
    wall_time_s: float
    summary: str


def run_campaign(spec: CampaignSpec, out: "str | os.PathLike[str]", options: ClusterOptions = ClusterOptions(),
                 progress_stream=sys.stderr, on_task_written: Optional[Callable[[Task], None]] = None) -> CampaignResult:
    """Runs the spec's tasks that have no part yet, writes each task's part as its result arrives, then
    the consolidated file, a manifest and the summary."""
    out = Path(out)
    (out / "parts").mkdir(parents=True, exist_ok=True)
    tasks = plan_tasks(spec)
    points = sweep_points(spec)
    schema = result_schema(spec)
    provenance = Provenance.here()
    done = completed_tasks(out, tasks)
    pending = [t for t in tasks if t.task_id not in done]
    total_runs = sum(t.runs for t in tasks)
    progress = Progress(len(tasks), total_runs, len(done), sum(done.values()), stream=progress_stream)
    write_manifest(out, spec, tasks, provenance)
    start = time.perf_counter()
    if pending:
        progress.draw()
        by_key = {f"afdsc-task-{t.task_id}": t for t in pending}
        client = dask_client(options)
        try:
            from distributed import as_completed  # noqa: PLC0415

            futures = [client.submit(_execute_task, task.batch, key=key, pure=False, retries=TASK_RETRIES)
                       for key, task in by_key.items()]
            for future, raw_rows in as_completed(futures, with_results=True):
                task = by_key[future.key]
                write_parquet_atomically(task_rows(spec, task, raw_rows, provenance, points), schema,
                                         part_path(out, task.task_id))
                future.release()
                progress.advance(task.runs)
                if on_task_written is not None:
                    on_task_written(task)
        finally:
            cluster = getattr(client, "_afdsc_cluster", None)
            client.close()
            if cluster is not None:
                cluster.close()
    progress.draw(final=True)
    wall = time.perf_counter() - start
    results_path = consolidate(out, tasks, schema)
    summary = summary_table(results_path)
    (out / "summary.md").write_text(summary + "\n", encoding="utf-8")
    return CampaignResult(out, results_path, len(tasks), total_runs, len(done), wall, summary)


def write_manifest(out: Path, spec: CampaignSpec, tasks: Sequence[Task], provenance: Provenance) -> None:
    manifest = {
        "campaign": spec.name, "contract": provenance.contract, "package_version": provenance.package_version,
        "git_commit": provenance.git_commit, "simulator": spec.simulator, "duration_s": spec.duration,
        "scenarios": list(spec.scenarios), "controllers": {e.kind: e.variant for e in spec.controllers},
        "seeds": list(spec.seeds), "method": spec.method, "parameters": [p.name for p in spec.parameters],
        "tasks": [{"task_id": t.task_id, "scenario": t.batch.scenario, "controller": t.batch.controller,
                   "runs": t.runs, "points": list(t.point_indices)} for t in tasks],
    }
    path = out / "campaign.json"
    temporary = path.with_name(".campaign.json.tmp")
    temporary.write_text(json.dumps(manifest, indent=1) + "\n", encoding="utf-8")
    os.replace(temporary, path)


def summary_table(results_path: Path) -> str:
    """Per scenario and controller: runs, diverged runs, median / 95th percentile / worst max errors, median
    peak torque (Markdown)."""
    import pyarrow.parquet as pq  # noqa: PLC0415

    table = pq.read_table(results_path, columns=["scenario", "controller", "max_error_x", "max_error_y",
                                                  "max_error_theta", "peak_torque_nm", "diverged"]).to_pydict()
    groups: Dict[Tuple[str, str], List[int]] = {}
    for i, key in enumerate(zip(table["scenario"], table["controller"])):
        groups.setdefault(key, []).append(i)
    lines = ["| scenario | controller | runs | diverged | max e_x mm (median / p95 / worst) | "
             "max e_y mm (median / p95 / worst) | max e_θ mrad (median / p95 / worst) | peak τ N·m (median) |",
             "| --- | --- | ---: | ---: | --- | --- | --- | ---: |"]

    def stats(values: np.ndarray) -> str:
        return f"{np.median(values):.2f} / {np.percentile(values, 95):.2f} / {values.max():.2f}"

    for (scenario, controller), idx in groups.items():
        col = {k: np.array([table[k][i] for i in idx], dtype=float) for k in ("max_error_x", "max_error_y",
                                                                              "max_error_theta", "peak_torque_nm")}
        diverged = int(sum(bool(table["diverged"][i]) for i in idx))
        lines.append(f"| {scenario} | {controller} | {len(idx)} | {diverged} | {stats(col['max_error_x'] * 1e3)} | "
                     f"{stats(col['max_error_y'] * 1e3)} | {stats(col['max_error_theta'] * 1e3)} | "
                     f"{np.median(col['peak_torque_nm']):.2f} |")
    return "\n".join(lines)


# ------------------------------------------------------------------------------------------------- the verb

def add_campaign_arguments(parser) -> None:
    parser.add_argument("spec", help="campaign YAML (fields: see --help-spec)", nargs="?")
    parser.add_argument("--out", help="output folder (parts/, results.parquet, summary.md, campaign.json, figures)")
    parser.add_argument("--scheduler", metavar="tcp://HOST:PORT", help="run on this existing Dask cluster "
                        "(default: a LocalCluster on this machine's cores)")
    parser.add_argument("--workers", type=int, help="LocalCluster worker processes (default: the number of cores)")
    parser.add_argument("--no-plots", action="store_true", help="skip the figures")
    parser.add_argument("--help-spec", action="store_true", help="print an annotated example spec and exit")


def run_campaign_verb(args) -> int:
    if args.help_spec:
        print(SPEC_HELP, end="")
        return 0
    if not args.spec or not args.out:
        raise ValueError("needs SPEC.yaml and --out DIR")
    spec = load_spec(args.spec)
    options = ClusterOptions(scheduler=args.scheduler, workers=args.workers)
    result = run_campaign(spec, args.out, options)
    print(f"campaign {spec.name}: {result.runs} runs in {result.tasks} tasks ({result.skipped_tasks} already done), "
          f"{result.wall_time_s:.1f} s wall")
    print(result.summary)
    if not args.no_plots:
        from afdsc import campaign_plots  # noqa: PLC0415

        for path in campaign_plots.campaign_figures(result.results_path, spec, result.out):
            print(f"figure: {path}")
    print(f"results: {result.results_path}")
    return 0


__all__ = ["CampaignSpec", "ClusterOptions", "ControllerEntry", "SPEC_HELP", "SweepParameter", "Task", "load_spec",
           "parse_seeds", "plan_tasks", "run_id_of", "run_campaign", "spec_from_mapping", "sweep_points", "task_id_of"]
