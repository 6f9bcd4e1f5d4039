"""Scenarios of the simulation study and the sampled-data loop that runs them (contract v1, spec section 4).

Loop, per control period Ts = 1 ms, for N robots (one per seed) at once:
measure (true pose of C + noise; encoder counts differenced over Ts) → controller → plant holds the
torques for Ts, integrated by RK4 at 0.1 ms in Rust. Metrics use the TRUE pose.

Scenarios: ``paper-a``, ``paper-b``, ``paper-b50`` (contract v1's cases A, B, B50), ``slip`` (a wet patch
on the circle, slip model), ``load-step`` (10 → 30 kg at t = 10 s), ``paper-literal`` (the paper's
infeasible radial heading). The last three extend contract v1 (same sensors, sampling and metrics).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import time
from dataclasses import asdict, dataclass, field
from typing import Dict, List, Optional, Sequence, Tuple

import numpy as np

from afdsc import metrics as metrics_module
from afdsc import references
from afdsc.sim.baselines import KINDS, NominalModel, gains_for, make_tracker
from afdsc.sim.plant import PHI_L, PHI_R, FrictionPatch, Plant, PlantConfig, Traction, pose_of_c
from afdsc.sim.sensors import SensorConfig, Sensors

CONTRACT = "v1"
INITIAL_OFFSET = (0.05, -0.05, 0.05)


@dataclass(frozen=True)
class Scenario:
    name: str
    description: str
    plant: PlantConfig = PlantConfig()
    reference: str = "paper-circle"
    duration: float = 20.0
    ts: float = 0.001
    disturbance: bool = False
    #: (time s, new mass kg): the load put on mid-run.
    load_step: Optional[Tuple[float, float]] = None
    initial_offset: Tuple[float, float, float] = INITIAL_OFFSET
    sensors: SensorConfig = SensorConfig()
    in_contract: bool = True

    def __post_init__(self) -> None:
        if self.reference not in references.BUILTIN:
            raise ValueError(f"reference: expected one of {sorted(references.BUILTIN)}, got {self.reference!r}")
        if not (self.duration > 0 and self.ts > 0):
            raise ValueError("duration, ts: must be > 0")
        if self.load_step is not None and not (0 < self.load_step[0] < self.duration and self.load_step[1] > 0):
            raise ValueError(f"load_step: needs 0 < time < duration and mass > 0, got {self.load_step}")


# The wet patch: a band across the circle's right side (x ≥ 1.6), passed once per 5 s lap around φ = 0.
SLIP_PATCH = FrictionPatch(x_min=1.6, x_max=2.3, y_min=0.2, y_max=1.8, mu=0.15)

SCENARIOS: Dict[str, Scenario] = {
    s.name: s
    for s in (
        Scenario("paper-a", "contract v1 case A: plant 10 kg = nominal", PlantConfig(mass=10.0)),
        Scenario("paper-b", "contract v1 case B: plant 30 kg (the experiment's load), nominal 10 kg", PlantConfig(mass=30.0)),
        Scenario("paper-b50", "contract v1 case B50: plant 50 kg with wheel-torque disturbance (Table 2's B)",
                 PlantConfig(mass=50.0), disturbance=True),
        Scenario("slip", "case A on a dry floor (μ = 0.8) with a wet patch (μ = 0.15) across the circle; slip model",
                 PlantConfig(mass=10.0, wheel_inertia=0.002, traction=Traction(mu=0.8, patch=SLIP_PATCH)),
                 in_contract=False),
        Scenario("load-step", "case A, a 20 kg load put on at t = 10 s (10 → 30 kg)", PlantConfig(mass=10.0),
                 load_step=(10.0, 30.0), in_contract=False),
        Scenario("paper-literal", "case A with the paper's literal heading θ_d = φ (INFEASIBLE reference)",
                 PlantConfig(mass=10.0), reference="paper-literal", in_contract=False),
    )
}


def scenario(name: str) -> Scenario:
    try:
        return SCENARIOS[name]
    except KeyError:
        raise ValueError(f"scenario: unknown {name!r}, expected one of {sorted(SCENARIOS)}") from None


#: Contract v1's B50 wheel-torque disturbance: amplitude of the sinusoids and σ of the per-period noise, N·m.
B50_DISTURBANCE = (0.5, 0.2)


def disturbance_wave(t: np.ndarray) -> np.ndarray:
    """(K, 2) the unit sinusoids of contract v1's B50 disturbance, [sin 2π·0.7 t, cos 2π·1.3 t]."""
    return np.stack([np.sin(2 * math.pi * 0.7 * t), np.cos(2 * math.pi * 1.3 * t)], axis=-1)


