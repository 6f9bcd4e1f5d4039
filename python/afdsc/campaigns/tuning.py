"""Gain tuning with Optuna: ``afdsc tune --controller NAME --scenario S... --budget N``.

Objective (the same for every controller, the one the stored tuned gains were chosen with):

    J = max over the scenarios of max( median max|e_x| / X, median max|e_y| / Y, median max|e_θ| / Θ,
                                        median settling time / T_s )

with (X, Y, Θ, T_s) the paper's Table 2 figures of the scenario's case (case A: 3.8 mm, 2.9 mm, 2.1 mrad,
0.4 s for ``paper-a`` and ``slip``; case B: 6.3 mm, 4.9 mm, 3.5 mrad, 0.8 s for ``paper-b``, ``paper-b50``
and ``load-step``), medians over the tuning seeds (default 100-102: NOT the evaluation seeds 0-9, so a
results table on seeds 0-9 is out of sample); a run that never settles counts as settling at the end of the
run. J ≤ 1 means every Table 2 figure is met. **Torque limit**: a scenario whose median peak |τ| in the window
reaches 99.9 % of the 10 N·m limit (saturating in steady state) adds 1 to its score; the same condition is
given to Optuna's TPE sampler as a constraint.

**Contract v2** (``--contract v2``): the same objective on the v2 plant with v2's settling bounds (0.6 s for
case A, 0.8 s for B), and two more constraints, each adding 1 plus its relative excess to a scenario's score
(and given to TPE): the median chattering (mean |Δτ| of the command per period) at most ``--max-chattering``
(default 0.3 N·m, v2's bound; a bound may be given under v1 too), and on the dry-floor scenarios the slip
fraction of the worst tuning seed at most 1 %. Under v2 the tuning seeds are 100-105 by default. The search spaces are the ``tuned-v2`` entries of :data:`SPACES`: AFDSC and DSC
from the core's preset v2 (the law on the estimator's state; the estimator's pose gain and assumed odometry
noise tuned with the law's),
SMC and Kanayama with a first-order low-pass on the measured velocity, its time constant tuned with the rest.

**Contract v3** (``--contract v3``, variant ``tuned-v3``): the same spaces as ``tuned-v2`` on the v3 plant (the
friction-circle tyre, the IMU given to every controller), AFDSC and DSC starting from the core's preset v3 (its
traction bound, grip estimate and governor kept as the preset has them, the estimator's ranges around v3's),
SMC and Kanayama from their v2 starts, v3's chattering bound (0.1 N·m) by default, the slip bound as under v2, and two more constraints on the dry-floor scenarios, each adding 1 plus its relative
excess: the worst tuning seed's slip fraction over the start ([0, 2) s) at most 5 %, and the median peak command
over the whole run at most 1.25 μ N_w r of the scenario's plant (2.35 N·m at 10 kg on μ = 0.8).

Search (``--sampler``): the first trial is the controller's hand-set start point
(``afdsc.control.presets.START_GAINS``); then either Optuna's TPE (``tpe``, multivariate, seeded) or the
procedure the stored gains came from (``lhs-local``: a Latin hypercube, then Gaussian steps around the best), over log-uniform ranges,
:data:`SPACES` (the ranges of ``benchmarks/tune.py``). Trials are evaluated in rounds of
``--parallel`` as campaign batches on Dask (a LocalCluster, or ``--scheduler``), so a round's trials and
scenarios run in parallel; rounds of a fixed size keep a seeded study reproducible whatever the cluster.
The budget N counts trials, the same N for every controller.

Output (``--out FILE.json``): the layout of ``control/tuned_gains.json``, ``{"contract", "procedure",
"variants": {VARIANT: {KIND: {"gains", "objective", "detail", "evaluations", "history"}}}}``, merged into an
existing file, plus ``"controller_kwargs"`` for AFDSC/DSC: the keyword arguments of ``afdsc.Controller``
with the fuzzy system as a mapping; :func:`controller_from_json` builds the controller from it.
"""

from __future__ import annotations

import copy
import json
import math
import os
import time
from dataclasses import dataclass
from typing import Any, Dict, List, Mapping, Optional, Sequence, Tuple

