"""The paper's experiment (section 4.1, Table 3) end to end: plan, track, see the cartons, replan, go on.

Data flow (docs/architecture.md): the room (package data, ROS map_server YAML + PGM) → :mod:`afdsc.nav.maps`
(occupancy, then a Nav2-style inflated costmap) → A* (:func:`afdsc.plan`) → :mod:`afdsc.nav.route` (shortcut, smooth
curve, time law, point-C reference) → :class:`afdsc.experiment.loop.FixedRateLoop`, each tick: state (the simulated
plant, or the serial link through odometry) → ``Controller.step`` → wheel torques; every 100 ms a lidar scan of the
TRUE world → new obstacle cells marked in the costmap → replan when the rest of the reference is blocked; samples →
metrics and the MCAP log; at the end pictures and ``summary.json``.

How a replan goes (so the reference stays continuous and feasible, docs/spec.md section 3): when a scan shows the
reference ahead blocked, the route is planned (on the worker in real time) from the reference's own state
``replan_horizon`` ahead of that tick (position, heading, v and ω) to the goal, and spliced in there: the robot
keeps tracking the old reference up to the splice and the new one from it, with no stop and no turn in
place. Only when no route from that moving state exists (no room to turn, too fast to slow down in time),
or the old reference is blocked before the splice, does the robot brake along its path, plan from the
stop, turn in place and go. A plan that arrives after its splice tick is planned again from a later one.
Every piece is a reference unicycle, so ``q̇_d = H(q_d)·(v_r, ω_r)`` holds throughout.

What is measured per run (``summary.json``): errors of the TRUE pose of point C against the reference it was
tracking (max and RMS of |e_x|, |e_y|, |e_θ| over the whole run; the paper's Table 3 is compared with the max),
``replan_ms`` (wall time of the planning chain: A*, shortcut, curve, time law, point C's reference; the worst when
there were several; ``replan_ms_median`` the median), ``costmap_update_ms`` (median time from a scan that shows
something new to both costmaps), ``avoidance_time_s`` (first scan that shows the cartons → the robot drives on the
last replanned, collision-free reference: from the splice tick on, or after the stop and the turn in place when
there was no route on the move), ``reached_goal`` (the robot's centre within ``goal_tolerance`` of the goal when it
stops), ``collisions`` (times the robot's disc footprint entered an occupied cell of the TRUE map, checked every 10
ms)."""

from __future__ import annotations

import math
import time
from typing import Dict, List, Optional, Sequence, Tuple

import numpy as np

from afdsc.common.realtime import fifo, switch_interval
from afdsc.experiment.config import MissionConfig
from afdsc.experiment.control import ControlFeed, room_controller
from afdsc.experiment.live import tee
from afdsc.experiment.log_mcap import DeferredLog, McapLog, decimate_path
from afdsc.experiment.loop import DeadlineStats, FixedRateLoop, LoopConfig, RobotState
from afdsc.experiment.record import RunRecord, footprint_clearance, leaves_route_time
from afdsc.experiment.robots import EMULATED_BOARDS, SerialRobot, SimulatedRobot, emulated_board, serial_pose_source
from afdsc.experiment.room import RoomScenario
from afdsc.experiment.scans import PoseHistory, run_until_stopped
from afdsc.experiment.sensing import Sensing, _worker_call, costmap_as_occupancy, path_blocked, sensing_process
from afdsc.experiment.track import ReferenceTrack, braking_reference
from afdsc.nav.maps.costmap import inflate_occupancy
from afdsc.nav.route import StartState, plan_route, point_c_reference
from afdsc.references import wrap_angle


