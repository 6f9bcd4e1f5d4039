"""Contract v2 evaluation helpers shared by the v2 study's scripts (pareto.py, fuzzy_worth.py, table_v2.py):
run a gain set on the evaluation seeds through the campaign batch loop (the core's ClosedLoop under v2), take
medians and the seed spread, and judge the medians against Table 2 under v2."""

from __future__ import annotations

import json
import math
from typing import Dict, List, Mapping, Optional, Sequence, Tuple

import numpy as np

from afdsc.contract import SCENARIO_CASE, table2_bounds
from afdsc.sim.batch import METRIC_COLUMNS, RunBatch
from afdsc.sim.batch_loop import run_batch

#: The evaluation seeds of every published figure (tuning uses 100-102).
EVAL_SEEDS = tuple(range(10))
#: The metrics the scripts take medians of: every metric column of a campaign row but the divergence flag.
METRICS = tuple(name for name in METRIC_COLUMNS if name != "diverged")


def run(
    kind: str,
    gains: Mapping,
    scenario: str,
    seeds: Sequence[int] = EVAL_SEEDS,
    duration: float = 20.0,
    points: Tuple = ((),),
) -> List[Dict[str, object]]:
    """One row per (point, seed) of ``kind`` with ``gains`` on ``scenario`` under contract v2."""
    batch = RunBatch(
        scenario, kind, json.dumps(gains, sort_keys=True), points, tuple(seeds), float(duration), contract="v2"
    )
    return run_batch(batch)


def column(rows: Sequence[Mapping], key: str) -> np.ndarray:
    """A metric over runs; a run that never settles counts as settling at +inf."""
    return np.array([math.inf if r[key] is None else float(r[key]) for r in rows])


def medians(rows: Sequence[Mapping]) -> Dict[str, Optional[float]]:
    out: Dict[str, Optional[float]] = {}
    for key in METRICS:
        m = float(np.median(column(rows, key)))
        out[key] = None if math.isinf(m) else m
    out["diverged"] = int(sum(bool(r["diverged"]) for r in rows))
    return out


def quartiles(rows: Sequence[Mapping], key: str) -> Tuple[float, float]:
    """The 25th and 75th percentiles over runs (the seed spread a median is read against)."""
    values = column(rows, key)
    return float(np.percentile(values, 25)), float(np.percentile(values, 75))


def ratios(med: Mapping[str, Optional[float]], scenario: str, duration: float = 20.0) -> List[float]:
    """Median max errors and settling over Table 2's figures under v2 (settling never: the run's end)."""
    x, y, theta, settling = table2_bounds(SCENARIO_CASE[scenario], "v2")
    settle = duration if med["settling_time_s"] is None else med["settling_time_s"]
    return [med["max_error_x"] / x, med["max_error_y"] / y, med["max_error_theta"] / theta, settle / settling]


def worst_ratio(med: Mapping[str, Optional[float]], scenario: str, duration: float = 20.0) -> float:
    return max(ratios(med, scenario, duration))


def meets(med: Mapping[str, Optional[float]], scenario: str) -> bool:
    """Table 2 under v2 (docs/spec.md, section 5) on these medians: every ratio ≤ 1, slip ≤ 1 %, chattering
    ≤ 0.3 N·m per period."""
    slip = med["slip_fraction"]
    return worst_ratio(med, scenario) <= 1 and slip is not None and slip <= 0.01 and med["chattering"] <= 0.3