def disturbance_b50(t: np.ndarray, rngs: Sequence[np.random.Generator]) -> np.ndarray:
    """(K, N, 2) contract v1's B50 wheel-torque disturbance, noise drawn once per control period."""
    amplitude, sigma = B50_DISTURBANCE
    base = amplitude * disturbance_wave(t)
    noise = np.stack([sigma * g.standard_normal((len(t), 2)) for g in rngs], axis=1)
    return np.ascontiguousarray(base[:, None, :] + noise)


@dataclass
class Run:
    """Everything one batched run produced; arrays have a leading time axis of the control grid."""

    scenario: Scenario
    controller: str
    variant: str
    gains: dict
    seeds: List[int]
    reference: references.Reference
    t: np.ndarray
    pose: np.ndarray  # (K+1, N, 3) true pose of C at t_k
    torque: np.ndarray  # (K+1, N, 2) torque applied over [t_k, t_k + Ts); last row repeats
    c3: Optional[np.ndarray]  # (K+1, N, 3)
    slid: Optional[np.ndarray]  # (K+1, N) whether any contact slid at t_k (slip model)
    wall_time_s: float
    per_seed: List[dict] = field(default_factory=list)
    median: dict = field(default_factory=dict)

    def errors(self) -> np.ndarray:
        return metrics_module.tracking_errors(self.pose, self.reference.pose[:, None, :])


def simulate(scenario_name: str, controller: str = "afdsc", variant: str = "tuned", seeds: Sequence[int] = range(10),
             duration: Optional[float] = None, gains: Optional[dict] = None, record_c3: bool = True,
             model: NominalModel = NominalModel(), window: Optional[metrics_module.MetricWindow] = None) -> Run:
    """Runs one scenario for one controller over all seeds at once and computes the metrics."""
    sc = scenario(scenario_name)
    seeds = [int(s) for s in seeds]
    if not seeds:
        raise ValueError("seeds: need at least one seed")
    duration = sc.duration if duration is None else float(duration)
    if gains is None:
        gains = gains_for(controller, variant)
    ts, n = sc.ts, len(seeds)
    steps = int(round(duration / ts))
    ref = references.builtin(sc.reference, duration, ts, offset=sc.plant.offset)
    unicycle_rate = np.gradient(ref.unicycle, ref.t, axis=0)

    def tiled(a):
        return np.ascontiguousarray(np.broadcast_to(a[:, None, :], (a.shape[0], n, a.shape[1])))

    ref_pose, ref_vel, ref_acc = tiled(ref.pose), tiled(ref.velocity), tiled(ref.accel)
    ref_uni, ref_uni_rate = tiled(ref.unicycle), tiled(unicycle_rate)

    start = ref.pose[0] + np.asarray(sc.initial_offset)
    plant = Plant(sc.plant, np.tile(start, (n, 1)))
    sensors = Sensors(sc.sensors, seeds, sc.plant.wheel_radius, sc.plant.half_track)
    pose_noise = sensors.pose_noise(steps + 1)
    disturbance = disturbance_b50(ref.t, sensors.rngs["disturbance"]) if sc.disturbance else None
    tracker = make_tracker(controller, n, gains, model, ts, sc.plant.torque_limit)

    pose_log = np.empty((steps + 1, n, 3))
    torque_log = np.empty((steps + 1, n, 2))
    c3_log = np.full((steps + 1, n, 3), np.nan) if record_c3 else None
    slip_log = np.zeros((steps + 1, n), dtype=bool) if sc.plant.traction is not None else None
    offset = sc.plant.offset
    states = plant.states
    sensors.start_encoders(states[:, [PHI_R, PHI_L]])
    load_step_index = None if sc.load_step is None else int(round(sc.load_step[0] / ts))
    began = time.perf_counter()
    for k in range(steps + 1):
        true_pose = pose_of_c(states, offset)
        pose_log[k] = true_pose
        velocity = sensors.body_velocity(states[:, [PHI_R, PHI_L]], ts)
        measured = true_pose + pose_noise[k]
        tau = tracker.step(measured, velocity, ref_pose[k], ref_vel[k], ref_acc[k], ref_uni[k], ref_uni_rate[k])
        if not np.all(np.isfinite(tau)):
            tau = np.nan_to_num(tau)
        torque_log[k] = np.clip(tau, -sc.plant.torque_limit, sc.plant.torque_limit)
        if c3_log is not None:
            c3 = tracker.c3()
            if c3 is not None:
                c3_log[k] = c3
        if k == steps:
            break
        if k == load_step_index:
            plant.set_config(sc.plant.with_mass(sc.load_step[1]))
        plant.step(tau, ts, None if disturbance is None else disturbance[k])
        states = plant.states
        if slip_log is not None:
            slip_log[k + 1] = plant.sliding.any(axis=1)
    wall = time.perf_counter() - began
    if c3_log is not None and np.all(np.isnan(c3_log)):
        c3_log = None
    run = Run(sc, controller, variant, gains, seeds, ref, ref.t, pose_log, torque_log, c3_log, slip_log, wall)
    win = window or metrics_module.MetricWindow(start=min(2.0, duration / 2), end=duration)
    for i, seed in enumerate(seeds):
        m = metrics_module.robot_metrics(ref.t, pose_log[:, i], ref.pose, torque_log[:, i], win)
        if slip_log is not None:
            m["slip_fraction"] = float(slip_log[:, i].mean())
        run.per_seed.append(dict(seed=seed, **m))
    run.median = metrics_module.median_metrics(run.per_seed)
    return run


