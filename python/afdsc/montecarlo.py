"""One campaign task: a batch of closed-loop runs stepped together, one metrics row per run.

This is the seam between the campaign machinery (``afdsc.campaign``: specs, Dask, Parquet) and the
simulator. :func:`run_batch` takes a :class:`RunBatch` (scenario, controller and its gains, a few plant
parameter points, seeds, duration) and returns one flat dict per run (point × seed). All runs of a batch
share one controller configuration, so they go through ONE ``BatchController``-driven tracker of
N = points × seeds robots; robots of one plant point share one vectorised plant. The loop costs one
Python iteration per control period for the whole batch, never one per run.

Metrics are contract v1's (spec section 4) computed on the TRUE pose, streamed period by period so that a
batch of thousands of 20 s runs needs no trajectory memory; ``tests/test_campaign.py`` checks the stream
against the whole-trajectory definition.

Two simulators sit behind the seam:

- ``contract-v1``: the project's simulator (``afdsc.sim``: true-robot plant in Rust, contract v1's
  sensors, scenarios and baselines). This is what every published campaign runs.
- ``minimal``: a small NumPy reduced-dynamics plant (spec section 1, no slip, exact velocities, pose noise
  only) that exists so the campaign machinery can be tested without the full simulator. Rows say which
  simulator made them; never report a ``minimal`` figure as a contract result.
"""

from __future__ import annotations

import json
import math
import time
from dataclasses import dataclass
from typing import Dict, List, Optional, Sequence, Tuple

import numpy as np

CONTRACT_VERSION = "v1"
SIMULATORS = ("contract-v1", "minimal")
CONTROL_PERIOD = 1e-3  # Ts of contract v1
#: Contract v1's metric window starts at 2 s; a run shorter than 4 s starts it half way (as afdsc.sim does).
METRIC_START = 2.0
SETTLE_RADIUS = 0.01

#: Plant parameters a campaign may sweep (``plant.NAME`` in a spec), with what they are.
PLANT_PARAMETERS: Dict[str, str] = {
    "mass": "plant mass, kg (inertia follows contract v1's I = 0.56 m / 10 unless plant.inertia is given)",
    "inertia": "plant yaw inertia about the axle midpoint, kg·m²",
    "rolling_resistance": "Coulomb rolling-resistance coefficient c_rr of the friction law (contract v1: 0.015)",
    "viscous_linear": "viscous friction on v, N·s/m (contract v1: 0.5)",
    "viscous_angular": "viscous friction on ω, N·m·s (contract v1: 0.1)",
    "mu": "terrain (floor) friction coefficient: turns the wheel-slip model on",
    "disturbance_amplitude": "amplitude of the sinusoidal wheel-torque disturbance, N·m (paper-b50: 0.5)",
    "disturbance_noise": "σ of the Gaussian wheel-torque disturbance per control period, N·m (paper-b50: 0.2)",
}

METRIC_COLUMNS = (
    "max_error_x", "max_error_y", "max_error_theta", "rms_error_x", "rms_error_y", "rms_error_theta",
    "settling_time_s", "peak_torque_nm", "effort", "chattering", "diverged",
)

#: Error (m) past which a run counts as diverged: its metrics stay in the row but are not a tracking result.
DIVERGED_ERROR = 1.0


def _frozen_json(value) -> str:
    return json.dumps(value, sort_keys=True, separators=(",", ":"))


