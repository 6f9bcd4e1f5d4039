"""Dead reckoning from the wheel encoders and the IMU yaw rate, and the state source that wraps a robot
without a pose sensor in it.

:class:`Odometry` estimates the pose of point C and [v, ω] from the
wheel encoders and the IMU when a source gives no external pose (the serial link). The fusion:

- forward speed v from the encoders: v = r(Δφ_R + Δφ_L)/(2Δt), counts differenced over the period;
- yaw rate by a complementary filter: ω = g·(ω_imu − b) + (1 − g)·ω_enc with ω_enc = r(Δφ_R − Δφ_L)/(2LΔt).
  The gyro carries the high frequencies (it is not quantised: one encoder tick per ms is 0.05 rad/s of yaw
  rate), the encoders the low ones, through the bias estimate b, which follows ω_imu − ω_enc with time
  constant ``bias_time_constant``; the heading is the integral of ω. b starts from the gyro's mean at rest when
  one is given (:meth:`Odometry.reset`): learnt on the move instead, the bias leaves a permanent heading offset
  of about g·b·τ (1.8 mrad for 1 mrad/s), which turns into millimetres of lateral error per metre driven;
- position: the axle midpoint advances by v·Δt along the mid-period heading; C is ``offset`` ahead of it;
- sideways creep (``creep_speed`` ε > 0): a tyre carries a sideways force only by creeping sideways, and
  the encoders never see it. The driven wheels, carrying ``load_fraction`` of the weight on a floor of grip μ,
  hold the centripetal v ω with the axle creeping outward at ε v ω / (μ · load_fraction · g) (a regularised
  Coulomb contact within its band; cornering stiffness μN/ε per wheel), which the midpoint takes in. In the
  room's turns that is millimetres of lateral error that no encoder count shows.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Optional, Sequence, Tuple

import numpy as np

from afdsc.common import checks
from afdsc.contract import V2_DRIVE_LOAD_FRACTION, V2_FLOOR_MU
from afdsc.experiment.loop import RobotState, StateSource


@dataclass(frozen=True)
class OdometryConfig:
    """Geometry of contract v1 by default; ``gyro_weight`` g of the complementary yaw-rate filter;
    ``bias_time_constant`` of the gyro-bias estimate, s (a bias not known at the start is learnt at this
    pace, and the heading keeps the offset g·b·τ it took meanwhile: 2 mrad for a 1 mrad/s bias)."""

    wheel_radius: float = 0.06
    half_track: float = 0.3
    offset: float = 0.05
    encoder_ticks: int = 12000
    gyro_weight: float = 0.9
    bias_time_constant: float = 2.0
    #: The tyre's creep band ε, m/s (0: no sideways creep), and what sets the contact's force per unit
    #: creep: the floor's grip μ, the driven wheels' share of the weight, g.
    creep_speed: float = 0.0
    grip: float = V2_FLOOR_MU
    load_fraction: float = V2_DRIVE_LOAD_FRACTION
    gravity: float = 9.81

    def __post_init__(self) -> None:
        checks.positive(self, "wheel_radius", "half_track", "bias_time_constant", "grip", "load_fraction", "gravity")
        checks.non_negative(self, "offset", "creep_speed")
        checks.check_int("encoder_ticks", self.encoder_ticks, 1)
        checks.in_range(self, "gyro_weight", 0.0, 1.0)


class Odometry:
    """Dead reckoning of point C from encoder counts and the IMU yaw rate (fusion in the module doc)."""

    def __init__(
        self, config: OdometryConfig = OdometryConfig(), pose: Sequence[float] = (0.0, 0.0, 0.0), gyro_bias: float = 0.0
    ):
        self.config = config
        self.reset(pose, gyro_bias)

    def reset(self, pose: Sequence[float], gyro_bias: float = 0.0) -> None:
        """Starts from a known pose of C (the map pose the mission starts at) and the gyro's bias, rad/s (its
        mean yaw rate at rest, :meth:`afdsc.experiment.robots.SerialRobot.yaw_rate_at_rest`; 0: unknown)."""
        checks.check_range("gyro_bias", gyro_bias, -10.0, 10.0)
        a = self.config.offset
        x, y, theta = (float(v) for v in pose)
        self.theta = theta
        self.mid = np.array([x - a * math.cos(theta), y - a * math.sin(theta)])
        self.bias = float(gyro_bias)
        self._counts: Optional[np.ndarray] = None
        self.velocity = np.zeros(2)

    @property
    def pose(self) -> np.ndarray:
        a = self.config.offset
        return np.array([self.mid[0] + a * math.cos(self.theta), self.mid[1] + a * math.sin(self.theta), self.theta])

    def update(self, wheel_counts: Sequence[float], yaw_rate: Optional[float], dt: float) -> np.ndarray:
        """Advances by one period; returns the pose of C. ``yaw_rate`` None: encoders only."""
        cfg = self.config
        counts = np.asarray(wheel_counts, dtype=float)
        if self._counts is None or not dt > 0:
            self._counts = counts
            return self.pose
        dphi = (counts - self._counts) * (2.0 * math.pi / cfg.encoder_ticks)
        self._counts = counts
        v = cfg.wheel_radius * (dphi[0] + dphi[1]) / (2.0 * dt)
        omega_enc = cfg.wheel_radius * (dphi[0] - dphi[1]) / (2.0 * cfg.half_track * dt)
        if yaw_rate is None or not math.isfinite(yaw_rate):
            omega = omega_enc
        else:
            self.bias += min(1.0, dt / cfg.bias_time_constant) * ((yaw_rate - omega_enc) - self.bias)
            omega = cfg.gyro_weight * (yaw_rate - self.bias) + (1.0 - cfg.gyro_weight) * omega_enc
        sideways = 0.0
        if cfg.creep_speed > 0.0:
            # outward, within the creep band (past it the contact slides and the model no longer holds)
            demand = v * omega / (cfg.grip * cfg.load_fraction * cfg.gravity)
            sideways = -cfg.creep_speed * max(-1.0, min(1.0, demand))
        mx, my, theta = _advance_midpoint(self.mid[0], self.mid[1], self.theta, v, omega, dt, sideways)
        self.mid = np.array([mx, my])
        self.theta = math.atan2(math.sin(theta), math.cos(theta))
        self.velocity = np.array([v, omega])
        return self.pose


def _advance_midpoint(
    mx: float, my: float, theta: float, v: float, omega: float, dt: float, sideways: float = 0.0
) -> Tuple[float, float, float]:
    """The unicycle over ``dt`` at constant v and ω, the axle midpoint along the mid-period heading and
    ``sideways`` (m/s, to its left) across it (scalars: the prediction runs every tick of a serial run); the
    heading is not wrapped."""
    heading_mid = theta + 0.5 * omega * dt
    sin, cos = math.sin(heading_mid), math.cos(heading_mid)
    return mx + v * dt * cos - sideways * dt * sin, my + v * dt * sin + sideways * dt * cos, theta + omega * dt


def predict_pose(pose_c: Sequence[float], velocity: Sequence[float], dt: float, offset: float) -> np.ndarray:
    """Pose of C ``dt`` later at the measured v and ω (a measurement ``dt`` old brought up to now);
    ``offset``: C's distance ahead of the axle midpoint."""
    x, y, theta = (float(q) for q in pose_c)
    mx, my, turned = _advance_midpoint(
        x - offset * math.cos(theta), y - offset * math.sin(theta), theta, float(velocity[0]), float(velocity[1]), dt
    )
    return np.array([mx + offset * math.cos(turned), my + offset * math.sin(turned), turned])


