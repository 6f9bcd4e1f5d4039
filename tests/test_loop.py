"""The fixed-rate loop's deadline accounting (on a fake clock), its modes, and odometry fusion."""

from __future__ import annotations

import math

import numpy as np
import pytest

from afdsc.experiment.loop import DeadlineStats, FixedRateLoop, LoopConfig, RobotState
from afdsc.experiment.odometry import Odometry, OdometryConfig, OdometrySource, predict_pose


class FakeClock:
    """Time advances only when slept, when work is done, and by 1 µs per reading (so spinning ends)."""

    def __init__(self):
        self.now = 100.0

    def clock(self):
        self.now += 1e-6
        return self.now

    def sleep(self, seconds):
        self.now += max(0.0, seconds)


class Recorder:
    def __init__(self):
        self.sent = []

    def read(self):
        return RobotState(t=0.0, pose=np.zeros(3), velocity=np.zeros(2))

    def send(self, torque):
        self.sent.append(np.array(torque))


def test_simulated_time_runs_ticks_at_k_ts_and_ends_with_a_zero_command():
    io = Recorder()
    times = []

    def policy(tick, t, state):
        times.append(t)
        return None if tick == 50 else np.array([1.0, 2.0])

    stats = FixedRateLoop(io, io, policy, LoopConfig(rate_hz=100.0)).run()
    assert stats.ticks == 50
    assert times == pytest.approx([k * 0.01 for k in range(51)])
    assert len(io.sent) == 51 and np.array_equal(io.sent[-1], [0.0, 0.0])
    assert np.array_equal(io.sent[0], [1.0, 2.0])


def test_simulated_time_counts_ticks_whose_compute_exceeds_the_period():
    fake = FakeClock()
    io = Recorder()
    compute = {3: 0.0015, 7: 0.004}  # s; everything else takes 0.1 ms

    def policy(tick, t, state):
        fake.now += compute.get(tick, 1e-4)
        return np.zeros(2)

    stats = FixedRateLoop(io, io, policy, LoopConfig(max_ticks=10), clock=fake.clock, sleep=fake.sleep).run()
    assert stats.ticks == 10 and stats.misses == 2
    assert stats.worst_lateness_s == pytest.approx(0.003, abs=1e-5)
    assert stats.skipped_periods == 0  # simulated time never drops a period


def test_real_time_accounts_misses_lateness_and_skipped_releases():
    fake = FakeClock()
    io = Recorder()
    releases = []
    compute = {5: 0.0035}  # tick 5 overruns its 1 ms by 2.5 ms: releases 6, 7 and 8 are gone

    def policy(tick, t, state):
        releases.append(t)
        fake.now += compute.get(tick, 2e-4)
        return np.zeros(2)

    loop = FixedRateLoop(io, io, policy, LoopConfig(realtime=True, max_ticks=12), clock=fake.clock, sleep=fake.sleep)
    stats = loop.run()
    assert stats.ticks == 12 and stats.misses == 1
    assert stats.worst_lateness_s == pytest.approx(0.0025, abs=2e-5)
    assert stats.skipped_periods == 3
    # ticks run at their releases: 0..5 ms, then 9 ms onwards
    expected = [k * 1e-3 for k in range(6)] + [k * 1e-3 for k in range(9, 15)]
    assert releases == pytest.approx(expected, abs=2e-5)
    assert stats.wall_s == pytest.approx(0.0142, abs=1e-4)


def test_real_time_on_the_real_clock_never_runs_ahead_of_the_schedule():
    io = Recorder()
    stats = FixedRateLoop(io, io, lambda k, t, s: np.zeros(2), LoopConfig(realtime=True, max_ticks=100)).run()
    assert stats.ticks == 100
    assert stats.wall_s >= 0.099  # 100 releases 1 ms apart cannot end sooner
    assert stats.as_dict()["rate_hz"] == 1000.0


def test_zero_command_is_sent_even_when_interrupted():
    io = Recorder()

    def policy(tick, t, state):
        if tick == 3:
            raise KeyboardInterrupt
        return np.array([5.0, 5.0])

    with pytest.raises(KeyboardInterrupt):
        FixedRateLoop(io, io, policy).run()
    assert np.array_equal(io.sent[-1], [0.0, 0.0])


