"""The two robots behind the loop's state source and actuator sink: the simulator's true robot and a
board over the serial link.
"""

from __future__ import annotations

import math
import time
from typing import Callable, Optional, Sequence, Tuple

import numpy as np

from afdsc.contract import ROOM_EXPERIMENT_CONTRACT
from afdsc.experiment.loop import RobotState
from afdsc.experiment.odometry import Odometry, OdometryConfig, OdometrySource


class SimulatedRobot:
    """The TRUE robot of the simulator behind the loop's source/sink: reads the pose of C with the
    contract's noise and [v, ω] from 12000-tick encoders (the wheels' own angles); ``send`` hands the command
    to the plant for one period. Under ``contract`` v2 the robot drives on the friction-limited floor and its
    drive applies each command one period later through the 2 ms lag; under v3 (the room experiment's,
    :data:`afdsc.contract.ROOM_EXPERIMENT_CONTRACT`) it does so on v3's tyre and reports its IMU too (yaw rate
    and body-frame acceleration, the seed's biases and noise, :mod:`afdsc.sim.sensors`)."""

    def __init__(
        self,
        mass: float,
        pose: Sequence[float],
        seed: int,
        ts: float,
        pose_noise: Tuple[float, float] = (0.5e-3, 0.5e-3),
        contract: str = ROOM_EXPERIMENT_CONTRACT,
    ):
        from afdsc.sim.plant import OMEGA, PHI_L, PHI_R, Plant, contract_plant
        from afdsc.sim.sensors import SensorConfig, Sensors, imu_readings

        config = contract_plant("A", contract).with_mass(mass)
        self.config = config
        self.contract = contract
        self.plant = Plant(config, np.asarray(pose, float)[None, :])
        self.sensors = Sensors(
            SensorConfig(pose_noise_m=pose_noise[0], pose_noise_rad=pose_noise[1]),
            [seed],
            config.wheel_radius,
            config.half_track,
        )
        self._wheels = [PHI_R, PHI_L]
        self._omega, self._imu_readings = OMEGA, imu_readings
        self.sensors.start_encoders(self.plant.states[:, self._wheels])
        self.ts = ts
        self._noise = np.zeros((0, 3))
        self._imu_bias = self.sensors.imu_bias() if contract == "v3" else None
        self._imu_noise = np.zeros((0, 3))
        self._time = 0.0

    def read(self) -> RobotState:
        if not len(self._noise):
            self._noise = self.sensors.pose_noise(5000)[:, 0, :]
        noise, self._noise = self._noise[0], self._noise[1:]
        true_pose = self.plant.poses[0].copy()
        states = self.plant.states
        velocity = self.sensors.body_velocity(states[:, self._wheels], self.ts)[0]
        state = RobotState(t=self._time, pose=true_pose + noise, velocity=velocity, true_pose=true_pose)
        if self._imu_bias is not None:
            if not len(self._imu_noise):
                self._imu_noise = self.sensors.imu_noise(5000)[:, 0, :]
            imu_noise, self._imu_noise = self._imu_noise[:1], self._imu_noise[1:]
            forward, lateral = self.plant.forward_acceleration, self.plant.lateral_acceleration
            yaw_rate, accel = self._imu_readings(states[:, self._omega], forward, lateral, self._imu_bias, imu_noise)
            state.yaw_rate, state.accel = float(yaw_rate[0]), accel[0]
        return state

    def send(self, wheel_torque: np.ndarray) -> None:
        self.plant.step(np.asarray(wheel_torque, float).reshape(1, 2), self.ts)
        self._time += self.ts

    @property
    def true_pose(self) -> np.ndarray:
        return self.plant.poses[0].copy()