import numpy as np

from afdsc.campaigns.samplers import tune_lhs_local, tune_tpe
from afdsc.common.files import atomic_write
from afdsc.common.progress import progress_bar
from afdsc.contract import (
    DEFAULT_CONTRACT,
    SCENARIO_CASE,
    TORQUE_LIMIT,
    V2_MAX_SLIP_FRACTION,
    V3_MAX_SLIP_FRACTION_START,
    check_contract,
    max_chattering,
    metric_window,
    table2_bounds,
)
from afdsc.control.presets import START_GAINS, controller_kwargs, v2_start_gains, v3_start_gains
from afdsc.sim.batch import RunBatch

VARIANTS = ("tuned", "tuned-w1", "tuned-v2", "tuned-v3")
#: The contract each tuned variant is tuned under.
VARIANT_CONTRACT = {"tuned": "v1", "tuned-w1": "v1", "tuned-v2": "v2", "tuned-v3": "v3"}
#: Tuning seeds (never the evaluation seeds 0-9): v1's three, and under v2 and v3 six, since a gain set on a
#: friction-limited floor can be bistable at the start (spinning its wheels for good on some seeds, not on others).
V1_TUNING_SEEDS = (100, 101, 102)
V2_TUNING_SEEDS = (100, 101, 102, 103, 104, 105)
#: Scenarios on a uniform dry floor under v2 and v3, where the slip bounds apply (the slip scenario's wet band
#: forces sliding whatever the controller does).
DRY_SCENARIOS = ("paper-a", "paper-b", "paper-b50", "load-step")


#: "tpe": Optuna's TPE; "lhs-local": the stored gains' procedure (start point, Latin hypercube over half the rest of
#: the budget, then Gaussian steps in log space around the best, σ 0.5 → 0.05), which reproduces
#: python/afdsc/control/tuned_gains.json given its budget (80), seeds (100-102), duration (10 s) and seed 0.
SAMPLERS = ("tpe", "lhs-local")
SEARCH_NAMES = {"tpe": "Optuna TPE", "lhs-local": "Latin hypercube, then local Gaussian steps"}


_CORE_LAW = [
    ("c1_xy", 1, 100),
    ("c1_theta", 1, 100),
    ("lam_xy", 1, 100),
    ("lam_theta", 1, 100),
    ("c2", 0.01, 5),
    ("filter_time", 0.001, 0.05),
]


_FUZZY = [("fuzzy_scale", 0.1, 10), ("e_range", 0.001, 0.1), ("de_range", 0.01, 1)]


_IMPROVED = [("heading_weight", 1e-4, 1), ("boundary_layer", 1e-4, 0.1)]


_C3 = [("c3_xy", 1, 300), ("c3_theta", 1, 300)]


#: Under v2: the v2 universes reach past v1's (preset v2 sits at e_range 0.1, de_range 0.5); the estimator's
#: pose gain and the odometry noise it assumes (which sets the velocity estimate's bandwidth: three times the
#: preset's halves the default's chattering at the same J), as the baselines get their velocity filter.
_FUZZY_V2 = [("fuzzy_scale", 0.1, 10), ("e_range", 0.002, 0.5), ("de_range", 0.01, 5)]
_ESTIMATOR = [("pose_gain", 0.002, 0.2), ("odometry_noise", 5e-6, 5e-4)]
_VELOCITY_FILTER = [("velocity_filter", 1e-4, 0.05)]
_SMC = [("lam_xy", 1, 100), ("lam_theta", 1, 100), ("k", 0.01, 5), ("K_xy", 1, 300), ("K_theta", 1, 300)]
_KANAYAMA = [("kx", 0.5, 100), ("ky", 1, 2000), ("ktheta", 0.5, 200), ("kv", 1, 500), ("kw", 1, 500)]


