"""The contract-v1 simulator behind :func:`afdsc.montecarlo.run_batch`: many plant points, one controller.

The same sampled-data loop as :func:`afdsc.sim.scenarios.simulate` (measure → controller → plant holds the
torques for Ts, RK4 at 0.1 ms in Rust; same sensors, same random streams per seed, same disturbance,
same load step), with two differences that a campaign needs and a single scenario run does not:

- the robots of several plant points (other mass, friction, floor μ, disturbance) share ONE tracker
  (one ``BatchController`` of N = points × seeds), one plant object per point;
- metrics are streamed per control period (no (K, N, 3) logs: a batch of 1,000 robots × 20 s would need
  gigabytes), with ``afdsc.metrics``'s definitions and window.

``tests/test_campaign.py`` checks that a batch gives the very numbers ``simulate`` gives.
"""

from __future__ import annotations

import math
from dataclasses import replace
from typing import Dict, List, Mapping, Tuple

import numpy as np

from afdsc import references
from afdsc.montecarlo import RunBatch, StreamingMetrics
from afdsc.sim import scenarios as scenario_module
from afdsc.sim.baselines import NominalModel, make_tracker
from afdsc.sim.plant import PHI_L, PHI_R, Plant, PlantConfig, Traction, pose_of_c
from afdsc.sim.sensors import Sensors

#: Rows of pose noise / disturbance drawn at a time: bounded memory, same numbers as drawing all at once.
NOISE_CHUNK = 2000
#: Wheel inertia the slip model needs when a spec turns it on for a scenario without it (the `slip`
#: scenario's value): a slipping wheel must spin up against something.
SLIP_WHEEL_INERTIA = 0.002
#: paper-b50's disturbance: amplitude of the sinusoids (N·m) and σ of the per-period noise (N·m).
B50_DISTURBANCE = (0.5, 0.2)


def plant_for(base: PlantConfig, overrides: Mapping[str, float]) -> PlantConfig:
    """The scenario's plant with a campaign point's overrides (names of montecarlo.PLANT_PARAMETERS)."""
    config = base
    if "mass" in overrides:
        config = replace(config, mass=float(overrides["mass"]))
    if "inertia" in overrides:
        config = replace(config, inertia=float(overrides["inertia"]))
    if "rolling_resistance" in overrides:
        config = replace(config, rolling_resistance=float(overrides["rolling_resistance"]))
    if "viscous_linear" in overrides or "viscous_angular" in overrides:
        config = replace(config, viscous=(float(overrides.get("viscous_linear", config.viscous[0])),
                                          float(overrides.get("viscous_angular", config.viscous[1]))))
    if "mu" in overrides:
        mu = float(overrides["mu"])
        traction = Traction(mu=mu) if config.traction is None else replace(config.traction, mu=mu)
        config = replace(config, traction=traction,
                         wheel_inertia=config.wheel_inertia if config.wheel_inertia > 0 else SLIP_WHEEL_INERTIA)
    return config


def disturbance_of(scenario, overrides: Mapping[str, float]) -> Tuple[float, float]:
    amplitude, noise = B50_DISTURBANCE if scenario.disturbance else (0.0, 0.0)
    return (float(overrides.get("disturbance_amplitude", amplitude)), float(overrides.get("disturbance_noise", noise)))