class SerialRobot:
    """The robot behind a :class:`afdsc.link.robot_io.RobotLink`: encoders and IMU in (no pose: the loop
    wraps this in :class:`afdsc.experiment.odometry.OdometrySource`), wheel torques out. ``truth(board_us)``, when
    given, returns the emulated plant's true pose of C when the board's clock read ``board_us`` (the telemetry's
    stamp: metrics and collision checks, never control), else None. ``creep_speed``: the tyre's creep band the
    odometry takes the sideways creep in the turns in with (:class:`afdsc.experiment.odometry.OdometryConfig`)."""

    def __init__(self, link, truth: Optional[Callable[[int], Optional[np.ndarray]]] = None, creep_speed: float = 0.0):
        from afdsc.link import protocol

        self.link = link
        self.truth = truth
        self.creep_speed = creep_speed
        self._delta = protocol.encoder_delta
        self._counts = None
        self._raw = None
        self._t0: Optional[float] = None
        self._board_t = 0.0
        self._last_board_us: Optional[int] = None
        self._epoch = 0
        self._offset: Optional[float] = None  # our clock minus the board's, at the fastest frame seen

    def read(self) -> RobotState:
        sample = self.link.latest_telemetry()
        if sample is None:
            raise RuntimeError("serial: no telemetry from the board")
        tm = sample.telemetry
        raw = np.array([tm.encoder_right, tm.encoder_left], dtype=np.int64)
        if sample.board_epoch != self._epoch:  # the board reset: its counters and clock restarted from zero,
            self._epoch = sample.board_epoch  # so re-base both (the motion during the reset itself is lost)
            self._raw = self._last_board_us = self._offset = None
        if self._counts is None:
            self._counts = np.zeros(2)
        elif self._raw is not None:  # unwrap the board's int32 counters
            self._counts = self._counts + np.array([self._delta(int(raw[i]), int(self._raw[i])) for i in range(2)])
        self._raw = raw
        step = 0.0
        if self._last_board_us is not None:
            step = ((tm.board_time_us - self._last_board_us) % _board_modulo()) * 1e-6
            self._board_t += step
        self._last_board_us = tm.board_time_us
        # When the board measured this, on our clock: its own time plus the smallest offset seen (the fastest
        # frame's transfer), let grow by a crystal's drift. A frame that waited in the pty, or behind a reader
        # the scheduler held back, is older than its arrival says, and the loop predicts over all of it.
        offset = float(sample.received_at) - self._board_t
        self._offset = offset if self._offset is None else min(self._offset + _CLOCK_DRIFT * step, offset)
        age = max(float(sample.age), time.perf_counter() - (self._board_t + self._offset))
        true_pose = None if self.truth is None else self.truth(tm.board_time_us)
        return RobotState(
            t=self._board_t,
            wheel_counts=self._counts.copy(),
            yaw_rate=float(tm.yaw_rate),
            age=age,
            true_pose=true_pose,
        )

    def send(self, wheel_torque: np.ndarray) -> None:
        self.link.send_wheel_command(float(wheel_torque[0]), float(wheel_torque[1]))

    def wait_for_telemetry(self, url: str, timeout: float = 2.0) -> None:
        """Commands zero until the board's first telemetry arrives; RuntimeError after ``timeout`` s."""
        deadline = time.monotonic() + timeout
        while self.link.latest_telemetry() is None and time.monotonic() < deadline:
            self.link.send_wheel_command(0.0, 0.0)
            time.sleep(0.005)
        if self.link.latest_telemetry() is None:
            raise RuntimeError(f"serial: no telemetry from {url} within {timeout:g} s")

    def odometry(
        self, calibration: float, start: Sequence[float], offset: float, nominal_dt: float
    ) -> Tuple[OdometrySource, Optional[float]]:
        """The loop's state source: this robot through :class:`OdometrySource` from the map pose ``start`` of C,
        the gyro's bias first measured at rest for ``calibration`` s (0: none, returned as None), the tyre's
        sideways creep taken in with the robot's ``creep_speed`` (m/s; 0: none). A Ctrl-C meanwhile latches the
        board's emergency stop, as the loop's would, and propagates."""
        bias = None
        if calibration:
            try:
                bias, _ = self.yaw_rate_at_rest(calibration)
            except KeyboardInterrupt:
                self.link.emergency_stop()
                raise
        odometry = Odometry(OdometryConfig(offset=offset, creep_speed=self.creep_speed), start, bias or 0.0)
        return OdometrySource(self, odometry, nominal_dt), bias

    def link_counters(self) -> dict:
        """The link's counters as a plain dict (summary.json's ``link``)."""
        return dict(vars(self.link.stats()))

    def yaw_rate_at_rest(self, duration: float, period: float = 0.002) -> Tuple[float, int]:
        """Holds the robot still (a zero command every ``period``, which also feeds the board's watchdog) for
        ``duration`` s and returns the mean IMU yaw rate over that time's telemetry frames, and their count: the
        gyro's bias, which the odometry then starts from instead of learning it on the move. Raises
        ``RuntimeError`` when the wheels turned meanwhile (the robot was pushed: the mean would hold the turn)."""
        rates: list = []
        first = last = None
        seen_us = None
        deadline = time.monotonic() + duration
        while time.monotonic() < deadline:
            self.link.send_wheel_command(0.0, 0.0)
            sample = self.link.latest_telemetry()
            if sample is not None and sample.telemetry.board_time_us != seen_us:
                tm = sample.telemetry
                seen_us = tm.board_time_us
                counts = (tm.encoder_right, tm.encoder_left)
                first = counts if first is None else first
                last = counts
                if math.isfinite(tm.yaw_rate):
                    rates.append(float(tm.yaw_rate))
            time.sleep(period)
        if not rates:
            raise RuntimeError(f"serial: no IMU yaw rate in {duration:g} s at rest")
        moved = max(abs(self._delta(int(b), int(a))) for a, b in zip(first, last))
        if moved > _REST_TICKS:
            raise RuntimeError(
                f"gyro calibration: the wheels turned {moved} encoder ticks while the robot should stand still; "
                "keep it still for the first second"
            )
        return float(np.mean(rates)), len(rates)