def test_stats_merge_adds_counts_and_keeps_the_worst():
    a, b = DeadlineStats(1e-3, False), DeadlineStats(1e-3, False)
    a.record(0, 2e-3, 1e-3)
    b.record(0, 5e-4, -5e-4)
    b.record(1, 4e-3, 3e-3)
    merged = a.merge(b)
    assert (merged.ticks, merged.misses) == (3, 2) and merged.worst_lateness_s == pytest.approx(3e-3)


def test_bad_loop_configuration_names_the_field():
    with pytest.raises(ValueError, match="rate_hz"):
        LoopConfig(rate_hz=0.0)
    with pytest.raises(ValueError, match="max_ticks"):
        LoopConfig(max_ticks=0)


# --- odometry --------------------------------------------------------------------------------------


def counts_of(phi, ticks=12000):
    return np.floor(np.asarray(phi) * ticks / (2 * math.pi))


def drive(odometry, v, omega, seconds, dt=1e-3, gyro_bias=0.0, gyro_noise=0.0, seed=0):
    """Exact unicycle of the axle midpoint; the odometry sees quantised counts and a biased noisy gyro."""
    cfg = odometry.config
    rng = np.random.default_rng(seed)
    phi = np.zeros(2)
    x = y = theta = 0.0
    odometry.update(counts_of(phi), omega + gyro_bias, dt)
    for _ in range(int(round(seconds / dt))):
        phi += dt * np.array([(v + omega * cfg.half_track), (v - omega * cfg.half_track)]) / cfg.wheel_radius
        x += v * dt * math.cos(theta + omega * dt / 2)
        y += v * dt * math.sin(theta + omega * dt / 2)
        theta += omega * dt
        odometry.update(counts_of(phi), omega + gyro_bias + gyro_noise * rng.standard_normal(), dt)
    a = cfg.offset
    return np.array([x + a * math.cos(theta), y + a * math.sin(theta), theta])


def test_odometry_straight_line_is_exact_to_the_encoder_resolution():
    odometry = Odometry(OdometryConfig(), pose=(0.05, 0.0, 0.0))  # C of a robot at the origin facing +x
    truth = drive(odometry, v=0.5, omega=0.0, seconds=4.0)
    assert np.abs(odometry.pose - truth)[:2].max() < 1e-3
    assert odometry.velocity[0] == pytest.approx(0.5, abs=0.04)  # one tick per ms is 3 cm/s


def test_odometry_on_an_arc_follows_the_heading_despite_gyro_bias_and_noise():
    config = OdometryConfig(bias_time_constant=2.0)
    odometry = Odometry(config, pose=(0.05, 0.0, 0.0))
    truth = drive(odometry, v=0.4, omega=0.5, seconds=10.0, gyro_bias=0.02, gyro_noise=0.01)
    # while the bias estimate converges the heading takes a fixed offset of about g·b·τ = 0.036 rad, not a drift
    error = math.atan2(math.sin(odometry.pose[2] - truth[2]), math.cos(odometry.pose[2] - truth[2]))
    assert abs(error) < 0.05
    assert np.hypot(*(odometry.pose[:2] - truth[:2])) < 0.05
    assert odometry.bias == pytest.approx(0.02, abs=0.005)


def test_odometry_source_fills_pose_and_velocity_from_counts():
    class Counts:
        def __init__(self):
            self.t, self.phi = 0.0, np.zeros(2)

        def read(self):
            self.t += 1e-3
            self.phi += 1e-3 * 0.5 / 0.06
            return RobotState(t=self.t, wheel_counts=counts_of(self.phi), yaw_rate=0.0)

    source = OdometrySource(Counts(), Odometry(pose=(0.05, 0.0, 0.0)), nominal_dt=1e-3)
    for _ in range(1000):
        state = source.read()
    assert state.pose[0] == pytest.approx(0.55, abs=2e-3) and state.velocity is not None