#: (name, low, high) of each tuned parameter per (controller, variant); all log-uniform. "tuned-w1" is the
#: printed law (w_θ = 1, sgn, no reference acceleration), "tuned" the AFDSC-W variant (weighted inverses, boundary layer).
SPACES: Dict[Tuple[str, str], List[Tuple[str, float, float]]] = {
    ("afdsc", "tuned-w1"): _CORE_LAW + _FUZZY,
    ("dsc", "tuned-w1"): _CORE_LAW + _C3,
    ("afdsc", "tuned"): _CORE_LAW + _FUZZY + _IMPROVED,
    ("dsc", "tuned"): _CORE_LAW + _C3 + _IMPROVED,
    ("smc", "tuned"): _SMC + _IMPROVED,
    ("kanayama", "tuned"): _KANAYAMA,
    ("afdsc", "tuned-v2"): _CORE_LAW + _FUZZY_V2 + _IMPROVED + _ESTIMATOR,
    ("dsc", "tuned-v2"): _CORE_LAW + _C3 + _IMPROVED + _ESTIMATOR,
    ("smc", "tuned-v2"): _SMC + _IMPROVED + _VELOCITY_FILTER,
    ("kanayama", "tuned-v2"): _KANAYAMA + _VELOCITY_FILTER,
}
#: Under v3 preset v3 trusts its encoders over tens of milliseconds only (odometry noise 3e-3 against v2's 4e-5:
#: the fused IMU carries the faster motion) and the pose over about 200 ms: the estimator's ranges around those.
_ESTIMATOR_V3 = [("pose_gain", 0.001, 0.05), ("odometry_noise", 3e-4, 3e-2)]
# under v3 the same spaces as under v2, searched on v3's plant, AFDSC's and DSC's estimator around preset v3's
SPACES.update({(kind, "tuned-v3"): space for (kind, variant), space in list(SPACES.items()) if variant == "tuned-v2"})
SPACES[("afdsc", "tuned-v3")] = _CORE_LAW + _FUZZY_V2 + _IMPROVED + _ESTIMATOR_V3
SPACES[("dsc", "tuned-v3")] = _CORE_LAW + _C3 + _IMPROVED + _ESTIMATOR_V3


@dataclass(frozen=True)
class TuneConfig:
    controller: str
    scenarios: Tuple[str, ...]
    budget: int
    variant: str = "tuned"
    #: Tuning seeds; None: 100-102 under v1 (the stored v1 gains' procedure), 100-105 under v2 and v3.
    seeds: Optional[Tuple[int, ...]] = None
    duration: float = 10.0
    parallel: int = 4
    sampler_seed: int = 0
    simulator: str = "contract-v1"
    sampler: str = "tpe"
    contract: str = DEFAULT_CONTRACT
    #: Median chattering bound, N·m per period (None: the contract's, v2's 0.3 or v3's 0.1; none under v1).
    max_chattering: Optional[float] = None

    def __post_init__(self) -> None:
        check_contract(self.contract, "--contract")
        if self.seeds is None:
            object.__setattr__(self, "seeds", V1_TUNING_SEEDS if self.contract == "v1" else V2_TUNING_SEEDS)
        if VARIANT_CONTRACT.get(self.variant, self.contract) != self.contract:
            raise ValueError(
                f"--variant: {self.variant!r} is tuned under contract {VARIANT_CONTRACT[self.variant]}, "
                f"not {self.contract}; use {[v for v, c in VARIANT_CONTRACT.items() if c == self.contract]}"
            )
        if self.max_chattering is not None and not (
            isinstance(self.max_chattering, (int, float))
            and math.isfinite(self.max_chattering)
            and self.max_chattering > 0
        ):
            raise ValueError(f"--max-chattering: needs a number of N·m per period > 0, got {self.max_chattering!r}")
        if self.sampler not in SAMPLERS:
            raise ValueError(f"--sampler: expected one of {SAMPLERS}, got {self.sampler!r}")
        if (self.controller, self.variant) not in SPACES:
            known = sorted({k for k, _ in SPACES})
            raise ValueError(
                f"--controller/--variant: no search space for {self.controller!r} ({self.variant!r}); "
                f"controllers {known}, variants {sorted({v for _, v in SPACES})}"
            )
        if not self.scenarios:
            raise ValueError("--scenario: name at least one scenario")
        for s in self.scenarios:
            if s not in SCENARIO_CASE:
                raise ValueError(
                    f"--scenario: {s!r} has no Table 2 case to score against; expected one of {sorted(SCENARIO_CASE)}"
                )
        if isinstance(self.budget, bool) or not isinstance(self.budget, int) or self.budget < 1:
            raise ValueError(f"--budget: needs an integer number of trials >= 1, got {self.budget!r}")
        if self.parallel < 1:
            raise ValueError(f"--parallel: needs >= 1, got {self.parallel}")
        if not self.duration >= 0.5:
            raise ValueError(f"--duration: needs >= 0.5 s, got {self.duration}")
        if not self.seeds:
            raise ValueError("--seeds: needs at least one seed")

    @property
    def space(self) -> List[Tuple[str, float, float]]:
        return SPACES[(self.controller, self.variant)]

    @property
    def chattering_bound(self) -> Optional[float]:
        """The chattering bound the search keeps: the one given, else the contract's (v2 0.3, v3 0.1, v1 none)."""
        if self.max_chattering is not None:
            return float(self.max_chattering)
        return max_chattering(self.contract)