class MissionRun:
    """One run: the policy of the fixed-rate loop (controller + lidar + costmap + replanning), and its record."""

    def __init__(
        self,
        config: MissionConfig,
        room: RoomScenario,
        controller,
        log: Optional[McapLog] = None,
        log_t0: float = 0.0,
        progress=None,
    ):
        self.config, self.room, self.controller = config, room, controller
        self.log, self.log_t0, self.progress = log, log_t0, progress
        self.offset = float(controller.robot.offset)
        self.limits = config.limits(self.offset)
        frame = room.known.frame
        self.frame = frame
        self.sensing = Sensing(config, room, self.limits)
        self.marked = np.zeros(room.known.shape, bool)
        self.costmap = inflate_occupancy(room.known, config.inflation())
        self.seen_costmap = self.costmap
        self.track = ReferenceTrack(config.ts)
        self.lidar_every = max(1, int(round(config.lidar.period / config.ts)))
        self.replan_ms: List[float] = []
        self.update_ms: List[float] = []
        self.fold_ms: List[float] = []
        #: how each replan joined the reference: "splice" (on the move) or "stop" (brake, turn in place)
        self.replan_kinds: List[str] = []
        self.late_replans = 0
        # (splice tick, x, y of the reference it replaced from there): when the new route leaves the old one
        self._old_routes: List[Tuple[int, np.ndarray, np.ndarray]] = []
        self.first_sight_t: Optional[float] = None
        self.back_on_route_tick: Optional[int] = None
        self.first_route_tick: Optional[int] = None
        self.blocked_t: List[float] = []
        self.replanned: List[np.ndarray] = []
        self._pending_route_tick: Optional[int] = None
        self._plan_future, self._plan_kind, self._splice_tick = None, "splice", 0
        self._sense_future = None
        self._next_log_tick = self._next_scan_tick = self._next_progress_tick = 0
        # real-time runs: an executor for sensing and planning; a process pool that was given this run's
        # ``sensing`` (see sensing_process) when worker_is_process, else threads sharing it
        self.worker, self.worker_is_process = None, False
        self.end_tick: Optional[int] = None
        self.samples: Dict[str, List] = {k: [] for k in ("t", "true", "measured", "ref", "torque")}
        # a device's scans instead of the simulated lidar (experiment.scans.LidarSource), placed with the
        # history of the pose estimate; and a check each tick that the devices are alive (DeviceGuard)
        self.scan_source = self.guard = None
        self.history: Optional[PoseHistory] = None
        self._last_scan_stamp = -math.inf
        self.feed, self.torque = ControlFeed(self.offset, config.ts), np.zeros(2)

    # -- planning ----------------------------------------------------------------------------------
    def centre_of(self, pose_c: Sequence[float]) -> Tuple[float, float]:
        return (pose_c[0] - self.offset * math.cos(pose_c[2]), pose_c[1] - self.offset * math.sin(pose_c[2]))

    def initial_plan(self) -> None:
        """The route from the start pose at rest (a turn in place to the route's heading first, if needed)."""
        start = self.room.start
        centre = self.centre_of(start)
        route = plan_route(
            self.costmap,
            StartState(centre[0], centre[1], start[2]),
            self.room.goal,
            self.limits,
            name="plan",
            cost_multiplier=self.config.cost_multiplier,
        )
        reference = route.reference
        self.track.append(
            "start", point_c_reference([0.0], [centre[0]], [centre[1]], [start[2]], [0.0], [0.0], self.offset)
        )
        self.track.append("plan", reference)
        self.planned = np.column_stack([reference.x, reference.y])
        if self.log is not None:
            self.log.path(
                self.log_t0, decimate_path(np.column_stack([reference.x, reference.y, reference.theta])), "/plan"
            )

    # -- work off the control thread -----------------------------------------------------------------
    # Sensing (ray casting, costmap inflation) and planning take milliseconds: in real time they run on a
    # worker (a process by default: see Sensing) so the 1 kHz loop keeps its deadlines; in simulated time
    # they run inline, so a run is reproducible tick for tick. The control thread alone changes the track,
    # the costmap it plans on and the log.

    def _submit(self, method: str, *args):
        if self.worker is None:
            return _Done(getattr(self.sensing, method)(*args))
        if self.worker_is_process:
            return self.worker.submit(_worker_call, method, *args)
        return self.worker.submit(getattr(self.sensing, method), *args)

    def _apply_sensing(self, tick: int, result: dict) -> None:
        scan, t = result["scan"], result["t"]
        if self.log is not None:
            if scan.point_angles is not None:  # a device's irregular sweep, in sensor_msgs/LaserScan's layout
                scan = scan.resampled()
            self.log.laser_scan(
                self.log_t0 + t,
                scan.ranges,
                scan.angle_min,
                scan.angle_increment,
                scan.range_min,
                scan.range_max,
                scan.scan_time,
            )
            self.log.transform(self.log_t0 + t, scan.sensor_pose, "laser")
        if result.get("fold_ms") is not None:
            self.fold_ms.append(result["fold_ms"])
        if result["costmap"] is None:
            return
        if self.first_sight_t is None:
            self.first_sight_t = t
        self.costmap, self.marked = result["costmap"], result["marked"]
        self.seen_costmap = result["seen_costmap"]
        self.update_ms.append(result["update_ms"])
        if self.log is not None:
            self.log.occupancy_grid(
                self.log_t0 + t,
                costmap_as_occupancy(self.costmap.costs),
                self.frame.resolution,
                self.frame.origin,
                topic="/costmap",
            )
        if result["blocked"] and self._plan_future is None:
            self.blocked_t.append(tick * self.config.ts)
            self._start_replan(tick)

    def _start_replan(self, tick: int) -> None:
        """Plan (on the worker) from the reference's state ``replan_horizon`` ahead, to be spliced in there;
        brake first when the reference is blocked before that."""
        last = len(self.track) - 1
        horizon = max(1, int(round(self.config.replan_horizon / self.config.ts)))
        splice = min(tick + horizon, last)
        a = self.track.arrays
        soon = slice(min(tick, last), splice + 1)
        x, y, theta, v, omega = self.track.state(splice)
        if v <= 1e-6 or path_blocked(self.seen_costmap, a["x"][soon], a["y"][soon]):
            self._brake(tick)
            return
        self._plan_kind, self._splice_tick = "splice", splice
        self._plan_future = self._submit("plan", StartState(x, y, theta, v, omega))

    def _brake(self, tick: int) -> None:
        """No route on the move: brake along the current path from this tick, plan from where the robot stops."""
        tick = min(tick, len(self.track) - 1)
        brake = braking_reference(self.track, tick, self.config.max_acceleration, self.offset)
        self.track.cut(tick)
        self.track.append("brake", brake)
        x, y, theta, _, _ = self.track.state(len(self.track) - 1)
        self._plan_kind, self._splice_tick = "stop", len(self.track) - 1
        self._plan_future = self._submit("plan", StartState(x, y, theta))

    def _finish_replan(self, tick: int) -> None:
        result = self._plan_future.result()
        self._plan_future = None
        self.replan_ms.append(result["plan_ms"])
        reference = result["reference"]
        if self._plan_kind == "splice" and (reference is None or tick > self._splice_tick):
            if reference is not None:
                self.late_replans += 1  # the robot is past the splice: plan again from a later one
                self._start_replan(tick)
            else:
                self._brake(tick)
            return
        if reference is None:
            return  # not even from a stop: the robot stays where the brake left it
        if self._plan_kind == "stop" and tick > self._splice_tick:
            self.track.hold(tick)  # at rest since the stop: the new piece starts now, not in the past
            self._splice_tick = tick
        a = self.track.arrays
        self._old_routes.append(
            (self._splice_tick, a["x"][self._splice_tick :: 10].copy(), a["y"][self._splice_tick :: 10].copy())
        )
        self.track.cut(self._splice_tick)
        self.track.append("replan", reference)
        self.replan_kinds.append(self._plan_kind)
        # the robot drives on the new route from here
        self._pending_route_tick = self._splice_tick + int(result["motion_start"])
        self.replanned.append(np.column_stack([reference.x, reference.y]))
        if self.log is not None:
            self.log.path(
                self.log_t0 + self.blocked_t[-1],
                decimate_path(np.column_stack([reference.x, reference.y, reference.theta])),
                "/replan",
            )

    def _reference_between_ticks(self, k: float) -> np.ndarray:
        """The reference pose at the fractional tick ``k`` (a measurement's instant falls between two ticks; at
        1 rad/s the nearest tick alone is up to half a milliradian off), linear between its neighbours."""
        k = min(max(k, 0.0), float(len(self.track) - 1))
        below = int(math.floor(k))
        before = self.track.at(below)[0]
        if k == below:
            return before.copy()
        after = self.track.at(below + 1)[0]
        step = after - before
        step[2] = wrap_angle(step[2])
        return before + (k - below) * step

    # -- the loop's policy ---------------------------------------------------------------------------
    def __call__(self, loop_tick: int, t: float, state: RobotState) -> Optional[np.ndarray]:
        # index the reference by time, not by the loop's count: a real-time loop skips late periods (the period
        # the read fell in, past the previous step's, so the controller's periods are the reference's ticks)
        tick = self.feed.tick(t)
        if self.guard is not None:
            self.guard()
        if self._plan_future is not None and self._plan_future.done():
            self._finish_replan(tick)
        if self._sense_future is not None and self._sense_future.done():
            result, self._sense_future = self._sense_future.result(), None
            self._apply_sensing(tick, result)
            if self._plan_future is not None and self._plan_future.done():
                self._finish_replan(tick)
        if self.end_tick is None and self._plan_future is None and t >= self.track.end_time + self.config.settle_time:
            self.end_tick = tick
        if self.end_tick is not None or t > self.track.end_time + self.config.timeout_margin:
            return None
        q_d, qd_dot, qd_ddot = self.track.at(tick)
        fed = self.feed(tick, state, lead=t - tick * self.config.ts)  # None: the last step's measurement again,
        if fed is not None:  # and the command holds (the controller's next step dead-reckons these periods)
            imu = dict(yaw_rate=state.yaw_rate, accel=state.accel) if self.config.contract == "v3" else {}  # v3's IMU
            self.torque = self.controller.step(fed[0], state.velocity, q_d, qd_dot, qd_ddot, periods=fed[1], **imu)
        torque, truth, s = self.torque, state.true_pose if state.true_pose is not None else state.pose, self.samples
        s["t"].append(t)
        s["true"].append(np.array(truth, float))
        s["measured"].append(np.array(state.pose, float))
        # the truth and the estimate hold when the measurement was taken: the reference of that instant
        measured = (t - state.age) / self.config.ts
        s["ref"].append(q_d.copy() if abs(measured - tick) < 1e-6 else self._reference_between_ticks(measured))
        s["torque"].append(np.array(torque, float))
        if self.history is not None:  # the estimate holds at the telemetry's arrival, ``age`` ago
            self.history.record(time.perf_counter() - state.age, state.pose)
        if self._pending_route_tick is not None and tick >= self._pending_route_tick:
            self.back_on_route_tick = self._pending_route_tick
            if self.first_route_tick is None:
                self.first_route_tick = self._pending_route_tick
            self._pending_route_tick = None
        if self.log is not None and tick >= self._next_log_tick:
            self._next_log_tick = tick - tick % self.config.log_every + self.config.log_every
            lt = self.log_t0 + t
            self.log.odometry(lt, state.pose, state.velocity)
            self.log.pose(lt, truth, "/true_pose")
            self.log.pose(lt, q_d, "/reference")
            self.log.wheel_torque(lt, torque)
        if self.scan_source is not None:
            if self._sense_future is None:
                self._sense_device_scan(tick, t)
        elif tick >= self._next_scan_tick and self._sense_future is None:
            self._next_scan_tick = tick - tick % self.lidar_every + self.lidar_every
            # the lidar sits on the robot: it sees from the true pose (a real scanner does); over a link
            # with no simulator behind it, from the odometry estimate
            a = self.track.arrays
            ahead = slice(min(tick, len(self.track) - 1), None, 5)
            self._sense_future = self._submit("sense", t, np.asarray(truth, float), a["x"][ahead], a["y"][ahead])
            if self.worker is None:
                result, self._sense_future = self._sense_future.result(), None
                self._apply_sensing(tick, result)
                while self._plan_future is not None:  # inline: a fallback brake plans once more
                    self._finish_replan(tick)
        if self.progress is not None and tick >= self._next_progress_tick:  # by the run's clock, a late loop too
            self._next_progress_tick = tick - tick % 500 + 500
            self.progress(t, self.track.end_time + self.config.settle_time)
        return torque

    def _sense_device_scan(self, tick: int, t: float) -> None:
        """Hand the device's newest revolution (if not handed yet) and the pose history to the worker."""
        scan = self.scan_source.latest()
        if scan is None or scan.stamp <= self._last_scan_stamp:
            return
        self._last_scan_stamp = scan.stamp
        history_t, history_pose = self.history.arrays()
        a = self.track.arrays
        ahead = slice(min(tick, len(self.track) - 1), None, 5)
        scan_t = t - (time.perf_counter() - scan.stamp)  # the scan's last point on the run's clock
        self._sense_future = self._submit(
            "sense_scan", scan_t, scan, history_t, history_pose, a["x"][ahead], a["y"][ahead]
        )

    def record(
        self, loop_stats: DeadlineStats, pose_source: str, link: Optional[dict] = None, scheduling: Optional[str] = None
    ) -> RunRecord:
        ticks = min(map(len, self.samples.values()))  # a stop between a tick's appends leaves that tick half-written
        s = {name: values[:ticks] for name, values in self.samples.items()}
        t = np.array(s["t"])
        true_pose = np.array(s["true"]).reshape(-1, 3)
        centres = true_pose[:, :2] - self.offset * np.column_stack([np.cos(true_pose[:, 2]), np.sin(true_pose[:, 2])])
        every = max(1, int(round(0.01 / self.config.ts)))
        clearance = footprint_clearance(
            centres[::every],
            self.room.true_occupied,
            self.frame.resolution,
            self.frame.origin,
            self.config.robot_radius,
        )
        inside = clearance < 0
        collisions = int(inside[0]) + int(np.count_nonzero(inside[1:] & ~inside[:-1])) if len(inside) else 0
        final = float(np.hypot(*(centres[-1] - np.asarray(self.room.goal)))) if len(centres) else math.inf
        back = None if self.back_on_route_tick is None else self.back_on_route_tick * self.config.ts
        first_route = None if self.first_route_tick is None else self.first_route_tick * self.config.ts
        return RunRecord(
            replan_kinds=list(self.replan_kinds),
            late_replans=self.late_replans,
            scan_fold_ms=self.fold_ms,
            leaves_route_t=self._leaves_route_time(),
            case=self.config.case,
            seed=self.config.seed,
            t=t,
            true_pose=true_pose,
            measured_pose=np.array(s["measured"]).reshape(-1, 3),
            ref_pose=np.array(s["ref"]).reshape(-1, 3),
            torque=np.array(s["torque"]).reshape(-1, 2),
            planned=self.planned,
            replanned=self.replanned,
            driven_centre=centres,
            replan_ms=self.replan_ms,
            costmap_update_ms=self.update_ms,
            first_sight_t=self.first_sight_t,
            back_on_route_t=back,
            blocked_t=self.blocked_t,
            first_route_t=first_route,
            reached_goal=final <= self.config.goal_tolerance,
            final_distance=final,
            collisions=collisions,
            min_clearance=float(clearance.min()) if len(clearance) else math.inf,
            loop=loop_stats,
            pose_source=pose_source,
            obstacle_cells=int(self.marked.sum()),
            link=link,
            scheduling=scheduling,
        )

    def _leaves_route_time(self) -> Optional[float]:
        if not self._old_routes:
            return None
        splice, old_x, old_y = self._old_routes[0]
        a = self.track.arrays
        return leaves_route_time(a["x"], a["y"], splice, old_x, old_y, self.config.ts)


