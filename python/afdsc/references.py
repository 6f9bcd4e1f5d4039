"""Reference trajectories for point C (docs/spec.md, section 3), sampled on the control grid.

A :class:`Reference` holds arrays: time, the pose of point C ``q_d = [x, y, θ]`` and its first and second
derivatives, and the reference unicycle ``[v_r, ω_r]`` whose point C it is. It is a plain frozen
dataclass so that any producer (the paper circle here, a path planner elsewhere) can build one with
:func:`from_unicycle`, :func:`from_midpoint_path` or :func:`from_samples`.

Feasibility: ``q̇_d = H(θ_d) v`` must have an exact solution ``v``. The residual ``‖q̇_d − H H⁺ q̇_d‖``
(m/s) says how far from it a reference is; :func:`from_samples` checks every user-given reference and
warns or refuses by option. References built from a unicycle are feasible by construction.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass
from typing import Callable

import numpy as np

#: Residual (m/s) above which a reference counts as infeasible.
FEASIBILITY_TOLERANCE = 1e-6


class InfeasibleReferenceWarning(UserWarning):
    """A reference asks point C for a velocity that the rolling constraint forbids."""


def wrap_angle(angle):
    """Wraps angles to (−π, π], leaving those already there as they are (the one place Python does it; the
    Rust core has its own, the same, for the controller and the simulator)."""
    angle = np.asarray(angle, dtype=float)
    wrapped = np.mod(angle + math.pi, 2.0 * math.pi) - math.pi
    wrapped = np.where(wrapped <= -math.pi, wrapped + 2.0 * math.pi, wrapped)
    return np.where((angle > -math.pi) & (angle <= math.pi), angle, wrapped)


def kinematics(theta: np.ndarray, offset: float) -> np.ndarray:
    """H(θ) of docs/spec.md section 1 for each θ: shape (..., 3, 2)."""
    theta = np.asarray(theta, dtype=float)
    c, s = np.cos(theta), np.sin(theta)
    h = np.zeros(theta.shape + (3, 2))
    h[..., 0, 0], h[..., 0, 1] = c, -offset * s
    h[..., 1, 0], h[..., 1, 1] = s, offset * c
    h[..., 2, 1] = 1.0
    return h


def unicycle_of(theta: np.ndarray, velocity: np.ndarray, offset: float) -> np.ndarray:
    """v = H⁺ q̇ (plain Moore–Penrose left inverse, H ᵀH = diag(1, 1 + a²)): shape (..., 2)."""
    c, s = np.cos(theta), np.sin(theta)
    v = c * velocity[..., 0] + s * velocity[..., 1]
    w = (-offset * s * velocity[..., 0] + offset * c * velocity[..., 1] + velocity[..., 2]) / (1.0 + offset**2)
    return np.stack([v, w], axis=-1)


def feasibility_residual(pose: np.ndarray, velocity: np.ndarray, offset: float) -> np.ndarray:
    """‖q̇_d − H(θ_d) H⁺ q̇_d‖ per sample, m/s (rad/s in the heading component)."""
    v = unicycle_of(pose[..., 2], velocity, offset)
    explained = np.einsum("...ij,...j->...i", kinematics(pose[..., 2], offset), v)
    return np.linalg.norm(velocity - explained, axis=-1)


@dataclass(frozen=True)
class Reference:
    """A sampled reference for point C: the simulator's scenarios and the planner's routes alike. Arrays
    have one row per sample at times ``t`` (s); a single sample is a robot told to rest there.

    pose (K, 3): q_d = [x, y, θ] of point C; velocity (K, 3): q̇_d; accel (K, 3): q̈_d;
    unicycle (K, 2): [v_r, ω_r] of the reference robot (H⁺ q̇_d when the reference is infeasible);
    offset: the distance a of point C ahead of the axle; residual: max feasibility residual, m/s.
    The reference robot's own path (its axle midpoint, heading, speeds) is ``x``, ``y``, ``theta``, ``v``, ``omega``.
    """

    name: str
    t: np.ndarray
    pose: np.ndarray
    velocity: np.ndarray
    accel: np.ndarray
    unicycle: np.ndarray
    offset: float
    residual: float = 0.0
    note: str = ""

    def __post_init__(self) -> None:
        k = len(self.t)
        if k < 1:
            raise ValueError("t: a reference needs at least 1 sample")
        for name, cols in (("pose", 3), ("velocity", 3), ("accel", 3), ("unicycle", 2)):
            value = getattr(self, name)
            if value.shape != (k, cols):
                raise ValueError(f"{name}: expected shape ({k}, {cols}), got {value.shape}")
            if not np.all(np.isfinite(value)):
                raise ValueError(f"{name}: every sample must be finite")
        if not np.all(np.diff(self.t) > 0):
            raise ValueError("t: times must increase")
        if not self.offset > 0:
            raise ValueError(f"offset: must be > 0, got {self.offset}")
        for array in (self.t, self.pose, self.velocity, self.accel, self.unicycle):
            array.setflags(write=False)

    @property
    def feasible(self) -> bool:
        return self.residual <= FEASIBILITY_TOLERANCE

    @property
    def dt(self) -> float:
        if len(self.t) < 2:
            raise ValueError("dt: a one-sample reference has no time step")
        return float(self.t[1] - self.t[0])

    @property
    def duration(self) -> float:
        return float(self.t[-1] - self.t[0])

    @property
    def theta(self) -> np.ndarray:
        return self.pose[:, 2]

    @property
    def x(self) -> np.ndarray:
        """The reference robot's axle midpoint (point C less a along the heading)."""
        return self.pose[:, 0] - self.offset * np.cos(self.theta)

    @property
    def y(self) -> np.ndarray:
        return self.pose[:, 1] - self.offset * np.sin(self.theta)

    @property
    def v(self) -> np.ndarray:
        return self.unicycle[:, 0]

    @property
    def omega(self) -> np.ndarray:
        return self.unicycle[:, 1]

    def __len__(self) -> int:
        return len(self.t)