def run(batch: RunBatch) -> Tuple[List[Dict[str, object]], int]:
    """Metrics of every (point, seed) of the batch, points outer, seeds inner; and the robot-steps done."""
    sc = scenario_module.scenario(batch.scenario)
    ts, duration = sc.ts, float(batch.duration)
    steps = int(round(duration / ts))
    seeds = [int(s) for s in batch.seeds]
    per_point = len(seeds)
    points = [dict(p) for p in batch.points]
    configs = [plant_for(sc.plant, p) for p in points]
    n = per_point * len(points)
    ref = references.builtin(sc.reference, duration, ts, offset=sc.plant.offset)
    unicycle_rate = np.gradient(ref.unicycle, ref.t, axis=0)
    start = ref.pose[0] + np.asarray(sc.initial_offset)
    plants = [Plant(config, np.tile(start, (per_point, 1))) for config in configs]
    # One Sensors for all robots: a seed's noise is the same at every point (common random numbers), and
    # each robot's streams are exactly those that simulate() gives that seed.
    sensors = Sensors(sc.sensors, seeds * len(points), sc.plant.wheel_radius, sc.plant.half_track)
    pose_sigma = np.array([sc.sensors.pose_noise_m, sc.sensors.pose_noise_m, sc.sensors.pose_noise_rad])
    disturbances = [disturbance_of(sc, p) for p in points]
    amplitude = np.repeat([d[0] for d in disturbances], per_point)[:, None]
    noise_sigma = np.repeat([d[1] for d in disturbances], per_point)[:, None]
    disturbed = bool(np.any(amplitude) or np.any(noise_sigma))
    limits = {c.torque_limit for c in configs}
    if len(limits) != 1:
        raise ValueError("plant: every point of a batch needs the same torque limit")
    limit = limits.pop()
    tracker = make_tracker(batch.controller, n, batch.gains, NominalModel(), ts, limit)
    window = (min(2.0, duration / 2), duration)
    stream = StreamingMetrics(n, window, ts)
    offset = sc.plant.offset
    t = ref.t
    states = np.concatenate([p.states for p in plants])
    sensors.start_encoders(states[:, [PHI_R, PHI_L]])
    load_step_index = None if sc.load_step is None else int(round(sc.load_step[0] / ts))
    pose_noise = dist_noise = None
    omega_sin, omega_cos = 2 * math.pi * 0.7, 2 * math.pi * 1.3
    for k in range(steps + 1):
        chunk_row = k % NOISE_CHUNK
        if chunk_row == 0:
            rows = min(NOISE_CHUNK, steps + 1 - k)
            pose_noise = np.stack([g.standard_normal((rows, 3)) * pose_sigma for g in sensors.rngs["pose"]], axis=1)
            if disturbed:
                dist_noise = np.stack([g.standard_normal((rows, 2)) for g in sensors.rngs["disturbance"]], axis=1)
        true_pose = pose_of_c(states, offset)
        velocity = sensors.body_velocity(states[:, [PHI_R, PHI_L]], ts)
        measured = true_pose + pose_noise[chunk_row]
        tiled = [np.tile(a[k], (n, 1)) for a in (ref.pose, ref.velocity, ref.accel, ref.unicycle, unicycle_rate)]
        tau = tracker.step(measured, velocity, *tiled)
        if not np.all(np.isfinite(tau)):
            tau = np.nan_to_num(tau)
        error = true_pose - tiled[0]
        error[:, 2] = references.wrap_angle(error[:, 2])
        next_t = t[k + 1] if k < steps else t[k] + ts
        stream.update(t[k], next_t, error, np.clip(tau, -limit, limit))
        if k == steps:
            break
        if k == load_step_index:
            for p in plants:
                p.set_config(p.config.with_mass(sc.load_step[1]))
        if disturbed:
            # contract v1's B50 form, scaled: the same draws as disturbance_b50 (0.2 σ) at the default
            base = np.array([math.sin(omega_sin * t[k]), math.cos(omega_cos * t[k])])
            disturbance = amplitude * base + noise_sigma * dist_noise[chunk_row]
        for i, p in enumerate(plants):
            sl = slice(i * per_point, (i + 1) * per_point)
            p.step(np.ascontiguousarray(tau[sl]), ts, np.ascontiguousarray(disturbance[sl]) if disturbed else None)
        states = np.concatenate([p.states for p in plants]) if len(plants) > 1 else plants[0].states
    return stream.rows(), n * (steps + 1)


__all__ = ["plant_for", "run"]