def summary(run: Run) -> dict:
    """The metrics.json document (contract v1 keys, plus what makes it reproducible)."""
    ref = run.reference
    doc = {
        "scenario": run.scenario.name,
        "controller": run.controller,
        "variant": run.variant,
        "contract": CONTRACT,
        "in_contract": run.scenario.in_contract,
        "seeds": run.seeds,
        "duration_s": float(run.t[-1]),
        "median": run.median,
        "per_seed": run.per_seed,
        "reference": {"name": ref.name, "feasible": ref.feasible, "max_residual_m_s": ref.residual, "note": ref.note},
        "gains": run.gains,
        "plant": _plant_doc(run.scenario.plant),
        "description": run.scenario.description,
        "wall_time_s": run.wall_time_s,
    }
    if not ref.feasible:
        doc["infeasible_reference"] = _literal_behaviour(run)
    return doc


def _plant_doc(config: PlantConfig) -> dict:
    doc = asdict(config)
    doc["inertia"] = config.yaw_inertia
    return doc


def _literal_behaviour(run: Run) -> dict:
    """What the robot does when its reference is infeasible: how far point C and the heading stay off."""
    err = run.errors()
    t = run.t
    late = t >= t[-1] - 5.0
    pos = np.hypot(err[late, :, 0], err[late, :, 1])
    saturated = np.abs(run.torque[late]) >= 0.999 * run.scenario.plant.torque_limit
    return {
        "warning": (f"reference '{run.reference.name}' is kinematically infeasible (max residual of H⁺ "
                    f"{run.reference.residual:.3f} m/s): no wheeled robot can follow it"),
        "last_5s_median_position_error_m": float(np.median(pos)),
        "last_5s_median_abs_heading_error_rad": float(np.median(np.abs(err[late, :, 2]))),
        "last_5s_saturated_fraction": float(saturated.mean()),
    }


