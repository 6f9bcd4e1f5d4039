"""The serial robot behind the loop: the gyro's bias at rest, and how old a measurement is on the board's clock."""

from __future__ import annotations

import time

import numpy as np
import pytest

from afdsc.experiment.robots import SerialRobot
from afdsc.link import protocol
from afdsc.link.stats import TelemetrySample


class FakeLink:
    """Telemetry frames made on demand: the board's clock runs with ours, each frame ``transfer`` s old when it
    arrives, plus ``extra`` s for the next frame only (a reader the scheduler held back)."""

    def __init__(self, yaw_rate=0.0, counts_per_frame=(0, 0), transfer=2e-4):
        self.t0 = time.perf_counter() - 1.0  # the board booted a second ago
        self.yaw_rate, self.counts_per_frame, self.transfer = yaw_rate, counts_per_frame, transfer
        self.extra = 0.0
        self.commands = []
        self.frames = 0

    def latest_telemetry(self):
        now = time.perf_counter()
        made = now - self.transfer - self.extra  # when the board measured it, on our clock
        self.extra = 0.0
        self.frames += 1
        tm = protocol.Telemetry(
            board_time_us=int((made - self.t0) * 1e6),
            ack_seq=0,
            status=protocol.StatusFlag(0),
            encoder_right=self.frames * self.counts_per_frame[0],
            encoder_left=self.frames * self.counts_per_frame[1],
            yaw_rate=self.yaw_rate,
            acceleration=0.0,
        )
        received = made + self.transfer
        return TelemetrySample(tm, self.frames, received, now - received, 0)

    def send_wheel_command(self, right, left):
        self.commands.append((right, left))


def test_the_gyro_bias_is_the_mean_yaw_rate_at_rest_with_the_motors_held_at_zero():
    link = FakeLink(yaw_rate=0.0012)
    bias, frames = SerialRobot(link).yaw_rate_at_rest(0.05)
    assert bias == pytest.approx(0.0012) and frames > 5
    assert link.commands and all(c == (0.0, 0.0) for c in link.commands)


def test_a_robot_that_moves_during_the_gyro_calibration_is_refused():
    with pytest.raises(RuntimeError, match="^gyro calibration: the wheels turned"):
        SerialRobot(FakeLink(counts_per_frame=(3, 3))).yaw_rate_at_rest(0.05)


def test_a_frame_that_waited_behind_the_reader_is_as_old_as_the_boards_clock_says():
    link = FakeLink(transfer=2e-4)
    robot = SerialRobot(link)
    ages = []
    for _ in range(20):
        ages.append(robot.read().age)
        time.sleep(1e-3)
    link.extra = 5e-3  # measured 5 ms before the reader handed it over
    late = robot.read().age
    # the link's own age (since arrival) would say 0.2 ms; the board's clock says 5 ms more
    assert np.median(ages) < 1e-3
    assert late == pytest.approx(5.2e-3 - 2e-4, abs=1e-3)
