"""The benchmark contracts' constants and the paper's figures, in one place (docs/spec.md).

Contract v1 is the paper's simulation study as the project reads it: the conditions every figure that is
compared with the paper's Table 2 comes from. Contract v2 (spec section 5) is v1 on a friction-limited floor
in every scenario, with a drive that delays the command by one period and lags it by 2 ms, and three more
conditions for "meets Table 2" (a settling bound of 0.6 s for case A, slip and chattering bounds). Changing
any of these values makes a new contract version, named in the results (``"contract"`` in metrics.json, the
campaign's Parquet rows, tuning files).
"""

from __future__ import annotations

from typing import Dict, Optional, Tuple

from afdsc.common import checks

#: The contract every result names unless it says otherwise (v1 keeps every published v1 figure reproducible).
DEFAULT_CONTRACT = "v1"
CONTRACTS = ("v1", "v2")

#: Controller period Ts (zero-order hold) and the plant's RK4 step, s.
CONTROL_PERIOD = 1e-3
PLANT_SUBSTEP = 1e-4
#: Each wheel torque is saturated at ±this, N·m.
TORQUE_LIMIT = 10.0
#: The robot starts at rest at q_d(0) + this (m, m, rad).
INITIAL_OFFSET = (0.05, -0.05, 0.05)
#: Metrics are taken over [METRIC_START, end] of a 20 s run; see metric_window for other durations.
METRIC_START = 2.0
#: Settled: ‖(e_x, e_y)‖ stays below this, m.
SETTLE_RADIUS = 0.01
#: A run whose position error exceeds this (m) diverged: its metrics are kept but are not a tracking result.
DIVERGED_ERROR = 1.0

#: The paper's Table 2 (simulation): max errors x, y (m), θ (rad) and settling time (s) per case.
PAPER_TABLE2: Dict[str, Tuple[float, float, float, float]] = {
    "A": (0.0038, 0.0029, 0.0021, 0.4),
    "B": (0.0063, 0.0049, 0.0035, 0.8),
}
#: Contract v2's settling bound per case, s: case A's 0.4 s asks for more grip than a dry floor gives
#: (docs/spec.md, section 5); case B's is the paper's.
V2_SETTLING = {"A": 0.6, "B": 0.8}
#: Contract v2: at most this share of the window's control periods with a sliding drive-wheel contact.
V2_MAX_SLIP_FRACTION = 0.01
#: Contract v2: at most this mean |Δτ| of the command per control period, N·m.
V2_MAX_CHATTERING = 0.3
#: Span of the centred moving average that the high-frequency torque RMS subtracts, s.
HF_TORQUE_AVERAGE = 0.02
#: Contract v2's drive: the command of period k acts from period k + 1, through a first-order lag of this, s.
V2_ACTUATOR_DELAY = 1
V2_ACTUATOR_LAG = 0.002
#: Contract v2's floor: μ of the dry floor, spin inertia of a driven wheel (kg·m²), share of the weight on
#: the two driven wheels.
V2_FLOOR_MU = 0.8
V2_WHEEL_INERTIA = 0.002
V2_DRIVE_LOAD_FRACTION = 0.8

#: The contract the room experiment's plants follow (``afdsc demo``'s simulated robot and the board emulator's
#: plant): v2, so that the demo shows the controller a motor will take.
ROOM_EXPERIMENT_CONTRACT = "v2"

#: Which Table 2 case each scenario of the study is judged against.
SCENARIO_CASE = {"paper-a": "A", "slip": "A", "paper-b": "B", "paper-b50": "B", "load-step": "B"}

#: Plant mass of each case, kg: A is the nominal robot, B carries the experiment's load, B50 is Table 2's case B
#: (five times the nominal mass, disturbed). The room experiment runs A and B.
CASE_MASS = {"A": 10.0, "B": 30.0, "B50": 50.0}
EXPERIMENT_CASES = ("A", "B")
#: The paper's Table 3 (experiment, three runs per case): ranges over the runs.
PAPER_TABLE3 = {
    "A": {
        "x_e": (0.0062, 0.0071),
        "y_e": (0.0042, 0.0051),
        "theta_e": (0.0031, 0.0040),
        "avoidance_time_s": (0.78, 0.86),
    },
    "B": {
        "x_e": (0.0095, 0.0105),
        "y_e": (0.0069, 0.0081),
        "theta_e": (0.0049, 0.0053),
        "avoidance_time_s": (1.00, 1.73),
    },
}


def check_contract(contract: str, where: str = "contract") -> str:
    """The contract's name if it is one this version runs; else one clear error naming ``where``."""
    if contract not in CONTRACTS:
        checks.fail(where, f"expected one of {list(CONTRACTS)}, got {contract!r}")
    return contract


def table2_bounds(case: str, contract: str = DEFAULT_CONTRACT) -> Tuple[float, float, float, float]:
    """Table 2's max errors x, y (m), θ (rad) and the settling bound (s) of a case under a contract: v1 the
    paper's figures, v2 the same maxima with v2's settling bounds."""
    x, y, theta, settling = PAPER_TABLE2[case]
    if check_contract(contract) == "v2":
        settling = V2_SETTLING[case]
    return x, y, theta, settling


def meets_table2(medians: Dict[str, object], case: str, contract: str = DEFAULT_CONTRACT) -> Optional[bool]:
    """Whether median metrics (``afdsc.metrics``' shape) meet Table 2 under the contract (docs/spec.md): max
    errors and settling at or under the case's bounds, and under v2 also the slip fraction and chattering
    bounds. None when a metric the contract needs is missing."""
    x, y, theta, settling = table2_bounds(case, contract)
    mx, settle = medians["max_error"], medians["settling_time_s"]
    ok = mx["x"] <= x and mx["y"] <= y and mx["theta"] <= theta and settle is not None and settle <= settling
    if contract == "v2":
        slip, chattering = medians.get("slip_fraction"), medians.get("chattering")
        if slip is None or chattering is None:
            return None
        ok = ok and slip <= V2_MAX_SLIP_FRACTION and chattering <= V2_MAX_CHATTERING
    return bool(ok)


def metric_window(duration: float) -> Tuple[float, float]:
    """The metric window of a run of ``duration`` s: [2, 20] s for the contract's 20 s, [min(2, T/2), T] otherwise."""
    return min(METRIC_START, duration / 2), duration


__all__ = [
    "CASE_MASS",
    "CONTRACTS",
    "HF_TORQUE_AVERAGE",
    "EXPERIMENT_CASES",
    "CONTROL_PERIOD",
    "DEFAULT_CONTRACT",
    "DIVERGED_ERROR",
    "INITIAL_OFFSET",
    "METRIC_START",
    "PAPER_TABLE2",
    "PAPER_TABLE3",
    "PLANT_SUBSTEP",
    "ROOM_EXPERIMENT_CONTRACT",
    "SCENARIO_CASE",
    "SETTLE_RADIUS",
    "TORQUE_LIMIT",
    "V2_ACTUATOR_DELAY",
    "V2_ACTUATOR_LAG",
    "V2_DRIVE_LOAD_FRACTION",
    "V2_FLOOR_MU",
    "V2_MAX_CHATTERING",
    "V2_MAX_SLIP_FRACTION",
    "V2_SETTLING",
    "V2_WHEEL_INERTIA",
    "check_contract",
    "meets_table2",
    "metric_window",
    "table2_bounds",
]