class _Done:
    """A finished future (simulated time runs the jobs inline)."""

    def __init__(self, value):
        self.value = value

    def done(self) -> bool:
        return True

    def result(self):
        return self.value


def run_simulated(
    config: MissionConfig,
    room: RoomScenario,
    log: Optional[McapLog] = None,
    log_t0: float = 0.0,
    progress=None,
    live=None,
) -> RunRecord:
    """One run in simulated time against the simulator's plant; ``live`` (an experiment.live publisher) gets
    every message the log gets, as the run goes."""
    log = tee(log, live)
    mission = MissionRun(config, room, room_controller(config), log, log_t0, progress)
    mission.initial_plan()
    if log is not None:
        log.occupancy_grid(log_t0, room.known.data, room.resolution, room.origin, topic="/map")
    robot = SimulatedRobot(config.mass, room.start, config.seed, config.ts, config.pose_noise, config.contract)
    stats = FixedRateLoop(robot, robot, mission, LoopConfig(rate_hz=config.rate_hz, realtime=False)).run()
    noise = f"σ {config.pose_noise[0] * 1e3:g} mm, {config.pose_noise[1] * 1e3:g} mrad"
    return mission.record(
        stats, f"simulator pose of C + pose noise ({noise}); contract {robot.contract} floor and drive"
    )


