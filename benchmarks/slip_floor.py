"""The physical floor of the ``slip`` scenario: how much grip the wet band leaves against what the circle asks
there, and how much position error that forces on any controller.

Run from the repository root: ``python benchmarks/slip_floor.py`` (a second, no simulation).

The robot's centre of mass is point C (d = a = 0.05 m), so the error of C is the error of a point mass: the
reference circle asks it for the centripetal force m ω² ρ. Where both driven wheels touch the band (judged at
each wheel's contact point, as both plants judge it) the floor gives at most μ_wet (N_R + N_L) = 0.15 · 0.8 m g
of force in any direction on a friction circle (the caster swivels freely and carries none). What the circle
asks beyond it is an outward acceleration of the error that no controller can cancel while both wheels are wet.

Two figures follow from it:

- **A lower bound for any controller** (even one that knows the band and shapes its error before it): if the
  error stayed below E all lap, both wheels would be wet over the stretches where they are wet for every
  displacement up to E; over such a stretch of T s the error's outward component has a second derivative of at
  least r, and no function with that curvature stays within r T² / 16 of zero over T. The largest E this
  contradicts is the floor.
- **What meeting the band on the reference costs**: a robot on the reference when its inner wheel enters, using
  all the grip there is, drifts outward with the residual until the drift itself puts its outer wheel beyond the
  band's outer edge (x = 2.3 m, which the outer wheel's track passes within millimetres of) onto dry floor.

Both assume a friction circle (the clean-room plant's tyre). The project's plant limits longitudinal and lateral
forces separately (a box): a robot yawed against its path there borrows longitudinal grip sideways, which the
heading errors of every controller on this scenario show it doing.
"""

from __future__ import annotations

import sys

import numpy as np

from afdsc import references
from afdsc.sim.scenarios import SCENARIOS

TS = 1e-3


def geometry():
    sc = SCENARIOS["slip"]
    plant = sc.plant
    ref = references.builtin(sc.reference, 5.0, TS, offset=plant.offset)
    theta = ref.pose[:, 2]
    heading = np.stack([np.cos(theta), np.sin(theta)], axis=-1)
    left = np.stack([-np.sin(theta), np.cos(theta)], axis=-1)
    axle = ref.pose[:, :2] - plant.offset * heading
    return sc, ref, {"outer": axle - plant.half_track * left, "inner": axle + plant.half_track * left}


def main() -> int:
    sc, ref, wheels = geometry()
    plant, patch = sc.plant, sc.plant.traction.patch
    m, g = plant.mass, plant.gravity
    n_wheel = 0.5 * plant.traction.drive_load_fraction * m * g
    accel = np.hypot(ref.accel[:, 0], ref.accel[:, 1])
    need = m * accel
    grip_wet, grip_one, grip_dry = 2 * patch.mu * n_wheel, (patch.mu + plant.traction.mu) * n_wheel, 2 * 0.8 * n_wheel
    # rolling resistance and viscous friction at the reference speed: along the path, a little of it outward at
    # the ends of a stretch (counted against the bound below)
    speed = float(np.hypot(ref.velocity[0, 0], ref.velocity[0, 1]))
    drag = plant.viscous[0] * speed + plant.rolling_resistance * m * g

    def wet(points, shift):
        x, y = points[:, 0] + shift[:, 0], points[:, 1] + shift[:, 1]
        return (x >= patch.x_min) & (x <= patch.x_max) & (y >= patch.y_min) & (y <= patch.y_max)

    zero = np.zeros_like(wheels["outer"])
    both = wet(wheels["outer"], zero) & wet(wheels["inner"], zero)
    edge = patch.x_max - wheels["outer"][:, 0].max()

    def longest(mask):
        best, run = 0, 0
        for flag in np.r_[mask, mask]:  # a lap is periodic
            run = run + 1 if flag else 0
            best = max(best, run)
        return min(best, len(mask)) * TS

    # wet for every displacement of at most E in x and in y: each wheel's worst shift towards the band's edges
    def wet_whatever(e):
        ok = np.ones(len(ref.t), dtype=bool)
        for points in wheels.values():
            x, y = points[:, 0], points[:, 1]
            ok &= (x - e >= patch.x_min) & (x + e <= patch.x_max) & (y - e >= patch.y_min) & (y + e <= patch.y_max)
        return ok

    floor = 0.0
    for e in np.arange(1e-4, 0.2, 1e-4):
        t = longest(wet_whatever(e))
        if t == 0:
            break
        spread = 0.5 * t * 2 * np.pi / 5.0  # half the angle the circle turns over the stretch
        r = accel.min() * np.cos(spread) - grip_wet / m - drag * np.sin(spread) / m
        if r * t * t / 16 >= e:
            floor = e
    # meeting the band on the reference: drift with the residual until a wheel is off the band
    start = int(np.nonzero(both & ~np.roll(both, 1))[0][0])
    position, velocity, k = np.zeros(2), np.zeros(2), start
    while True:
        shift = np.tile(position, (len(ref.t), 1))
        if not (wet(wheels["outer"][k : k + 1], shift[:1])[0] and wet(wheels["inner"][k : k + 1], shift[:1])[0]):
            break
        outward = -ref.accel[k, :2] / accel[k]
        velocity = velocity + (accel[k] - grip_wet / m) * outward * TS
        position = position + velocity * TS
        k = (k + 1) % len(ref.t)
    drifted, drift_time = float(np.hypot(*position)), (k - start) * TS
    unbounded = 0.5 * (accel.mean() - grip_wet / m) * (both.sum() * TS) ** 2

    print(
        "slip: 10 kg on the paper circle, dry floor μ = 0.8, wet band μ = 0.15 over x ∈ [1.6, 2.3] m, y ∈ [0.2, 1.8] m"
    )
    print(
        f"  the circle asks {need.mean():.2f} N of centripetal force; the floor gives {grip_wet:.2f} N with both wheels"
    )
    print(
        f"  wet, {grip_one:.2f} N with one, {grip_dry:.2f} N dry: a residual of {accel.mean() - grip_wet / m:.3f} m/s² of"
    )
    print(f"  the {accel.mean():.3f} m/s² the circle needs, outward, wherever both wheels are wet")
    print(f"  on the reference both wheels are wet {both.sum() * TS:.3f} s per 5 s lap; the inner wheel reaches x = ")
    print(
        f"  {wheels['inner'][:, 0].max():.3f} m, the outer wheel passes {edge * 1e3:.1f} mm inside the band's outer edge"
    )
    print(f"  lower bound on any controller's max position error (friction circle): {floor * 1e3:.1f} mm")
    print("  meeting the band on the reference and using all the grip: the outer wheel reaches dry floor after")
    print(
        f"  {drift_time:.3f} s, {drifted * 1e3:.1f} mm off (without that edge the arc would cost {unbounded * 1e3:.0f} mm)"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
