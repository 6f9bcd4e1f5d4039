"""Shared test fixtures: a feasible circle reference and an exact nominal-model plant (spec sections 1, 3)."""

from __future__ import annotations

import time

import numpy as np

A = 0.05  # point C offset of contract v1

#: ``afdsc._core.Plant``'s keywords for contract v1's 10 kg robot, spelled out so that tests of the core alone do
#: not go through the simulator's Python layer (``afdsc.sim.plant.PlantConfig().core_kwargs()`` is the same)
CORE_PLANT = dict(
    mass=10.0,
    inertia=0.56,
    wheel_radius=0.06,
    half_track=0.3,
    offset=0.05,
    com_offset=0.05,
    viscous=[0.5, 0.1],
    rolling_resistance=0.015,
    gravity=9.81,
    coulomb_smoothing=0.01,
    torque_limit=10.0,
    wheel_inertia=0.0,
)


def circle_reference(t: float, offset: float = A):
    """Spec section 3: point C on the paper circle, heading of the reference robot; q_d, q̇_d, q̈_d."""
    w = 2 * np.pi / 5
    phi = w * t + np.pi / 2
    qd = np.array([1 + np.cos(phi), 1 + np.sin(phi), phi + np.pi / 2 - np.arcsin(offset / 1.0)])
    qd_dot = np.array([-w * np.sin(phi), w * np.cos(phi), w])
    qd_ddot = np.array([-w * w * np.cos(phi), -w * w * np.sin(phi), 0.0])
    return qd, qd_dot, qd_ddot


def nominal_plant_step(q, v, tau, dt, substeps=10, mass=10.0, inertia=0.56, r=0.06, L=0.3, a=A, d=A):
    """Integrates q̇ = H v and the reduced dynamics of docs/spec.md section 1 with explicit Euler substeps."""
    h = dt / substeps
    q, v = np.array(q, float), np.array(v, float)
    for _ in range(substeps):
        th = q[2]
        qdot = np.array([np.cos(th) * v[0] - a * np.sin(th) * v[1], np.sin(th) * v[0] + a * np.cos(th) * v[1], v[1]])
        vdot = np.array(
            [
                ((tau[0] + tau[1]) / r + mass * d * v[1] ** 2) / mass,
                (L * (tau[0] - tau[1]) / r - mass * d * v[1] * v[0]) / inertia,
            ]
        )
        q, v = q + h * qdot, v + h * vdot
    return q, v


def wait_for(predicate, timeout=3.0, step=0.002):
    """Poll until predicate() is true; the timeout only bounds a hang, nothing is asserted about speed."""
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if predicate():
            return True
        time.sleep(step)
    return predicate()