@dataclass(frozen=True)
class RunBatch:
    """What one task runs. ``gains_json`` is the controller's full gains dict as canonical JSON (so the
    batch is hashable and its identity is its content); ``points`` are plant overrides, one tuple of
    (name, value) pairs per point, names from :data:`PLANT_PARAMETERS`."""

    scenario: str
    controller: str
    gains_json: str
    points: Tuple[Tuple[Tuple[str, float], ...], ...]
    seeds: Tuple[int, ...]
    duration: float = 20.0
    simulator: str = "contract-v1"

    def __post_init__(self) -> None:
        if self.simulator not in SIMULATORS:
            raise ValueError(f"simulator: expected one of {SIMULATORS}, got {self.simulator!r}")
        if not (math.isfinite(self.duration) and self.duration >= 10 * CONTROL_PERIOD):
            raise ValueError(f"duration: must be >= {10 * CONTROL_PERIOD} s, got {self.duration}")
        if not self.points:
            raise ValueError("points: a batch needs at least one plant point (an empty tuple is the scenario as is)")
        if not self.seeds:
            raise ValueError("seeds: a batch needs at least one seed")
        for point in self.points:
            for name, value in point:
                if name not in PLANT_PARAMETERS:
                    raise ValueError(f"plant.{name}: unknown plant parameter, expected one of {sorted(PLANT_PARAMETERS)}")
                if not (isinstance(value, (int, float)) and math.isfinite(value)):
                    raise ValueError(f"plant.{name}: must be a finite number, got {value!r}")
        json.loads(self.gains_json)

    @property
    def gains(self) -> dict:
        return json.loads(self.gains_json)

    @property
    def runs(self) -> int:
        return len(self.points) * len(self.seeds)


def metric_window(duration: float) -> Tuple[float, float]:
    """Contract v1's [2, 20] s window; [min(2, T/2), T] for another duration T (afdsc.sim's choice)."""
    return min(METRIC_START, duration / 2), duration


class StreamingMetrics:
    """Contract v1's metrics for N robots, updated once per control period (no trajectory kept).

    ``update(k, t, error, torque)``: sample k at time t, ``error`` (N, 3) true pose minus reference,
    ``torque`` (N, 2) applied over [t, t + Ts). Same definitions as the whole-trajectory metrics: max and
    RMS of |e| over the window, peak |τ| and ∫‖τ‖² dt and mean |Δτ| per period over the window, settling
    time = first t after which ‖(e_x, e_y)‖ stays below 1 cm to the end, counted from t = 0.
    """

    def __init__(self, n: int, window: Tuple[float, float], dt: float, settle_radius: float = SETTLE_RADIUS):
        self.window, self.dt, self.settle_radius = window, dt, settle_radius
        self.max_abs = np.zeros((n, 3))
        self.sum_sq = np.zeros((n, 3))
        self.count = 0
        self.peak_torque = np.zeros(n)
        self.effort = np.zeros(n)
        self.delta_sum = np.zeros(n)
        self.delta_count = 0
        self.previous_torque: Optional[np.ndarray] = None
        self.last_outside_time = np.full(n, -math.inf)  # time of the sample AFTER the last one outside
        self.outside_at_end = np.zeros(n, dtype=bool)
        self.finite = np.ones(n, dtype=bool)
        self.worst = np.zeros(n)

    def update(self, t: float, next_t: float, error: np.ndarray, torque: np.ndarray) -> None:
        finite = np.all(np.isfinite(error), axis=1)
        self.finite &= finite
        error = np.where(finite[:, None], error, np.inf)
        outside = np.hypot(error[:, 0], error[:, 1]) >= self.settle_radius
        self.last_outside_time = np.where(outside, next_t, self.last_outside_time)
        self.outside_at_end = outside
        self.worst = np.maximum(self.worst, np.hypot(error[:, 0], error[:, 1]))
        if self.window[0] - 1e-9 <= t <= self.window[1] + 1e-9:
            abs_error = np.abs(error)
            np.maximum(self.max_abs, abs_error, out=self.max_abs)
            self.sum_sq += abs_error**2
            self.count += 1
            abs_torque = np.abs(torque).max(axis=1)
            np.maximum(self.peak_torque, abs_torque, out=self.peak_torque)
            self.effort += np.sum(torque**2, axis=1) * self.dt
            if self.previous_torque is not None:
                self.delta_sum += np.abs(torque - self.previous_torque).mean(axis=1)
                self.delta_count += 1
            self.previous_torque = np.array(torque, dtype=float)

    def rows(self) -> List[Dict[str, object]]:
        if self.count < 2:
            raise ValueError(f"window: fewer than 2 samples in [{self.window[0]}, {self.window[1]}] s")
        rms = np.sqrt(self.sum_sq / self.count)
        chattering = self.delta_sum / max(self.delta_count, 1)
        out = []
        for i in range(len(self.peak_torque)):
            settled = bool(self.finite[i] and not self.outside_at_end[i])
            settle = max(0.0, float(self.last_outside_time[i])) if settled else None
            diverged = bool(not self.finite[i] or self.worst[i] > DIVERGED_ERROR)
            out.append({
                "max_error_x": float(self.max_abs[i, 0]), "max_error_y": float(self.max_abs[i, 1]),
                "max_error_theta": float(self.max_abs[i, 2]),
                "rms_error_x": float(rms[i, 0]), "rms_error_y": float(rms[i, 1]), "rms_error_theta": float(rms[i, 2]),
                "settling_time_s": settle, "peak_torque_nm": float(self.peak_torque[i]),
                "effort": float(self.effort[i]), "chattering": float(chattering[i]), "diverged": diverged,
            })
        return out