class OdometrySource:
    """Wraps a source that has no pose (encoders + IMU only) and fills ``pose`` and ``velocity`` from
    :class:`Odometry`. The period is taken from the source's timestamps, or ``nominal_dt`` when they do
    not advance (a repeated telemetry frame)."""

    def __init__(self, source: StateSource, odometry: Odometry, nominal_dt: float):
        self.source, self.odometry, self.nominal_dt = source, odometry, nominal_dt
        self._last_t: Optional[float] = None

    def read(self) -> RobotState:
        state = self.source.read()
        if state.pose is not None and state.velocity is not None:
            return state
        if state.wheel_counts is None:
            raise RuntimeError("state source gives neither a pose nor encoder counts")
        dt = self.nominal_dt if self._last_t is None else state.t - self._last_t
        if self._last_t is not None and not dt > 0:
            # the same telemetry frame again: nothing new to integrate, hold the estimate
            return _with_estimate(state, self.odometry.pose, self.odometry.velocity)
        self._last_t = state.t
        pose = self.odometry.update(state.wheel_counts, state.yaw_rate, dt)
        return _with_estimate(state, pose, self.odometry.velocity)


def _with_estimate(state: RobotState, pose: np.ndarray, velocity: np.ndarray) -> RobotState:
    return RobotState(
        t=state.t,
        pose=pose.copy(),
        velocity=velocity.copy(),
        wheel_counts=state.wheel_counts,
        yaw_rate=state.yaw_rate,
        age=state.age,
        true_pose=state.true_pose,
    )


__all__ = ["Odometry", "OdometryConfig", "OdometrySource", "predict_pose"]