def start_gains(kind: str, variant: str, simulator: str = "contract-v1") -> dict:
    """The hand-set starting point; "tuned-w1" turns off the improvements (w_θ = 1, sgn, no feedforward);
    "tuned-v2" starts from :func:`afdsc.control.presets.v2_start_gains`, "tuned-v3" from
    :func:`afdsc.control.presets.v3_start_gains`."""
    if variant == "tuned-v2":
        return v2_start_gains(kind)
    if variant == "tuned-v3":
        return v3_start_gains(kind)
    gains = copy.deepcopy(START_GAINS[kind])
    if variant == "tuned-w1":
        gains.update(heading_weight=1.0, boundary_layer=0.0, feedforward=False)
    return gains


def read_parameter(gains: Mapping[str, Any], name: str) -> float:
    """The value of a search parameter in a gains dict ('c1_xy' is c1's x component, 'c1_theta' its θ one)."""
    for suffix, axis in (("_xy", 0), ("_theta", 2)):
        key = name[: -len(suffix)]
        if name.endswith(suffix) and isinstance(gains.get(key), list):
            return float(gains[key][axis])
    if name in ("fuzzy_scale", "e_range", "de_range"):
        return float(gains["fuzzy"]["scale" if name == "fuzzy_scale" else name])
    if name in _ESTIMATOR_KEYS:
        value = gains["estimator"][name]
        return float(value[0] if isinstance(value, list) else value)
    value = gains[name]
    return float(value[0] if isinstance(value, list) else value)


def apply_parameters(base: Mapping[str, Any], params: Mapping[str, float]) -> dict:
    """Gains with the search parameters set: '_xy' sets x and y, '_theta' the heading axis."""
    gains = copy.deepcopy(dict(base))
    for name, value in params.items():
        value = float(value)
        if name in ("fuzzy_scale", "e_range", "de_range"):
            gains["fuzzy"]["scale" if name == "fuzzy_scale" else name] = value
        elif name in _ESTIMATOR_KEYS:
            gains.setdefault("estimator", {})[name] = value
        elif name.endswith("_xy") and isinstance(gains.get(name[:-3]), list):
            key = name[:-3]
            gains[key] = [value, value, gains[key][2]]
        elif name.endswith("_theta") and isinstance(gains.get(name[:-6]), list):
            key = name[:-6]
            gains[key] = [gains[key][0], gains[key][1], value]
        elif isinstance(gains.get(name), list):
            gains[name] = [value] * len(gains[name])
        else:
            gains[name] = value
    return gains


#: Search parameters that are options of the controller's estimator (``gains["estimator"][name]``).
_ESTIMATOR_KEYS = tuple(name for name, _, _ in _ESTIMATOR)


def _median(values: Sequence[Optional[float]], missing: float) -> float:
    return float(np.median([missing if v is None else float(v) for v in values]))


