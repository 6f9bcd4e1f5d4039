"""Speed of the simulation loop, medians of repeated runs.

1. one robot at Ts = 1 ms (AFDSC + sensors + RK4 plant at 0.1 ms): simulated seconds per wall second;
2. a batch of 1,000 robots: robot control-steps per second (each with its 10 RK4 substeps);
3. one scenario's 10-seed, 20 s run (paper-b50, the heaviest contract case) wall time;
4. profile of one 10-robot control period: controller, plant, and the rest of the Python loop, and
   what the plant's inner loop would cost in vectorised NumPy (the reason it lives in Rust).

Run: ``python benchmarks/speed.py`` (from the repository root, on an otherwise idle machine).
"""

from __future__ import annotations

import numpy as np
from _common import median_seconds

from afdsc.control.baselines import make_tracker
from afdsc.control.presets import START_GAINS
from afdsc.sim.plant import Plant, PlantConfig
from afdsc.sim.study import simulate

REPEATS = 3


def median_time(fn, repeats=REPEATS):
    return median_seconds(fn, repeats)


def numpy_rk4_period(state, tau, config, substeps=10, ts=1e-3):
    """The rolling plant's 10 RK4 substeps in vectorised NumPy over N robots (for the profile only)."""
    m, i, r, half_track, d = config.mass, config.yaw_inertia, config.wheel_radius, config.half_track, config.com_offset
    w_fric = config.rolling_resistance * m * config.gravity

    def f(s):
        th, u, w = s[:, 2], s[:, 3], s[:, 5]
        fv = 0.5 * u + w_fric * np.tanh(u / 0.01)
        fw = 0.1 * w + w_fric * half_track * np.tanh(w / 0.01)
        ud = ((tau[:, 0] + tau[:, 1]) / r + m * d * w * w - fv) / m
        wd = (half_track * (tau[:, 0] - tau[:, 1]) / r - m * d * w * u - fw) / i
        return np.stack([u * np.cos(th), u * np.sin(th), w, ud, np.zeros_like(u), wd], axis=1)

    h = ts / substeps
    for _ in range(substeps):
        k1 = f(state)
        k2 = f(state + 0.5 * h * k1)
        k3 = f(state + 0.5 * h * k2)
        k4 = f(state + h * k3)
        state = state + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return state


def main() -> int:
    one = median_time(
        lambda: simulate("paper-a", "afdsc", gains=START_GAINS["afdsc"], seeds=[0], duration=5.0, record_c3=False)
    )
    print(f"one robot, Ts = 1 ms, 5 s simulated: {one:.3f} s wall -> {5.0 / one:.1f} simulated s per wall s")

    batch = median_time(
        lambda: simulate(
            "paper-a", "afdsc", gains=START_GAINS["afdsc"], seeds=range(1000), duration=0.5, record_c3=False
        ),
        repeats=1,
    )
    print(f"batch of 1000 robots, 500 control periods: {batch:.2f} s wall -> {1000 * 500 / batch:,.0f} robot-steps/s")

    scen = median_time(lambda: simulate("paper-b50", "afdsc", gains=START_GAINS["afdsc"], seeds=range(10)))
    print(f"paper-b50, 10 seeds, 20 s (200,000 robot control steps, RK4 at 0.1 ms): {scen:.2f} s wall")

    n, periods = 10, 2000
    config = PlantConfig(mass=50.0)
    poses = np.tile([1.05, 1.95, 3.14], (n, 1))
    plant = Plant(config, poses)
    tracker = make_tracker("afdsc", n, START_GAINS["afdsc"])
    zeros3, zeros2 = np.zeros((n, 3)), np.zeros((n, 2))
    tau = np.full((n, 2), 1.0)
    t_ctrl = median_time(
        lambda: [tracker.step(poses, zeros2, poses, zeros3, zeros3, zeros2, zeros2) for _ in range(periods)]
    )
    t_plant = median_time(lambda: [plant.step(tau, 1e-3) for _ in range(periods)])
    state = np.zeros((n, 6))
    t_numpy = median_time(lambda: [numpy_rk4_period(state, tau, config) for _ in range(200)]) * periods / 200
    loop = median_time(
        lambda: simulate(
            "paper-b50", "afdsc", gains=START_GAINS["afdsc"], seeds=range(n), duration=periods * 1e-3, record_c3=False
        )
    )
    per = 1e6 / periods
    print(
        f"profile per control period, N = {n}: whole loop {loop * per:.1f} us = controller {t_ctrl * per:.1f} us "
        f"+ plant (Rust RK4) {t_plant * per:.1f} us + sensors/logging/Python {max(0.0, loop - t_ctrl - t_plant) * per:.1f} us"
    )
    print(
        f"the same plant step in vectorised NumPy: {t_numpy * per:.1f} us per period "
        f"-> {t_numpy * 10:.1f} s for a 20 s run of 10 seeds on the plant alone"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