def test_odometry_started_from_the_gyro_bias_at_rest_keeps_no_heading_offset():
    # the same arc and gyro as above: learnt on the move the bias leaves ~g·b·τ = 36 mrad; given at the start,
    # only the noise's
    learnt = Odometry(OdometryConfig(bias_time_constant=2.0), pose=(0.05, 0.0, 0.0))
    given = Odometry(OdometryConfig(bias_time_constant=2.0), pose=(0.05, 0.0, 0.0), gyro_bias=0.02)
    errors = []
    for odometry in (learnt, given):
        truth = drive(odometry, v=0.4, omega=0.5, seconds=10.0, gyro_bias=0.02, gyro_noise=0.01)
        errors.append(abs(math.atan2(math.sin(odometry.pose[2] - truth[2]), math.cos(odometry.pose[2] - truth[2]))))
    assert errors[0] > 0.02 and errors[1] < 0.005, errors
    with pytest.raises(ValueError, match="^gyro_bias: "):
        Odometry(gyro_bias=float("nan"))


def test_odometry_takes_in_the_sideways_creep_of_v3_tyre_in_a_turn():
    # contract v3's plant (a friction circle per driven wheel, creep band 5 mm/s) in a steady left turn at
    # 0.49 m/s and 0.92 rad/s, driven by a smooth speed loop on its true state: its axle creeps outward at
    # ε v ω / (μ · 0.8 · g) ≈ 0.36 mm/s, which the encoders never count
    from afdsc.contract import V3_CREEP_SPEED
    from afdsc.sim.plant import Plant, PlantConfig, for_contract

    plant = Plant(for_contract(PlantConfig(), "v3"), np.array([[0.05, 0.0, 0.0]]))
    plain = Odometry(OdometryConfig(), pose=(0.05, 0.0, 0.0))
    creeping = Odometry(OdometryConfig(creep_speed=V3_CREEP_SPEED), pose=(0.05, 0.0, 0.0))
    dt, ticks = 1e-3, OdometryConfig().encoder_ticks
    for k in range(4000):
        t = k * dt
        s = plant.core.states[0]
        push = 3.0 * (min(0.5, 0.5 * t) - s[3]) + (0.015 if t < 1.0 else 0.0)
        turn = 1.0 * ((1.0 if t > 1.0 else 0.0) - s[5])
        plant.step(np.array([[push + turn, push - turn]]), dt)
        s = plant.core.states[0]
        counts = np.floor(s[6:8] / (2 * math.pi) * ticks)
        for odometry in (plain, creeping):
            odometry.update(counts, float(s[5]), dt)
    s, truth = plant.core.states[0], plant.core.poses[0]
    expected = V3_CREEP_SPEED * s[3] * s[5] / (0.8 * 0.8 * 9.81)
    assert s[4] == pytest.approx(-expected, rel=0.05)  # the plant's own sideways speed, outward
    errors = [float(np.hypot(*(o.pose[:2] - truth[:2]))) for o in (plain, creeping)]
    # 3 s of turning: the plain odometry is about 1 mm off, the creep's share of it (≈ 1 mm) taken out
    assert errors[1] < 0.5 * errors[0], errors
    with pytest.raises(ValueError, match="^creep_speed: "):
        OdometryConfig(creep_speed=-1.0)


def test_predict_pose_follows_the_unicycle_arc_of_point_c():
    offset, v, omega, dt = 0.05, 0.5, 1.0, 0.01
    start = np.array([1.0 + offset, 2.0, 0.0])  # C of a robot at (1, 2) facing +x
    # the exact arc of the axle midpoint: radius v/ω about (1, 2 + v/ω)
    radius, turn = v / omega, omega * dt
    mid = np.array([1.0 + radius * math.sin(turn), 2.0 + radius * (1 - math.cos(turn))])
    exact = np.array([mid[0] + offset * math.cos(turn), mid[1] + offset * math.sin(turn), turn])
    # the step of v·dt along the mid-period heading is the arc's chord to v·dt·(ω dt)²/24 (2e-8 m here)
    assert np.abs(predict_pose(start, (v, omega), dt, offset) - exact).max() < 5e-8
    assert np.array_equal(predict_pose(start, (v, omega), 0.0, offset), start)


def test_the_loop_hands_the_policy_the_time_a_late_tick_ran():
    clock = FakeClock()
    times = []

    def policy(tick, t, state):
        times.append(t)
        if tick == 1:
            clock.now += 0.0035  # this tick's work overruns by 2.5 periods
        return None if tick == 3 else np.zeros(2)

    io = Recorder()
    FixedRateLoop(io, io, policy, LoopConfig(realtime=True, spin_s=0.0), clock=clock.clock, sleep=clock.sleep).run()
    assert times[:2] == pytest.approx([0.0, 0.001], abs=1e-5)
    # tick 2 is released at the first period after the overrun ended (4.5 ms): releases 2, 3 and 4 were skipped
    assert times[2] == pytest.approx(0.005, abs=1e-5)