def scenario_score(
    rows: Sequence[Mapping[str, Any]],
    scenario: str,
    duration: float,
    contract: str = DEFAULT_CONTRACT,
    max_chattering: Optional[float] = None,
) -> Tuple[float, dict]:
    """One scenario's term of J from its runs' metric rows (see the module docstring). The detail names each
    constraint's excess (> 0: broken): ``peak_torque_excess`` (N·m), and where they apply
    ``chattering_excess`` (N·m), ``slip_excess``, and under v3 ``slip_start_excess`` and
    ``peak_torque_run_excess`` (N·m)."""
    x, y, theta, settling = table2_bounds(SCENARIO_CASE[scenario], contract)
    medians = [_median([r[f"max_error_{axis}"] for r in rows], math.inf) for axis in ("x", "y", "theta")]
    # afdsc.metrics' median: a run that never settles counts as +inf; a median that never settles counts as
    # settling at the end of the run
    settle = _median([r["settling_time_s"] for r in rows], math.inf)
    settle = duration if math.isinf(settle) else settle
    peak = _median([r["peak_torque_nm"] for r in rows], math.inf)
    ratios = [medians[0] / x, medians[1] / y, medians[2] / theta, settle / settling]
    score = max(ratios) if all(math.isfinite(r) for r in ratios) else 1e3
    if peak >= 0.999 * TORQUE_LIMIT:
        score += 1.0
    detail: Dict[str, Any] = {"ratios": [round(r, 4) for r in ratios], "peak_torque_nm": round(peak, 3)}
    excess = {"peak_torque_excess": peak - 0.999 * TORQUE_LIMIT}
    if max_chattering is not None:
        chattering = _median([r["chattering"] for r in rows], math.inf)
        detail["chattering"] = round(chattering, 4)
        excess["chattering_excess"] = chattering - max_chattering
        if chattering > max_chattering:
            score += 1.0 + min(chattering / max_chattering - 1.0, 100.0)

    def bounded(name: str, value: float, bound: float) -> float:
        excess[name] = value - bound
        return 1.0 + min(value / bound - 1.0, 100.0) if value > bound else 0.0

    if contract != "v1" and scenario in DRY_SCENARIOS:
        # the worst seed, not the median: a gain set that spins its wheels for good on one seed in six is one
        # no builder would flash, and the median of a few seeds hides it (measured: a set whose median slip
        # over seeds 100-102 was 0 slipped 100 % of the time on 7 of the seeds 0-9)
        slip = max(1.0 if r["slip_fraction"] is None else float(r["slip_fraction"]) for r in rows)
        detail["slip_fraction"] = round(slip, 5)
        score += bounded("slip_excess", slip, V2_MAX_SLIP_FRACTION)
    if contract == "v3" and scenario in DRY_SCENARIOS:
        start = max(1.0 if r["slip_fraction_start"] is None else float(r["slip_fraction_start"]) for r in rows)
        detail["slip_fraction_start"] = round(start, 5)
        score += bounded("slip_start_excess", start, V3_MAX_SLIP_FRACTION_START)
        peak_run = _median([r["peak_torque_nm_run"] for r in rows], math.inf)
        detail["peak_torque_nm_run"] = round(peak_run, 3)
        score += bounded("peak_torque_run_excess", peak_run, _grip_bound(scenario))
    detail["excess"] = {k: round(v, 5) for k, v in excess.items()}
    return min(score, 1e3), detail


def _grip_bound(scenario: str) -> float:
    """Contract v3's bound on a scenario's peak command: the grip of its plant under v3."""
    from afdsc.sim.plant import for_contract, grip_torque_bound
    from afdsc.sim.scenarios import scenario as scenario_of

    return grip_torque_bound(for_contract(scenario_of(scenario).plant, "v3"))


def _evaluate(batch: RunBatch) -> List[Dict[str, Any]]:
    from afdsc.sim.batch_loop import run_batch

    try:
        return run_batch(batch)
    except (ValueError, RuntimeError, FloatingPointError) as error:  # gains the controller refuses: worst score
        return [{"error": str(error)}]