def write_outputs(run: Run, out_dir: str, plots: bool = True) -> List[str]:
    """Writes metrics.json and (unless ``plots`` is False) the PNG figures; returns the paths."""
    os.makedirs(out_dir, exist_ok=True)
    path = os.path.join(out_dir, "metrics.json")
    with open(path, "w", encoding="utf-8") as handle:
        json.dump(summary(run), handle, indent=2, allow_nan=False)
    written = [path]
    if plots:
        from afdsc import plots as plots_module

        title = f"{run.scenario.name} · {run.controller} ({run.variant}) · contract {CONTRACT} · seed {run.seeds[0]}"
        written += plots_module.tracking_figures(out_dir, run.t, run.pose, run.reference.pose, run.torque, run.c3,
                                                 title, limit=run.scenario.plant.torque_limit)
    return written


# --- command line: `afdsc simulate` (registered in cli.py) --------------------------------------------------

def parse_seeds(text: str) -> List[int]:
    """"0-9", "3", "0,2,5" or "0-4,8"."""
    seeds: List[int] = []
    try:
        for part in text.split(","):
            part = part.strip()
            if "-" in part:
                lo, hi = part.split("-", 1)
                if int(hi) < int(lo):
                    raise ValueError
                seeds.extend(range(int(lo), int(hi) + 1))
            elif part:
                seeds.append(int(part))
    except ValueError:
        raise ValueError(f"--seeds: expected e.g. '0-9' or '0,3,5', got {text!r}") from None
    if not seeds or min(seeds) < 0:
        raise ValueError(f"--seeds: expected non-negative seeds, got {text!r}")
    return seeds


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("scenario", choices=sorted(SCENARIOS), help="which scenario to run")
    parser.add_argument("--controller", choices=KINDS, default="afdsc")
    parser.add_argument("--variant", default="tuned",
                        help="gain set: 'tuned' (default), 'tuned-w1' (heading weight 1), 'paper' (afdsc/dsc), 'start'")
    parser.add_argument("--seeds", default="0-9", help="seeds, e.g. 0-9 (contract v1) or 0,3,5")
    parser.add_argument("--out", default=None, help="output folder (default: sim-out/SCENARIO-CONTROLLER)")
    parser.add_argument("--duration", type=float, default=None, help="override the scenario's 20 s (outside contract v1)")
    parser.add_argument("--no-plots", action="store_true", help="write metrics.json only")


def run_command(args: argparse.Namespace) -> int:
    run = simulate(args.scenario, args.controller, args.variant, parse_seeds(args.seeds), args.duration)
    out = args.out or os.path.join("sim-out", f"{args.scenario}-{args.controller}")
    written = write_outputs(run, out, plots=not args.no_plots)
    m = run.median
    mx, rms = m["max_error"], m["rms_error"]
    settle = m["settling_time_s"]
    print(f"{run.scenario.name} · {run.controller} ({run.variant}) · contract {CONTRACT} · seeds {args.seeds} · "
          f"{run.wall_time_s:.1f} s wall")
    print(f"  median max |e|: x {mx['x'] * 1e3:.2f} mm, y {mx['y'] * 1e3:.2f} mm, θ {mx['theta'] * 1e3:.2f} mrad; "
          f"rms: {rms['x'] * 1e3:.2f} mm, {rms['y'] * 1e3:.2f} mm, {rms['theta'] * 1e3:.2f} mrad")
    print(f"  settling {'never' if settle is None else f'{settle:.3f} s'}, peak |τ| {m['peak_torque_nm']:.2f} N·m, "
          f"∫τ² {m['effort']:.1f}, chattering {m['chattering']:.4f} N·m/period")
    if not run.reference.feasible:
        print(f"  WARNING: {summary(run)['infeasible_reference']['warning']}")
    for path in written:
        print(f"  wrote {path}")
    return 0


VERB = ("simulate", "run a simulation scenario of the paper's study (contract v1) and write metrics.json + plots",
        add_arguments, run_command)

__all__ = ["B50_DISTURBANCE", "CONTRACT", "Run", "SCENARIOS", "Scenario", "VERB", "add_arguments", "parse_seeds", "run_command",
           "disturbance_b50", "disturbance_wave", "scenario", "simulate", "summary", "write_outputs"]