def run_serial(
    config: MissionConfig,
    room: RoomScenario,
    url: str,
    log: Optional[McapLog] = None,
    log_t0: float = 0.0,
    progress=None,
    lidar: Optional[str] = None,
    mount=None,
    live=None,
) -> RunRecord:
    """One run in real time over the serial link. ``url`` "emulator": an STM32 emulator in a child process
    (:mod:`afdsc.link.emulator.process`: its own GIL) on a real pseudo-terminal, with the case's plant behind it;
    its true pose, published through shared memory, gives the collision check and the metrics (and, without
    ``lidar``, the simulated lidar). "qemu": the board's firmware under QEMU (:mod:`afdsc.link.emulator.qemu`),
    its plant's true pose from the bench channel, its loop's timing in the record's ``link["board_loop"]``.
    Any other pyserial URL: that board (metrics then use the odometry estimate, said in ``pose_source``).

    ``lidar``: the scans come from an RPLIDAR on that pyserial URL, or "emulator" (the A1M8 emulator in its
    own process, ray-casting the true room from the emulated board's true pose; needs ``url`` "emulator" or "qemu"),
    placed in the map with the odometry as on the robot; ``mount`` its :class:`afdsc.link.rplidar.LidarMount`.
    With a lidar the run stops on stale telemetry or a stale scan (:class:`afdsc.experiment.scans.DeviceGuard`);
    Ctrl-C, SIGTERM or such a stop ends the loop, sends the final zero command and the emergency stop, and the
    run's record says why (``stopped``). Without one Ctrl-C and SIGTERM propagate, after the loop's zero command."""
    from afdsc.link.robot_io import LinkConfig, RobotLink

    if lidar == "emulator" and url not in EMULATED_BOARDS:
        raise ValueError(
            "--lidar emulator: needs --serial emulator or qemu (the emulated lidar sees the emulated robot)"
        )
    board_name = url  # "emulator", "qemu" or the board's URL; ``url`` becomes the emulated board's pty
    emulator = emulated_board(url, config.mass, room.start, config.seed, config.realtime_priority, config.contract)
    scans = None
    stopped: Optional[str] = None
    gyro_bias: Optional[float] = None
    try:
        if emulator is not None:
            url = emulator.start().url
        # the lidar first: a sensor that does not answer fails the run before the board's link is open (and
        # before its telemetry can go stale while nobody reads it)
        if lidar is not None:
            from afdsc.experiment.scans import LidarSource
            from afdsc.link.emulator.rplidar import World

            frame = room.known.frame
            world = World(room.true_occupied, frame.resolution, tuple(frame.origin[:2]))
            truth = None if emulator is None else emulator.truth
            scans = LidarSource(lidar, mount, world, truth, config.lidar_mode, config.realtime_priority).open()
        with RobotLink(url, LinkConfig(realtime_priority=config.realtime_priority)) as link:
            if not link.connected:
                link.open()
            robot = SerialRobot(link, None if emulator is None else emulator.true_pose, config.odometry_creep(emulator))
            robot.wait_for_telemetry(url)
            # the loop's thread records log calls; a thread of DeferredLog's encodes and writes them as the run goes
            deferred = None if log is None else DeferredLog(log)
            mission = MissionRun(config, room, room_controller(config), tee(deferred, live), log_t0, progress)
            mission.initial_plan()
            if log is not None:
                log.occupancy_grid(log_t0, room.known.data, room.resolution, room.origin, topic="/map")
            if live is not None:
                live.occupancy_grid(log_t0, room.known.data, room.resolution, room.origin, topic="/map")
            if scans is not None:
                from afdsc.experiment.scans import DeviceGuard

                mission.scan_source, mission.history = scans, PoseHistory()
                mission.guard = DeviceGuard(link, scans)
            from concurrent.futures import ThreadPoolExecutor

            if config.sensing_worker == "process":
                worker = sensing_process(mission.sensing, config.realtime_priority)
                mission.worker_is_process = True
            else:
                worker = ThreadPoolExecutor(max_workers=1, thread_name_prefix="afdsc-sense")
            try:
                scheduler = fifo(config.realtime_priority)
                with worker, switch_interval(config.switch_interval), scheduler:
                    # last before the loop, so the robot stands still up to its first tick
                    source, gyro_bias = robot.odometry(config.gyro_calibration, room.start, mission.offset, config.ts)
                    mission.worker = worker
                    loop = FixedRateLoop(source, robot, mission, LoopConfig(rate_hz=config.rate_hz, realtime=True))
                    if scans is None:  # as before: Ctrl-C, SIGTERM propagate (the loop has sent its zero)
                        loop.run()
                    else:  # a run with devices that may go quiet records why it stopped
                        stopped = run_until_stopped(loop, link)
                    stats = loop.stats
            finally:
                if deferred is not None:
                    deferred.flush()
            link_counters = robot.link_counters()
            if scans is not None:
                link_counters["lidar"] = scans.stats()
    finally:
        if scans is not None:
            scans.close()
        if emulator is not None:
            emulator.stop()
    if emulator is not None:  # metrics that fell back to the latest truth
        link_counters["truth_fallbacks"] = emulator.truth_fallbacks
    if board_name == "qemu":  # the firmware's own loop, timed on the MCU (docs/firmware.md)
        link_counters["board_loop"] = emulator.loop_stats()
    elif emulator is not None:  # the emulated board's last word: the final stop
        link_counters["board"] = {k: (emulator.stats or {}).get(k) for k in ("emergency_stops", "estop_latched")}
    source_text = serial_pose_source(board_name)
    if config.realtime_priority is None:
        scheduling = "normal (SCHED_OTHER)"
    else:
        scheduling = (
            f"SCHED_FIFO {config.realtime_priority} (loop, link reader, emulator)"
            if scheduler.granted
            else f"normal: SCHED_FIFO {config.realtime_priority} refused"
        )
    record = mission.record(stats, source_text, link=link_counters, scheduling=scheduling)
    record.stopped = stopped
    record.gyro_bias = gyro_bias
    return record


__all__ = ["MissionRun", "run_serial", "run_simulated"]