class _Evaluator:
    """Scores rounds of gains: each (gains, scenario) is one campaign batch, on Dask when a client is given."""

    def __init__(self, config: TuneConfig, client, progress=None, journal=None):
        self.config, self.client, self.progress = config, client, progress
        self.journal = journal  # a TrialJournal: batches evaluated before an interruption are not run again

    def __call__(self, gains_list: Sequence[dict]) -> List[Tuple[float, dict, Dict[str, float]]]:
        config = self.config
        batches = [
            RunBatch(
                scenario=scenario,
                controller=config.controller,
                gains_json=json.dumps(gains, sort_keys=True),
                points=((),),
                seeds=tuple(config.seeds),
                duration=config.duration,
                simulator=config.simulator,
                contract=config.contract,
            )
            for gains in gains_list
            for scenario in config.scenarios
        ]
        results = [None if self.journal is None else self.journal.get(b) for b in batches]
        todo = [i for i, rows in enumerate(results) if rows is None]
        if self.client is None:
            computed = [_evaluate(batches[i]) for i in todo]
        else:
            computed = self.client.gather(self.client.map(_evaluate, [batches[i] for i in todo], pure=False, retries=2))
        for i, rows in zip(todo, computed):
            results[i] = rows
        if self.journal is not None:
            self.journal.record([batches[i] for i in todo], computed)
        scored = []
        for i in range(len(gains_list)):
            worst, detail = 0.0, {}
            excess: Dict[str, float] = {}
            for j, scenario in enumerate(config.scenarios):
                rows = results[i * len(config.scenarios) + j]
                if "error" in rows[0]:
                    score, info = 1e3, {"error": rows[0]["error"]}
                else:
                    score, info = scenario_score(
                        rows, scenario, config.duration, config.contract, config.chattering_bound
                    )
                    # a constraint is kept at <= 0; how far inside does not matter
                    for name, value in info.pop("excess").items():
                        excess[name] = max(excess.get(name, 0.0), value)
                detail[scenario] = info
                worst = max(worst, score)
            scored.append((min(worst, 1e3), detail, excess))
        if self.progress is not None:
            self.progress.update(len(gains_list))
        return scored


def tune(config: TuneConfig, client=None, log=print, journal: Optional[str] = None) -> dict:
    """Runs the search; returns the tuned_gains.json entry (gains, objective, detail, evaluations, history).

    ``journal``: a file that records every evaluation as it comes back; a rerun with the same configuration
    after an interruption (Ctrl-C) evaluates only what the journal lacks (:mod:`afdsc.campaigns.journal`).
    The caller removes it once the result is written."""
    from afdsc.campaigns.journal import TrialJournal

    began = time.perf_counter()
    search = tune_lhs_local if config.sampler == "lhs-local" else tune_tpe
    base = start_gains(config.controller, config.variant, config.simulator)
    start = {name: read_parameter(base, name) for name, _, _ in config.space}
    record = None if journal is None else TrialJournal(journal)
    if record is not None and record.loaded:
        log(f"resuming from {journal}: {record.loaded} evaluations of an interrupted run")
    with progress_bar(config.budget, f"tune {config.controller}/{config.variant}", unit="trial") as bar:
        evaluate = _Evaluator(config, client, bar, record)
        best, history = search(
            config, evaluate, log, start, lambda params: apply_parameters(base, params), constraint_names(config)
        )
    log(
        f"{config.controller}/{config.variant}: best J = {best['objective']:.4f} (trial {best['trial']}) after "
        f"{len(history)} trials, {time.perf_counter() - began:.0f} s"
    )
    entry = {
        "gains": best["gains"],
        "objective": best["objective"],
        "detail": best["detail"],
        "evaluations": len(history),
        "history": history,
        "best_trial": best["trial"],
    }
    if config.controller in ("afdsc", "dsc"):
        entry["controller_kwargs"] = controller_kwargs(config.controller, best["gains"])
    return entry


def constraint_names(config: TuneConfig) -> List[str]:
    """The constraints the search keeps (each ≤ 0 when kept): the torque limit, and where they apply the
    chattering bound, the slip bound (v2, v3) and v3's bounds on the start's slip and the run's peak torque."""
    names = ["peak_torque_excess"]
    if config.chattering_bound is not None:
        names.append("chattering_excess")
    dry = any(s in DRY_SCENARIOS for s in config.scenarios)
    if config.contract != "v1" and dry:
        names.append("slip_excess")
    if config.contract == "v3" and dry:
        names += ["slip_start_excess", "peak_torque_run_excess"]
    return names