def point_c_states(x, y, theta, unicycle, unicycle_rate, offset: float):
    """q_d, q̇_d = H v, q̈_d = Ḣ v + H v̇ of point C for a unicycle whose axle midpoint is at (x, y) with
    heading θ, speeds ``unicycle`` (K, 2) and their rates (K, 2): the one place this kinematics is written."""
    theta = np.asarray(theta, dtype=float)
    v, w = unicycle[:, 0], unicycle[:, 1]
    vd, wd = unicycle_rate[:, 0], unicycle_rate[:, 1]
    c, s = np.cos(theta), np.sin(theta)
    pose = np.stack([x + offset * c, y + offset * s, theta], axis=-1)
    # H(θ)·(v, ω) written out (a replanned route has ~10⁴ samples: einsum over (K, 3, 2) was 3× slower)
    aw = offset * w
    velocity = np.stack([v * c - aw * s, v * s + aw * c, w], axis=-1)
    ax = vd * c - v * s * w - offset * (wd * s + w * w * c)
    ay = vd * s + v * c * w + offset * (wd * c - w * w * s)
    return pose, velocity, np.stack([ax, ay, wd], axis=-1)


def _from_midpoint_state(name, t, x, y, theta, unicycle, unicycle_rate, offset, note=""):
    pose, velocity, accel = point_c_states(x, y, theta, unicycle, unicycle_rate, offset)
    return Reference(name, t, pose, velocity, accel, unicycle, offset, 0.0, note)


def time_grid(duration: float, dt: float) -> np.ndarray:
    if not (duration > 0 and dt > 0):
        raise ValueError(f"duration and dt must be > 0, got {duration}, {dt}")
    return np.arange(int(round(duration / dt)) + 1) * dt