def test_the_policys_time_is_the_reads_so_a_states_age_counts_from_it():
    # a reader held back 2 ms between the tick's wake-up and the read (the scheduler, the link's lock): the state's
    # age is counted to the read, so t must be the read's too, or the measurement would be dated 2 ms early
    clock = FakeClock()
    times = []

    class SlowSecondRead(Recorder):
        reads = 0

        def read(self):
            self.reads += 1
            if self.reads == 2:
                clock.now += 0.002
            return super().read()

    def policy(tick, t, state):
        times.append(t)
        return None if tick == 2 else np.zeros(2)

    io = SlowSecondRead()
    FixedRateLoop(io, io, policy, LoopConfig(realtime=True, spin_s=0.0), clock=clock.clock, sleep=clock.sleep).run()
    assert times[1] == pytest.approx(0.003, abs=1e-5)


def test_the_control_feed_brings_a_measurement_to_its_ticks_instant():
    from afdsc.experiment.control import ControlFeed

    offset, v, omega = 0.05, 0.5, 1.0
    start = np.array([1.0, 2.0, 0.3])
    feed = ControlFeed(offset, 0.001)
    # taken 2 ms before the read, read 0.5 ms after the tick's instant: the pose of 1.5 ms later
    pose, periods = feed(10, RobotState(t=0.0, pose=start, velocity=np.array([v, omega]), age=0.002), lead=0.0005)
    assert np.allclose(pose, predict_pose(start, (v, omega), 0.0015, offset), atol=1e-12) and periods == 1
    # read as fresh 0.4 ms after the tick's instant: 0.4 ms back; three ticks later: three periods
    pose, periods = feed(13, RobotState(t=0.003, pose=start, velocity=np.array([v, omega]), age=0.0), lead=0.0004)
    assert np.allclose(pose, predict_pose(start, (v, omega), -0.0004, offset), atol=1e-12) and periods == 3
    assert np.isclose(pose[2], start[2] - 0.0004 * omega)


def test_the_control_feed_ticks_each_step_in_the_period_it_was_read_in():
    # a real-time loop reads at or after its release: a read late in its period (2.6 ms) and the next period's
    # on time (3 ms, which 3 × 1e-3 falls a rounding error short of) are ticks 2 and 3; by the nearest tick both
    # were 3, and the controller, which counts at least one period a step, dead-reckoned a period the reference
    # did not go (a v·Ts, ω·Ts jump of the tracking error: the serial room's torque spikes)
    from afdsc.experiment.control import ControlFeed

    feed = ControlFeed(0.05, 0.001)
    reads = [0.0, 0.0010, 0.0026, 3 * 1e-3, 0.0069, 0.0070, 0.0123, 0.01249, 0.0130]
    ticks, periods = [], []
    for t in reads:
        tick = feed.tick(t)
        ticks.append(tick)
        state = RobotState(t=t, pose=np.zeros(3), velocity=np.zeros(2))  # each read a new measurement
        periods.append(feed(tick, state, lead=t - tick * 0.001)[1])
    # two reads in one period (no loop does that) still make two ticks
    assert ticks == [0, 1, 2, 3, 6, 7, 12, 13, 14]
    assert periods == [1, 1, 1, 1, 3, 1, 5, 1, 1]
    assert sum(periods) == ticks[-1] - ticks[0] + 1


def test_the_control_feed_holds_nothing_new_for_the_last_steps_measurement_again():
    # the board's next frame not in yet: the same measurement again (its time unchanged) is not fed to the
    # controller, whose next step, on a new one, counts the periods since the last it was fed
    from afdsc.experiment.control import ControlFeed

    feed = ControlFeed(0.05, 0.001)
    moving = dict(pose=np.zeros(3), velocity=np.array([0.5, 0.0]))
    assert feed(100, RobotState(t=0.5, **moving)) is not None
    for tick, age in ((101, 0.001), (102, 0.002)):
        assert feed(tick, RobotState(t=0.5, age=age, **moving)) is None
    assert feed(103, RobotState(t=0.503, **moving))[1] == 3