def read_output(path: str, config: TuneConfig) -> Dict[str, Any]:
    """The tuned_gains.json-style file the result will merge into (a new one if none), checked to hold gains
    of the run's contract: one file names one contract."""
    doc: Dict[str, Any] = {"contract": config.contract, "variants": {}}
    if os.path.exists(path):
        try:
            with open(path, encoding="utf-8") as handle:
                doc = json.load(handle)
        except (OSError, ValueError) as error:
            raise ValueError(f"--out: cannot read {path} as a tuned-gains JSON file: {error}") from None
    if doc.get("contract", config.contract) != config.contract:
        raise ValueError(
            f"--out: {path} holds gains tuned under contract {doc['contract']}, this run is {config.contract}; "
            "write it to another file"
        )
    return doc


def write_result(path: str, config: TuneConfig, entry: dict) -> None:
    """Merges the entry into a tuned_gains.json-style file (written atomically)."""
    doc = read_output(path, config)
    entry = dict(entry, contract=config.contract)
    doc.setdefault("variants", {}).setdefault(config.variant, {})[config.controller] = entry
    doc.setdefault("procedures", {})[f"{config.variant}/{config.controller}"] = {
        "tool": f"afdsc tune ({SEARCH_NAMES[config.sampler]}, rounds of trials on Dask)",
        "objective": OBJECTIVE_TEXT,
        "scenarios": list(config.scenarios),
        "seeds": list(config.seeds),
        "duration_s": config.duration,
        "window_s": list(metric_window(config.duration)),
        "budget": config.budget,
        "parallel": config.parallel,
        "sampler": config.sampler,
        "sampler_seed": config.sampler_seed,
        "simulator": config.simulator,
        "contract": config.contract,
        "max_chattering_nm": config.chattering_bound,
        "command": command_of(config, path),
    }
    atomic_write(path, json.dumps(doc, indent=2) + "\n")


OBJECTIVE_TEXT = (
    "max over scenarios of (median max error / Table 2) and (median settling / Table 2), case A "
    "for paper-a and slip, case B otherwise; +1 if the median peak |tau| in the window reaches 10 N m; "
    "under a chattering bound +1 + relative excess if the median chattering exceeds it; under v2 and v3 settling "
    "bounds 0.6 s (A) / 0.8 s (B) and +1 + relative excess if a dry scenario's worst-seed slip fraction exceeds 1 %; "
    "under v3 also +1 + relative excess if a dry scenario's worst-seed slip fraction over [0, 2) s exceeds 5 % or "
    "its median peak command over the run exceeds 1.25 mu N_w r"
)


def command_of(config: TuneConfig, path: str) -> str:
    seeds = ",".join(str(s) for s in config.seeds)
    extra = "" if config.contract == DEFAULT_CONTRACT else f" --contract {config.contract}"
    if config.max_chattering is not None:
        extra += f" --max-chattering {config.max_chattering:g}"
    return (
        f"afdsc tune --controller {config.controller} --variant {config.variant}{extra} --scenario "
        f"{' '.join(config.scenarios)} --budget {config.budget} --seeds {seeds} --duration {config.duration:g} "
        f"--parallel {config.parallel} --sampler {config.sampler} --sampler-seed {config.sampler_seed} --out {path}"
    )


__all__ = [
    "DRY_SCENARIOS",
    "OBJECTIVE_TEXT",
    "SAMPLERS",
    "SEARCH_NAMES",
    "SPACES",
    "TuneConfig",
    "V1_TUNING_SEEDS",
    "V2_TUNING_SEEDS",
    "VARIANTS",
    "VARIANT_CONTRACT",
    "apply_parameters",
    "command_of",
    "constraint_names",
    "read_output",
    "read_parameter",
    "scenario_score",
    "start_gains",
    "tune",
    "write_result",
]