def from_unicycle(
    v_r: Callable[[np.ndarray], np.ndarray],
    omega_r: Callable[[np.ndarray], np.ndarray],
    duration: float,
    dt: float,
    start_pose: "tuple[float, float, float]" = (0.0, 0.0, 0.0),
    offset: float = 0.05,
    name: str = "unicycle",
) -> Reference:
    """The reference whose point C belongs to a unicycle driven by ``v_r(t)``, ``ω_r(t)`` (vectorised
    callables) from the axle-midpoint pose ``start_pose``. Integrated by RK4 on the grid, so feasible
    by construction; the rates v̇_r, ω̇_r come from central differences of the callables."""
    t = time_grid(duration, dt)

    def rate(state, time):
        return np.array([v_r(time) * math.cos(state[2]), v_r(time) * math.sin(state[2]), omega_r(time)])

    states = np.empty((len(t), 3))
    states[0] = start_pose
    for k in range(len(t) - 1):
        s, h, tk = states[k], dt, t[k]
        k1 = rate(s, tk)
        k2 = rate(s + 0.5 * h * k1, tk + 0.5 * h)
        k3 = rate(s + 0.5 * h * k2, tk + 0.5 * h)
        k4 = rate(s + h * k3, tk + h)
        states[k + 1] = s + h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
    unicycle = np.stack([np.broadcast_to(v_r(t), t.shape), np.broadcast_to(omega_r(t), t.shape)], axis=-1).astype(float)
    eps = 1e-6
    unicycle_rate = np.stack(
        [
            (np.asarray(v_r(t + eps)) - np.asarray(v_r(t - eps))) / (2 * eps),
            (np.asarray(omega_r(t + eps)) - np.asarray(omega_r(t - eps))) / (2 * eps),
        ],
        axis=-1,
    ) * np.ones((len(t), 1))
    return _from_midpoint_state(name, t, states[:, 0], states[:, 1], states[:, 2], unicycle, unicycle_rate, offset)


def from_midpoint_path(name, t, x, y, dx, dy, ddx, ddy, offset: float = 0.05) -> Reference:
    """A reference whose axle midpoint follows (x(t), y(t)) with the heading of its tangent: the robot
    drives forward along the path (speed must not vanish)."""
    speed_sq = dx * dx + dy * dy
    if np.any(speed_sq <= 1e-12):
        raise ValueError("path: the speed along the path must stay > 0 (the heading is its tangent)")
    speed = np.sqrt(speed_sq)
    theta = np.unwrap(np.arctan2(dy, dx))
    omega = (dx * ddy - dy * ddx) / speed_sq
    speed_rate = (dx * ddx + dy * ddy) / speed
    omega_rate = np.gradient(omega, t, edge_order=2)
    unicycle = np.stack([speed, omega], axis=-1)
    return _from_midpoint_state(name, t, x, y, theta, unicycle, np.stack([speed_rate, omega_rate], axis=-1), offset)


def paper_circle(
    duration: float = 20.0,
    dt: float = 0.001,
    offset: float = 0.05,
    radius: float = 1.0,
    period: float = 5.0,
    centre: "tuple[float, float]" = (1.0, 1.0),
) -> Reference:
    """Spec section 3's feasible reading of the paper's circle: point C on the circle (centre (1, 1),
    ρ = 1 m, 5 s, counter-clockwise from φ = π/2) with heading θ_d = φ + π/2 − asin(a/ρ)."""
    if not radius > offset:
        raise ValueError(f"radius: must exceed the offset a = {offset}, got {radius}")
    t = time_grid(duration, dt)
    omega = 2.0 * math.pi / period
    phi = omega * t + math.pi / 2.0
    beta = math.asin(offset / radius)
    pose = np.stack(
        [centre[0] + radius * np.cos(phi), centre[1] + radius * np.sin(phi), phi + math.pi / 2.0 - beta], axis=-1
    )
    velocity = np.stack([-radius * omega * np.sin(phi), radius * omega * np.cos(phi), np.full_like(t, omega)], axis=-1)
    accel = np.stack([-radius * omega**2 * np.cos(phi), -radius * omega**2 * np.sin(phi), np.zeros_like(t)], axis=-1)
    unicycle = np.stack([np.full_like(t, omega * math.sqrt(radius**2 - offset**2)), np.full_like(t, omega)], axis=-1)
    residual = float(feasibility_residual(pose, velocity, offset).max())
    return Reference(
        "paper-circle",
        t,
        pose,
        velocity,
        accel,
        unicycle,
        offset,
        residual,
        "feasible heading θ_d = φ + π/2 − asin(a/ρ) (docs/spec.md, section 3)",
    )