def run_batch(batch: RunBatch) -> List[Dict[str, object]]:
    """Runs every (point, seed) of the batch together; one row per run, points outer, seeds inner. Each row
    holds the plant overrides (``plant.NAME``), the seed and the metrics; the campaign adds the rest."""
    start, cpu_start = time.perf_counter(), time.process_time()
    if batch.simulator == "minimal":
        metrics, robot_steps = _run_minimal(batch)
    else:
        from afdsc import simloop  # noqa: PLC0415 - needs afdsc.sim (issue 3)

        metrics, robot_steps = simloop.run(batch)
    wall, cpu = time.perf_counter() - start, time.process_time() - cpu_start
    rows = []
    i = 0
    for point in batch.points:
        for seed in batch.seeds:
            row: Dict[str, object] = {f"plant.{k}": float(v) for k, v in point}
            row["seed"] = int(seed)
            row.update(metrics[i])
            row["wall_time_s"] = wall / batch.runs
            row["task_wall_time_s"] = wall
            # CPU seconds of the worker process: a per-core speed that other jobs on a shared machine do not skew
            row["task_cpu_time_s"] = cpu
            row["robot_steps"] = robot_steps // batch.runs
            rows.append(row)
            i += 1
    return rows


# --------------------------------------------------------------------------------------------------------
# The `minimal` simulator: for the campaign machinery's tests only (see module docstring).

_MINIMAL_SCENARIOS = {
    # mass, disturbance amplitude, disturbance noise (contract v1's cases; no slip, no load step)
    "paper-a": (10.0, 0.0, 0.0),
    "paper-b": (30.0, 0.0, 0.0),
    "paper-b50": (50.0, 0.5, 0.2),
}


def _circle(t: np.ndarray, offset: float = 0.05):
    w = 2 * math.pi / 5
    phi = w * t + math.pi / 2
    pose = np.stack([1 + np.cos(phi), 1 + np.sin(phi), phi + math.pi / 2 - math.asin(offset)], axis=-1)
    vel = np.stack([-w * np.sin(phi), w * np.cos(phi), np.full_like(t, w)], axis=-1)
    acc = np.stack([-w * w * np.cos(phi), -w * w * np.sin(phi), np.zeros_like(t)], axis=-1)
    return pose, vel, acc