#: how fast the board's crystal may run against ours (100 ppm), for following its clock
_CLOCK_DRIFT = 1e-4

#: encoder ticks a wheel may move while the robot stands for the gyro's calibration (a tick is 31 µm of rim)
_REST_TICKS = 2


def _board_modulo() -> int:
    from afdsc.link import protocol

    return protocol.BOARD_TIME_MODULO


#: The ``--serial`` values that start an emulated board for the run: the Python emulator ("emulator") or the
#: board's own firmware under QEMU ("qemu"). Any other value is a pyserial URL of a real board.
EMULATED_BOARDS = ("emulator", "qemu")


def emulated_board(
    url: str,
    mass: float,
    start: Sequence[float],
    seed: int,
    realtime_priority: Optional[int],
    contract: str = ROOM_EXPERIMENT_CONTRACT,
):
    """The emulated board that ``url`` names, not yet started (``start().url`` is its pty), with the room's
    robot carrying ``mass`` at ``start``; None for a real board's URL. Both give the plant's true pose
    (``truth``, ``true_pose``) for the collision check and the metrics. The Python emulator's plant runs
    ``contract``; the firmware's own plant under QEMU is v2's robot on its floor, in C."""
    if url == "emulator":
        from afdsc.link.emulator.process import EmulatorProcess, room_plant_factory

        return EmulatorProcess(room_plant_factory(mass, start, seed, contract), realtime_priority=realtime_priority)
    if url == "qemu":
        from afdsc.link.emulator.qemu import QemuBoard

        return QemuBoard(mass, start, seed, realtime_priority=realtime_priority)
    return None


def serial_pose_source(url: str) -> str:
    """What a serial run's record says its poses came from."""
    if url == "emulator":
        return "odometry (encoders + IMU) for control; emulator's true pose for metrics"
    if url == "qemu":
        return "odometry (encoders + IMU) for control; the firmware's plant's true pose (QEMU, bench) for metrics"
    return "odometry (encoders + IMU): no true pose behind a real board"


__all__ = ["EMULATED_BOARDS", "SerialRobot", "SimulatedRobot", "emulated_board", "serial_pose_source"]
