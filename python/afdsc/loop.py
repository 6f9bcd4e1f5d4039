"""The fixed-rate control loop: read the latest state, step the controller, send the command, every Ts.

:class:`FixedRateLoop` runs over any :class:`StateSource` and :class:`ActuatorSink` (the simulator, the
serial link to the STM32 or its emulator) and a *policy* ``policy(tick, t, state) -> torque | None``
(the mission's controller step; ``None`` ends the run). Two modes:

- **simulated time** (``realtime=False``): no waiting; tick k happens at t = k·Ts of simulated time and the
  sink advances the plant by Ts. The loop runs as fast as the machine allows. A tick whose compute time
  exceeds Ts is counted as a deadline miss: it *would* have missed on a real-time schedule.
- **real time** (``realtime=True``): tick k is released at t0 + k·Ts of the monotonic clock
  (``time.perf_counter``, monotonic with the best resolution); the loop sleeps until shortly before the
  release, then spins for the last ``spin_s``, because ``time.sleep`` overshoots by 50-100 µs on Linux. A tick
  whose work ends after its deadline (its release + Ts) is a miss with lateness = end − deadline. After an
  overrun the loop does not burst to catch up: the releases already in the past are skipped and counted
  (``skipped_periods``), as a firmware loop on a timer interrupt would drop them.

On leaving the loop, for any reason (Ctrl-C included), the sink receives a zero command.

Odometry (:class:`Odometry`, :class:`OdometrySource`) estimates the pose of point C and [v, ω] from the
wheel encoders and the IMU when a source gives no external pose (the serial link). The fusion:

- forward speed v from the encoders: v = r(Δφ_R + Δφ_L)/(2Δt), counts differenced over the period;
- yaw rate by a complementary filter: ω = g·(ω_imu − b) + (1 − g)·ω_enc with ω_enc = r(Δφ_R − Δφ_L)/(2LΔt).
  The gyro carries the high frequencies (it is not quantised: one encoder tick per ms is 0.05 rad/s of yaw
  rate), the encoders the low ones, through the bias estimate b, which follows ω_imu − ω_enc with time
  constant ``bias_time_constant``; the heading is the integral of ω;
- position: the axle midpoint advances by v·Δt along the mid-period heading; C is ``offset`` ahead of it.
"""

from __future__ import annotations

import math
import time
from dataclasses import asdict, dataclass, field
from typing import Callable, Optional, Sequence

import numpy as np

from afdsc import checks

try:  # Python 3.8 has typing.Protocol
    from typing import Protocol
except ImportError:  # pragma: no cover
    Protocol = object  # type: ignore


# --- what the loop reads and writes ----------------------------------------------------------------

@dataclass
class RobotState:
    """The latest measurement. A field a source cannot give is None.

    ``t``: the source's own time of the measurement (simulated time, or the board's timestamp), s;
    ``pose``: (x, y, θ) of point C; ``velocity``: (v, ω); ``wheel_counts``: cumulative encoder counts
    (right, left); ``yaw_rate``: the IMU's, rad/s; ``age``: how old the measurement is, s;
    ``true_pose``: the simulator's true pose of C (for metrics only, never for control)."""

    t: float
    pose: Optional[np.ndarray] = None
    velocity: Optional[np.ndarray] = None
    wheel_counts: Optional[np.ndarray] = None
    yaw_rate: Optional[float] = None
    age: float = 0.0
    true_pose: Optional[np.ndarray] = None


class StateSource(Protocol):
    def read(self) -> RobotState: ...


class ActuatorSink(Protocol):
    def send(self, wheel_torque: np.ndarray) -> None: ...  # [τ_right, τ_left], N·m


Policy = Callable[[int, float, RobotState], Optional[np.ndarray]]


# --- the loop --------------------------------------------------------------------------------------

