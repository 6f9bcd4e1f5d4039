"""Evaluation helpers shared by the v2 and v3 studies' scripts (pareto.py, fuzzy_worth.py, table_v2.py): run a
gain set on the evaluation seeds through the campaign batch loop (the core's ClosedLoop under the contract, v2
unless told), take medians and the seed spread, and judge the medians against Table 2 under the contract."""

from __future__ import annotations

import json
import math
from typing import Dict, List, Mapping, Optional, Sequence, Tuple

import numpy as np

from afdsc.contract import SCENARIO_CASE, meets_table2, table2_bounds
from afdsc.sim.batch import RunBatch, metric_columns
from afdsc.sim.batch_loop import run_batch
from afdsc.sim.plant import for_contract, grip_torque_bound
from afdsc.sim.scenarios import scenario as scenario_of

#: The evaluation seeds of every published figure (tuning uses 100-102).
EVAL_SEEDS = tuple(range(10))
#: The metrics the scripts take medians of: every metric column of a campaign row but the divergence flag (v3's
#: start slip and run's peak where the rows have them).
METRICS = tuple(name for name in metric_columns("v3") if name != "diverged")


def run(
    kind: str,
    gains: Mapping,
    scenario: str,
    seeds: Sequence[int] = EVAL_SEEDS,
    duration: float = 20.0,
    points: Tuple = ((),),
    contract: str = "v2",
) -> List[Dict[str, object]]:
    """One row per (point, seed) of ``kind`` with ``gains`` on ``scenario`` under ``contract``."""
    batch = RunBatch(
        scenario, kind, json.dumps(gains, sort_keys=True), points, tuple(seeds), float(duration), contract=contract
    )
    return run_batch(batch)


def column(rows: Sequence[Mapping], key: str) -> np.ndarray:
    """A metric over runs; a run that never settles counts as settling at +inf."""
    return np.array([math.inf if r[key] is None else float(r[key]) for r in rows])


def medians(rows: Sequence[Mapping]) -> Dict[str, Optional[float]]:
    out: Dict[str, Optional[float]] = {}
    for key in (k for k in METRICS if k in rows[0]):
        m = float(np.median(column(rows, key)))
        out[key] = None if math.isinf(m) else m
    out["diverged"] = int(sum(bool(r["diverged"]) for r in rows))
    return out


def quartiles(rows: Sequence[Mapping], key: str) -> Tuple[float, float]:
    """The 25th and 75th percentiles over runs (the seed spread a median is read against)."""
    values = column(rows, key)
    return float(np.percentile(values, 25)), float(np.percentile(values, 75))


def ratios(
    med: Mapping[str, Optional[float]], scenario: str, duration: float = 20.0, contract: str = "v2"
) -> List[float]:
    """Median max errors and settling over Table 2's figures under ``contract`` (settling never: the run's end)."""
    x, y, theta, settling = table2_bounds(SCENARIO_CASE[scenario], contract)
    settle = duration if med["settling_time_s"] is None else med["settling_time_s"]
    return [med["max_error_x"] / x, med["max_error_y"] / y, med["max_error_theta"] / theta, settle / settling]


def worst_ratio(
    med: Mapping[str, Optional[float]], scenario: str, duration: float = 20.0, contract: str = "v2"
) -> float:
    return max(ratios(med, scenario, duration, contract))


def meets(med: Mapping[str, Optional[float]], scenario: str, contract: str = "v2") -> bool:
    """Table 2 under the contract on these medians (:func:`afdsc.contract.meets_table2`). v2 (docs/spec.md,
    section 5): the max errors and settling within the case's bounds, slip ≤ 1 %, chattering ≤ 0.3 N·m per
    period; v3 (section 6) its chattering bound, the start's slip and the run's peak command within the
    scenario's grip besides."""
    bound = grip_torque_bound(for_contract(scenario_of(scenario).plant, "v3")) if contract == "v3" else None
    medians = dict(med, max_error={axis: med[f"max_error_{axis}"] for axis in ("x", "y", "theta")})
    return bool(meets_table2(medians, SCENARIO_CASE[scenario], contract, bound))
