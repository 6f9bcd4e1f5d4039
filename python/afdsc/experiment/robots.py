"""The two robots behind the loop's state source and actuator sink: the simulator's true robot and a
board over the serial link.
"""

from __future__ import annotations

from typing import Callable, Optional, Sequence, Tuple

import numpy as np

from afdsc.contract import ROOM_EXPERIMENT_CONTRACT
from afdsc.experiment.loop import RobotState


class SimulatedRobot:
    """The TRUE robot of the simulator behind the loop's source/sink: reads the pose of C with the
    contract's noise and [v, ω] from 12000-tick encoders (the wheels' own angles); ``send`` hands the command
    to the plant for one period. Under ``contract`` v2 (the room experiment's,
    :data:`afdsc.contract.ROOM_EXPERIMENT_CONTRACT`) the robot drives on the friction-limited floor and its
    drive applies each command one period later through the 2 ms lag."""

    def __init__(
        self,
        mass: float,
        pose: Sequence[float],
        seed: int,
        ts: float,
        pose_noise: Tuple[float, float] = (0.5e-3, 0.5e-3),
        contract: str = ROOM_EXPERIMENT_CONTRACT,
    ):
        from afdsc.sim.plant import PHI_L, PHI_R, Plant, contract_plant
        from afdsc.sim.sensors import SensorConfig, Sensors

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
        self.sensors.start_encoders(self.plant.states[:, self._wheels])
        self.ts = ts
        self._noise = np.zeros((0, 3))
        self._time = 0.0

    def read(self) -> RobotState:
        if not len(self._noise):
            self._noise = self.sensors.pose_noise(5000)[:, 0, :]
        noise, self._noise = self._noise[0], self._noise[1:]
        true_pose = self.plant.poses[0].copy()
        velocity = self.sensors.body_velocity(self.plant.states[:, self._wheels], self.ts)[0]
        return RobotState(t=self._time, pose=true_pose + noise, velocity=velocity, true_pose=true_pose)

    def send(self, wheel_torque: np.ndarray) -> None:
        self.plant.step(np.asarray(wheel_torque, float).reshape(1, 2), self.ts)
        self._time += self.ts

    @property
    def true_pose(self) -> np.ndarray:
        return self.plant.poses[0].copy()


class SerialRobot:
    """The robot behind a :class:`afdsc.link.robot_io.RobotLink`: encoders and IMU in (no pose: the loop
    wraps this in :class:`afdsc.experiment.odometry.OdometrySource`), wheel torques out. ``truth()``, when given, returns
    the emulated plant's true pose of C (metrics, lidar and collision checks, never control), else None."""

    def __init__(self, link, truth: Optional[Callable[[], Optional[np.ndarray]]] = None):
        from afdsc.link import protocol

        self.link = link
        self.truth = truth
        self._delta = protocol.encoder_delta
        self._counts = None
        self._raw = None
        self._t0: Optional[float] = None
        self._board_t = 0.0
        self._last_board_us: Optional[int] = None
        self._epoch = 0

    def read(self) -> RobotState:
        sample = self.link.latest_telemetry()
        if sample is None:
            raise RuntimeError("serial: no telemetry from the board")
        tm = sample.telemetry
        raw = np.array([tm.encoder_right, tm.encoder_left], dtype=np.int64)
        if sample.board_epoch != self._epoch:  # the board reset: its counters and clock restarted from zero,
            self._epoch = sample.board_epoch  # so re-base both (the motion during the reset itself is lost)
            self._raw = self._last_board_us = None
        if self._counts is None:
            self._counts = np.zeros(2)
        elif self._raw is not None:  # unwrap the board's int32 counters
            self._counts = self._counts + np.array([self._delta(int(raw[i]), int(self._raw[i])) for i in range(2)])
        self._raw = raw
        if self._last_board_us is not None:
            step = (tm.board_time_us - self._last_board_us) % _board_modulo()
            self._board_t += step * 1e-6
        self._last_board_us = tm.board_time_us
        true_pose = None if self.truth is None else self.truth()
        return RobotState(
            t=self._board_t,
            wheel_counts=self._counts.copy(),
            yaw_rate=float(tm.yaw_rate),
            age=float(sample.age),
            true_pose=true_pose,
        )

    def send(self, wheel_torque: np.ndarray) -> None:
        self.link.send_wheel_command(float(wheel_torque[0]), float(wheel_torque[1]))


def _board_modulo() -> int:
    from afdsc.link import protocol

    return protocol.BOARD_TIME_MODULO