@dataclass(frozen=True)
class LoopConfig:
    """``rate_hz``: 1000 (contract v1's Ts = 1 ms) or e.g. 100; ``realtime``: wait on the monotonic clock
    (serial link) or run in simulated time as fast as possible; ``spin_s``: busy-wait before a release;
    ``max_ticks``: an upper bound on the run (None: until the policy returns None)."""

    rate_hz: float = 1000.0
    realtime: bool = False
    spin_s: float = 2e-4
    max_ticks: Optional[int] = None

    def __post_init__(self) -> None:
        if not (math.isfinite(self.rate_hz) and 0 < self.rate_hz <= 20000):
            raise ValueError(f"rate_hz: must be in (0, 20000], got {self.rate_hz}")
        if not (math.isfinite(self.spin_s) and 0 <= self.spin_s < 1.0 / self.rate_hz + 1e-3):
            raise ValueError(f"spin_s: must be >= 0 and about a period at most, got {self.spin_s}")
        if self.max_ticks is not None and not (isinstance(self.max_ticks, int) and self.max_ticks > 0):
            raise ValueError(f"max_ticks: must be a positive integer or None, got {self.max_ticks!r}")

    @property
    def period(self) -> float:
        return 1.0 / self.rate_hz


@dataclass
class DeadlineStats:
    """Timing of one run. ``misses``: ticks whose work ended after their deadline (simulated time: whose
    compute took longer than Ts); ``worst_lateness_s``: the largest overrun; ``skipped_periods``: real-time
    releases dropped after overruns; ``achieved_rate_hz``: ticks per wall-clock second (simulated time:
    how much faster than real time the loop ran, times the rate)."""

    period: float
    realtime: bool
    ticks: int = 0
    misses: int = 0
    skipped_periods: int = 0
    worst_lateness_s: float = 0.0
    max_compute_s: float = 0.0
    total_compute_s: float = 0.0
    wall_s: float = 0.0
    lateness_log: list = field(default_factory=list, repr=False)  # (tick, lateness) of the first misses

    @property
    def achieved_rate_hz(self) -> float:
        return self.ticks / self.wall_s if self.wall_s > 0 else 0.0

    @property
    def miss_ratio(self) -> float:
        return self.misses / self.ticks if self.ticks else 0.0

    @property
    def mean_compute_s(self) -> float:
        return self.total_compute_s / self.ticks if self.ticks else 0.0

    def record(self, tick: int, compute: float, lateness: float) -> None:
        self.ticks += 1
        self.total_compute_s += compute
        self.max_compute_s = max(self.max_compute_s, compute)
        if lateness > 0:
            self.misses += 1
            self.worst_lateness_s = max(self.worst_lateness_s, lateness)
            if len(self.lateness_log) < 100:
                self.lateness_log.append((tick, lateness))

    def merge(self, other: "DeadlineStats") -> "DeadlineStats":
        """The accounting of two runs together (same period and mode)."""
        merged = DeadlineStats(self.period, self.realtime)
        for name in ("ticks", "misses", "skipped_periods", "total_compute_s", "wall_s"):
            setattr(merged, name, getattr(self, name) + getattr(other, name))
        merged.worst_lateness_s = max(self.worst_lateness_s, other.worst_lateness_s)
        merged.max_compute_s = max(self.max_compute_s, other.max_compute_s)
        return merged

    def as_dict(self) -> dict:
        values = asdict(self)
        values.pop("lateness_log")
        values.update(rate_hz=1.0 / self.period, achieved_rate_hz=self.achieved_rate_hz, miss_ratio=self.miss_ratio,
                      mean_compute_s=self.mean_compute_s)
        return values


def _wait_until(deadline: float, clock: Callable[[], float], sleep: Callable[[float], None], spin: float) -> None:
    remaining = deadline - clock()
    if remaining > spin:
        sleep(remaining - spin)
    while clock() < deadline:
        pass