def paper_literal(duration: float = 20.0, dt: float = 0.001, offset: float = 0.05) -> Reference:
    """The paper's circle read literally, θ_d = φ: the heading points radially outward, a quarter turn
    off the direction of travel. INFEASIBLE: it asks point C for ~1.26 m/s sideways."""
    feasible = paper_circle(duration, dt, offset)
    t = feasible.t
    phi = 2.0 * math.pi * t / 5.0 + math.pi / 2.0
    pose = feasible.pose.copy()
    pose[:, 2] = phi
    velocity = feasible.velocity
    unicycle = unicycle_of(pose[:, 2], velocity, offset)
    residual = float(feasibility_residual(pose, velocity, offset).max())
    return Reference(
        "paper-literal",
        t,
        pose,
        velocity.copy(),
        feasible.accel.copy(),
        unicycle,
        offset,
        residual,
        "the paper's literal θ_d = φ: infeasible (radial heading)",
    )


def figure_eight(
    duration: float = 20.0,
    dt: float = 0.001,
    offset: float = 0.05,
    width: float = 1.0,
    height: float = 0.5,
    period: float = 10.0,
    centre: "tuple[float, float]" = (1.0, 1.0),
) -> Reference:
    """A lemniscate of Gerono for the axle midpoint, x = c_x + w sin Ωt, y = c_y + h sin 2Ωt, driven forward."""
    t = time_grid(duration, dt)
    w = 2.0 * math.pi / period
    x, y = centre[0] + width * np.sin(w * t), centre[1] + height * np.sin(2 * w * t)
    dx, dy = width * w * np.cos(w * t), 2 * height * w * np.cos(2 * w * t)
    ddx, ddy = -width * w * w * np.sin(w * t), -4 * height * w * w * np.sin(2 * w * t)
    return from_midpoint_path("figure-eight", t, x, y, dx, dy, ddx, ddy, offset)


def from_samples(
    name: str,
    t,
    pose,
    velocity,
    accel=None,
    offset: float = 0.05,
    on_infeasible: str = "warn",
    tolerance: float = FEASIBILITY_TOLERANCE,
) -> Reference:
    """A user-given reference, checked for feasibility. ``on_infeasible``: "warn" (InfeasibleReferenceWarning),
    "raise" (ValueError) or "ignore". Missing ``accel`` is differentiated numerically from ``velocity``."""
    if on_infeasible not in ("warn", "raise", "ignore"):
        raise ValueError(f"on_infeasible: expected 'warn', 'raise' or 'ignore', got {on_infeasible!r}")
    t = np.asarray(t, dtype=float)
    pose = np.array(pose, dtype=float)
    velocity = np.array(velocity, dtype=float)
    accel = np.gradient(velocity, t, axis=0, edge_order=2) if accel is None else np.array(accel, dtype=float)
    residual = float(feasibility_residual(pose, velocity, offset).max())
    if residual > tolerance:
        message = (
            f"reference {name!r} is kinematically infeasible: max residual of H⁺ is {residual:.3g} m/s "
            f"(tolerance {tolerance:g}); point C is asked to move sideways"
        )
        if on_infeasible == "raise":
            raise ValueError(message)
        if on_infeasible == "warn":
            warnings.warn(message, InfeasibleReferenceWarning, stacklevel=2)
    unicycle = unicycle_of(pose[:, 2], velocity, offset)
    return Reference(name, t, pose, velocity, accel, unicycle, offset, residual)


def check(reference: Reference, on_infeasible: str = "warn", tolerance: float = FEASIBILITY_TOLERANCE) -> float:
    """Recomputes a reference's residual and warns or raises as :func:`from_samples` does; returns it."""
    return from_samples(
        reference.name,
        reference.t,
        reference.pose,
        reference.velocity,
        reference.accel,
        reference.offset,
        on_infeasible,
        tolerance,
    ).residual


BUILTIN = {"paper-circle": paper_circle, "paper-literal": paper_literal, "figure-eight": figure_eight}


def builtin(name: str, duration: float, dt: float, offset: float = 0.05) -> Reference:
    try:
        make = BUILTIN[name]
    except KeyError:
        raise ValueError(f"reference: unknown {name!r}, expected one of {sorted(BUILTIN)}") from None
    return make(duration=duration, dt=dt, offset=offset)


__all__ = [
    "FEASIBILITY_TOLERANCE",
    "InfeasibleReferenceWarning",
    "Reference",
    "builtin",
    "check",
    "feasibility_residual",
    "figure_eight",
    "from_midpoint_path",
    "from_samples",
    "from_unicycle",
    "kinematics",
    "paper_circle",
    "paper_literal",
    "time_grid",
    "unicycle_of",
    "wrap_angle",
]