def _run_minimal(batch: RunBatch):
    import afdsc  # noqa: PLC0415
    from afdsc.references import wrap_angle  # noqa: PLC0415

    if batch.controller not in ("afdsc", "dsc"):
        raise ValueError(f"controller: the minimal simulator drives only afdsc and dsc, got {batch.controller!r}")
    if batch.scenario not in _MINIMAL_SCENARIOS:
        raise ValueError(f"scenario: the minimal simulator knows {sorted(_MINIMAL_SCENARIOS)}, got {batch.scenario!r}")
    gains = batch.gains
    kwargs = {k: v for k, v in gains.items() if k not in ("fuzzy", "feedforward")}
    if batch.controller == "afdsc":
        fuzzy = gains.get("fuzzy") or {}
        outputs = [o * fuzzy.get("scale", 1.0) for o in (20.0, 25.0, 30.0, 35.0, 40.0)]
        kwargs["fuzzy"] = afdsc.FuzzyGain(preset=fuzzy.get("preset", "paper"), e_range=fuzzy.get("e_range", 0.05),
                                          de_range=fuzzy.get("de_range", 0.5), outputs=outputs)
    else:
        kwargs["fuzzy"] = None
    feedforward = bool(gains.get("feedforward", True))
    n_seeds = len(batch.seeds)
    n = batch.runs
    base_mass, base_amp, base_noise = _MINIMAL_SCENARIOS[batch.scenario]
    mass, inertia, amp, noise, c_rr, fv, fw = (np.empty(n) for _ in range(7))
    for p, point in enumerate(batch.points):
        values = dict(point)
        sl = slice(p * n_seeds, (p + 1) * n_seeds)
        m = values.get("mass", base_mass)
        mass[sl], inertia[sl] = m, values.get("inertia", 0.56 * m / 10)
        amp[sl], noise[sl] = values.get("disturbance_amplitude", base_amp), values.get("disturbance_noise", base_noise)
        c_rr[sl], fv[sl], fw[sl] = (values.get("rolling_resistance", 0.015), values.get("viscous_linear", 0.5),
                                    values.get("viscous_angular", 0.1))
        if "mu" in values:
            raise ValueError("plant.mu: the minimal simulator has no slip model")
    controller = afdsc.BatchController(n, ts=CONTROL_PERIOD, torque_limit=10.0, **kwargs)
    ts, steps = CONTROL_PERIOD, int(round(batch.duration / CONTROL_PERIOD))
    t = np.arange(steps + 1) * ts
    ref_pose, ref_vel, ref_acc = _circle(t)
    seeds = list(batch.seeds) * len(batch.points)
    rngs = [np.random.default_rng(np.random.SeedSequence(int(s)).spawn(2)[i]) for i in range(2) for s in seeds]
    pose_rngs, dist_rngs = rngs[:n], rngs[n:]
    pose_noise = np.stack([g.standard_normal((steps + 1, 3)) for g in pose_rngs], axis=1) * np.array([5e-4, 5e-4, 5e-4])
    dist_noise = np.stack([g.standard_normal((steps + 1, 2)) for g in dist_rngs], axis=1) * noise[None, :, None]
    q = np.repeat(ref_pose[:1], n, axis=0) + np.array([0.05, -0.05, 0.05])
    v = np.zeros((n, 2))
    r, half, a = 0.06, 0.3, 0.05
    stream = StreamingMetrics(n, metric_window(batch.duration), ts)
    substeps = 2
    h = ts / substeps
    for k in range(steps + 1):
        measured = q + pose_noise[k]
        torque = controller.step(measured, v, ref_pose[k].reshape(1, 3).repeat(n, 0), ref_vel[k].reshape(1, 3).repeat(n, 0),
                                 ref_acc[k].reshape(1, 3).repeat(n, 0) if feedforward else None)
        error = q - ref_pose[k]
        error[:, 2] = wrap_angle(error[:, 2])
        stream.update(t[k], t[k] + ts, error, torque)
        if k == steps:
            break
        tk = t[k]
        disturbance = amp[:, None] * np.array([math.sin(2 * math.pi * 0.7 * tk), math.cos(2 * math.pi * 1.3 * tk)]) + dist_noise[k]
        tau = torque - disturbance
        for _ in range(substeps):
            th, w = q[:, 2], v[:, 1]
            c, s = np.cos(th), np.sin(th)
            force = (tau[:, 0] + tau[:, 1]) / r + mass * a * w * w - fv * v[:, 0] - c_rr * mass * 9.81 * np.tanh(v[:, 0] / 0.01)
            moment = half * (tau[:, 0] - tau[:, 1]) / r - mass * a * w * v[:, 0] - fw * w - c_rr * mass * 9.81 * half * np.tanh(w / 0.01)
            q = q + h * np.stack([c * v[:, 0] - a * s * w, s * v[:, 0] + a * c * w, w], axis=-1)
            v = v + h * np.stack([force / mass, moment / inertia], axis=-1)
    return stream.rows(), n * (steps + 1)


__all__ = ["CONTRACT_VERSION", "METRIC_COLUMNS", "PLANT_PARAMETERS", "RunBatch", "SIMULATORS", "StreamingMetrics",
           "metric_window", "run_batch"]