class FixedRateLoop:
    """Runs ``policy`` at a fixed rate between a state source and an actuator sink, accounting deadlines.

    ``clock`` and ``sleep`` are injectable (tests use a fake clock); the defaults are ``time.perf_counter``
    and ``time.sleep``."""

    def __init__(self, source: StateSource, sink: ActuatorSink, policy: Policy, config: LoopConfig = LoopConfig(),
                 clock: Callable[[], float] = time.perf_counter, sleep: Callable[[float], None] = time.sleep):
        self.source, self.sink, self.policy, self.config = source, sink, policy, config
        self.clock, self.sleep = clock, sleep
        self.stats = DeadlineStats(config.period, config.realtime)

    def run(self) -> DeadlineStats:
        cfg, clock = self.config, self.clock
        period = cfg.period
        stats = self.stats = DeadlineStats(period, cfg.realtime)
        start = clock()
        release = start
        tick = 0
        try:
            while cfg.max_ticks is None or tick < cfg.max_ticks:
                if cfg.realtime:
                    _wait_until(release, clock, self.sleep, cfg.spin_s)
                    t = release - start
                else:
                    t = tick * period
                began = clock()
                state = self.source.read()
                torque = self.policy(tick, t, state)
                if torque is None:
                    break
                self.sink.send(np.asarray(torque, dtype=float))
                ended = clock()
                compute = ended - began
                lateness = ended - (release + period) if cfg.realtime else compute - period
                stats.record(tick, compute, lateness)
                tick += 1
                release += period
                if cfg.realtime and ended > release:
                    behind = int((ended - release) // period) + 1
                    stats.skipped_periods += behind
                    release += behind * period
        finally:
            stats.wall_s = clock() - start
            self.sink.send(np.zeros(2))  # never leave the motors with the last torque
        return stats


# --- odometry from encoders and IMU ------------------------------------------------------------------

@dataclass(frozen=True)
class OdometryConfig:
    """Geometry of contract v1 by default; ``gyro_weight`` g of the complementary yaw-rate filter;
    ``bias_time_constant`` of the gyro-bias estimate, s (while it converges the heading takes a fixed
    offset of about g·b·τ: 2 mrad for a 1 mrad/s bias)."""

    wheel_radius: float = 0.06
    half_track: float = 0.3
    offset: float = 0.05
    encoder_ticks: int = 12000
    gyro_weight: float = 0.9
    bias_time_constant: float = 2.0

    def __post_init__(self) -> None:
        checks.positive(self, "wheel_radius", "half_track", "bias_time_constant")
        checks.non_negative(self, "offset")
        if not (isinstance(self.encoder_ticks, int) and self.encoder_ticks > 0):
            raise ValueError(f"encoder_ticks: must be a positive integer, got {self.encoder_ticks!r}")
        if not 0.0 <= self.gyro_weight <= 1.0:
            raise ValueError(f"gyro_weight: must be in [0, 1], got {self.gyro_weight}")


class Odometry:
    """Dead reckoning of point C from encoder counts and the IMU yaw rate (fusion in the module doc)."""

    def __init__(self, config: OdometryConfig = OdometryConfig(), pose: Sequence[float] = (0.0, 0.0, 0.0)):
        self.config = config
        self.reset(pose)

    def reset(self, pose: Sequence[float]) -> None:
        """Starts from a known pose of C (the map pose the mission starts at)."""
        a = self.config.offset
        x, y, theta = (float(v) for v in pose)
        self.theta = theta
        self.mid = np.array([x - a * math.cos(theta), y - a * math.sin(theta)])
        self.bias = 0.0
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
        heading_mid = self.theta + 0.5 * omega * dt
        self.mid += v * dt * np.array([math.cos(heading_mid), math.sin(heading_mid)])
        self.theta = math.atan2(math.sin(self.theta + omega * dt), math.cos(self.theta + omega * dt))
        self.velocity = np.array([v, omega])
        return self.pose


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
    return RobotState(t=state.t, pose=pose.copy(), velocity=velocity.copy(), wheel_counts=state.wheel_counts,
                      yaw_rate=state.yaw_rate, age=state.age, true_pose=state.true_pose)


__all__ = ["ActuatorSink", "DeadlineStats", "FixedRateLoop", "LoopConfig", "Odometry", "OdometryConfig",
           "OdometrySource", "Policy", "RobotState", "StateSource"]
