"""The paper's experiment (section 4.1, Table 3) end to end: plan, track, see the cartons, replan, go on.

Data flow (docs: ``../shared/design/architecture.md``): the room (package data, ROS map_server YAML + PGM)
→ :mod:`afdsc.maps` (occupancy, then a Nav2-style inflated costmap) → A* (:func:`afdsc.plan`) →
:mod:`afdsc.planning` (shortcut, smooth curve, time law, point-C reference) → :class:`afdsc.loop.FixedRateLoop`,
each tick: state (the simulated plant, or the serial link through odometry) → ``Controller.step`` → wheel
torques; every 100 ms a lidar scan of the TRUE world → new obstacle cells marked in the costmap → replan
when the rest of the reference is blocked; samples → metrics and the MCAP log; at the end pictures and
``summary.json``.

How a replan goes (so the reference stays continuous and feasible, spec section 3): when the reference
ahead is blocked the robot brakes *along its current path* at the time law's deceleration; meanwhile A*
plans from where it will stop to the goal on the updated costmap; at the stop the reference turns the
robot in place to the new route's heading, then follows the new route. Every piece is a reference
unicycle, so ``q̇_d = H(q_d)·(v_r, ω_r)`` holds throughout.

What is measured per run (``summary.json``): errors of the TRUE pose of point C against the reference it
was tracking (max and RMS of |e_x|, |e_y|, |e_θ| over the whole run; the paper's Table 3 is compared with the
max), ``replan_ms`` (wall time of the replanning: brake profile, A*, shortcut, smoothing, time law; the
worst when there were several), ``avoidance_time_s`` (first scan that shows the cartons → the robot drives on
the replanned, collision-free route: braking and turning in place included), ``reached_goal`` (the robot's
centre within ``goal_tolerance`` of the goal when it stops), ``collisions`` (times the robot's disc
footprint entered an occupied cell of the TRUE map, checked every 10 ms).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import subprocess
import sys
import time
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Callable, Dict, List, Optional, Sequence, Tuple

import numpy as np
import yaml
from scipy.ndimage import distance_transform_edt

import afdsc
from afdsc import checks
from afdsc.log_mcap import DeferredLog, McapLog
from afdsc.loop import (DeadlineStats, FixedRateLoop, LoopConfig, Odometry, OdometryConfig, OdometrySource,
                        RobotState)
from afdsc.maps.costmap import INSCRIBED, LETHAL, MAX_FREE, UNKNOWN, Costmap, InflationConfig, inflate_occupancy
from afdsc.maps.rosmap import OCCUPIED, OccupancyMap, read_rosmap
from afdsc.planning import (MotionLimits, parse_point, point_c_reference, reference_from_curve, shortcut,
                            smooth_curve)
from afdsc.references import Reference
from afdsc.sim.lidar import Lidar, LidarConfig

DATA = Path(__file__).resolve().parent / "data"
ROOM_SCENARIO = DATA / "room_scenario.yaml"

#: Plant masses of the experiment's two cases (spec section 4: case A 10 kg, case B 30 kg).
CASE_MASS = {"A": 10.0, "B": 30.0}

#: The paper's Table 3 (experiment, three runs per case), ranges over the runs.
PAPER_TABLE3 = {
    "A": {"x_e": (0.0062, 0.0071), "y_e": (0.0042, 0.0051), "theta_e": (0.0031, 0.0040), "avoidance_time_s": (0.78, 0.86)},
    "B": {"x_e": (0.0095, 0.0105), "y_e": (0.0069, 0.0081), "theta_e": (0.0049, 0.0053), "avoidance_time_s": (1.00, 1.73)},
}


# --- the room --------------------------------------------------------------------------------------

@dataclass(frozen=True)
class RoomScenario:
    """The map the robot knows, the TRUE world of the simulator (map + unknown cells + the cartons), the
    start pose of point C and the goal of the robot's centre (axle midpoint)."""

    known: OccupancyMap
    true_occupied: np.ndarray
    start: Tuple[float, float, float]
    goal: Tuple[float, float]
    obstacles: Tuple[Tuple[float, float, float, float], ...]

    @property
    def resolution(self) -> float:
        return self.known.frame.resolution

    @property
    def origin(self) -> Tuple[float, float, float]:
        return self.known.frame.origin


def load_room(path: Path = ROOM_SCENARIO, goal: Optional[Sequence[float]] = None,
              start: Optional[Sequence[float]] = None) -> RoomScenario:
    """Reads the scenario YAML and its map; ``goal``/``start`` override the file's (e.g. a short test)."""
    document = yaml.safe_load(Path(path).read_text())
    known = read_rosmap(Path(path).parent / document["map"])
    frame = known.frame
    rows, cols = known.shape
    ys = frame.origin[1] + (np.arange(rows) + 0.5) * frame.resolution
    xs = frame.origin[0] + (np.arange(cols) + 0.5) * frame.resolution
    true_occupied = (known.data >= OCCUPIED) | (known.data < 0)  # beyond the walls is solid in the true world
    boxes = tuple(tuple(float(v) for v in box) for box in document.get("obstacles", []))
    for x_min, x_max, y_min, y_max in boxes:
        true_occupied |= ((ys >= y_min) & (ys <= y_max))[:, None] & ((xs >= x_min) & (xs <= x_max))[None, :]
    start = tuple(float(v) for v in (start if start is not None else document["start"]))
    goal = tuple(float(v) for v in (goal if goal is not None else document["goal"]))
    if len(start) != 3 or len(goal) != 2:
        raise ValueError(f"scenario: start must be (x, y, θ) and goal (x, y), got {start}, {goal}")
    return RoomScenario(known, true_occupied, start, goal, boxes)  # type: ignore[arg-type]


# --- configuration ---------------------------------------------------------------------------------

@dataclass(frozen=True)
class MissionConfig:
    """One run of the experiment. Lengths in m, times in s.

    ``robot_radius``: the disc footprint around the axle midpoint (track 0.6 m plus the wheels) and the
    costmap's inscribed radius; ``inflation_radius``/``cost_scaling``: Nav2's inflation layer;
    ``marking_range``: lidar echoes farther than this are not marked (Nav2's obstacle_max_range, 2.5 m);
    ``known_margin``: echoes this close to a mapped obstacle are the mapped obstacle (range noise on walls
    is not a new obstacle); ``unseen_margin``: routes are planned as if each newly seen obstacle extended
    this much beyond what the lidar has shown of it (its far side is not seen yet), while a route is judged
    blocked only by what has been seen (so it stays valid as the rest comes into view); ``goal_tolerance``:
    reached when the robot's centre stops this close to the goal; ``settle_time``: the run goes on this long after the reference ends; ``log_every``: ticks
    between logged odometry/torque samples. Real-time runs only: ``sensing_worker`` "process" (default:
    lidar, costmap and replanning in a worker process, off the loop's GIL) or "thread";
    ``switch_interval``: ``sys.setswitchinterval`` while the loop runs (None: Python's 5 ms, which showed
    as 5–7 ms loop stalls whenever another thread of the process ran Python at the wrong moment);
    ``realtime_priority``: SCHED_FIFO priority (1–99) of the loop's and the link reader's threads while the
    loop runs (needs root or CAP_SYS_NICE; refused: a warning, and the run goes on without)."""

    case: str = "A"
    seed: int = 0
    rate_hz: float = 1000.0
    robot_radius: float = 0.35
    inflation_radius: float = 0.8
    cost_scaling: float = 3.0
    cost_multiplier: float = 10.0  # steep: routes keep off obstacles, so a half-seen box needs one replan
    max_speed: float = 0.5
    max_acceleration: float = 0.5
    max_yaw_rate: float = 1.0
    turn_acceleration: float = 2.0
    marking_range: float = 2.5
    known_margin: float = 0.1
    unseen_margin: float = 0.2
    goal_tolerance: float = 0.05
    settle_time: float = 1.0
    timeout_margin: float = 20.0
    log_every: int = 10
    pose_noise: Tuple[float, float] = (0.5e-3, 0.5e-3)
    lidar: LidarConfig = field(default_factory=LidarConfig)
    switch_interval: Optional[float] = 1e-3
    sensing_worker: str = "process"
    realtime_priority: Optional[int] = None

    def __post_init__(self) -> None:
        if self.case not in CASE_MASS:
            raise ValueError(f"case: expected one of {sorted(CASE_MASS)}, got {self.case!r}")
        checks.positive(self, "rate_hz", "robot_radius", "cost_scaling", "max_speed", "max_acceleration", "max_yaw_rate",
                        "turn_acceleration", "marking_range", "goal_tolerance")
        if self.inflation_radius < self.robot_radius:
            raise ValueError(f"inflation_radius: must be >= robot_radius ({self.robot_radius}), got {self.inflation_radius}")
        checks.non_negative(self, "known_margin", "unseen_margin", "settle_time", "timeout_margin", "cost_multiplier")
        if self.sensing_worker not in ("process", "thread"):
            raise ValueError(f"sensing_worker: expected 'process' or 'thread', got {self.sensing_worker!r}")
        if self.switch_interval is not None and not (0 < self.switch_interval <= 0.1):
            raise ValueError(f"switch_interval: must be in (0, 0.1] s or None, got {self.switch_interval!r}")
        if self.realtime_priority is not None and not (isinstance(self.realtime_priority, int)
                                                       and 1 <= self.realtime_priority <= 99):
            raise ValueError(f"realtime_priority: must be an integer in [1, 99] or None, got {self.realtime_priority!r}")
        if not (isinstance(self.log_every, int) and self.log_every > 0):
            raise ValueError(f"log_every: must be a positive integer, got {self.log_every!r}")

    @property
    def ts(self) -> float:
        return 1.0 / self.rate_hz

    @property
    def mass(self) -> float:
        return CASE_MASS[self.case]

    def limits(self, offset: float) -> MotionLimits:
        return MotionLimits(self.max_speed, self.max_acceleration, self.max_yaw_rate, offset, self.ts)

    def inflation(self) -> InflationConfig:
        return InflationConfig(self.robot_radius, self.inflation_radius, self.cost_scaling)


# --- the reference the robot tracks: pieces joined end to end --------------------------------------

_FIELDS = ("x", "y", "theta", "v", "omega", "pose", "velocity", "accel")


class ReferenceTrack:
    """The reference as one array per quantity sampled every Ts from t = 0, built from pieces
    (``plan``, ``brake``, ``turn``, ``replan``); :meth:`cut` drops what lies after a tick."""

    def __init__(self, ts: float):
        self.ts = ts
        self.arrays: Dict[str, np.ndarray] = {}
        self.pieces: List[Tuple[str, int, int]] = []  # (kind, first tick, last tick)

    def __len__(self) -> int:
        return len(self.arrays["x"]) if self.arrays else 0

    @property
    def end_time(self) -> float:
        return (len(self) - 1) * self.ts

    def append(self, kind: str, reference: Reference) -> None:
        """Appends a piece whose first sample equals the current last one (that sample is not repeated)."""
        skip = 1 if self.arrays else 0
        first = len(self)
        theta = np.asarray(reference.theta, float)
        if self.arrays:
            # keep the heading continuous across pieces (no 2π jumps for the controller's wrap)
            theta = theta + 2 * math.pi * round((self.arrays["theta"][-1] - theta[0]) / (2 * math.pi))
        parts = {"x": reference.x, "y": reference.y, "theta": theta, "v": reference.v, "omega": reference.omega,
                 "pose": np.column_stack([reference.pose[:, :2], theta]), "velocity": reference.velocity,
                 "accel": reference.accel}
        for name in _FIELDS:
            piece = np.asarray(parts[name], float)[skip:]
            self.arrays[name] = piece.copy() if name not in self.arrays else np.concatenate([self.arrays[name], piece])
        if len(self) > first:
            self.pieces.append((kind, first, len(self) - 1))

    def cut(self, tick: int) -> None:
        """Keeps samples 0…tick (the reference up to now)."""
        for name in _FIELDS:
            self.arrays[name] = self.arrays[name][: tick + 1]
        self.pieces = [(kind, a, min(b, tick)) for kind, a, b in self.pieces if a <= tick]

    def at(self, tick: int) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
        k = min(tick, len(self) - 1)  # after the end: hold the final pose at rest
        if tick >= len(self):
            return self.arrays["pose"][k], np.zeros(3), np.zeros(3)
        return self.arrays["pose"][k], self.arrays["velocity"][k], self.arrays["accel"][k]


def braking_reference(track: ReferenceTrack, tick: int, deceleration: float, offset: float) -> Reference:
    """From tick on: the same path as the track, slowed to rest at ``deceleration`` (or the track's own
    stop, if sooner)."""
    a = track.arrays
    x, y, theta = a["x"][tick:], a["y"][tick:], a["theta"][tick:]
    v0 = float(a["v"][tick])
    s = np.concatenate([[0.0], np.cumsum(np.hypot(np.diff(x), np.diff(y)))])
    if v0 <= 1e-9 or s[-1] <= 1e-9:
        return point_c_reference([0.0], [x[0]], [y[0]], [theta[0]], [0.0], [0.0], offset, name="brake")
    stop = min(v0 * v0 / (2 * deceleration), s[-1])
    decel = v0 * v0 / (2 * stop)
    duration = v0 / decel
    t = np.arange(0.0, duration + 0.5 * track.ts, track.ts)
    t[-1] = duration
    v = np.maximum(v0 - decel * t, 0.0)
    s_t = np.minimum(v0 * t - 0.5 * decel * t * t, stop)
    keep = np.r_[True, np.diff(s) > 1e-12]  # interpolation needs strictly increasing s
    xs, ys, ths = (np.interp(s_t, s[keep], arr[keep]) for arr in (x, y, theta))
    kappa = np.gradient(theta[keep], s[keep]) if keep.sum() > 1 else np.zeros(keep.sum())
    omega = v * np.interp(s_t, s[keep], kappa)
    v[-1] = omega[-1] = 0.0
    return point_c_reference(t, xs, ys, ths, v, omega, offset, name="brake")


def turning_reference(x: float, y: float, theta0: float, theta1: float, max_rate: float, acceleration: float,
                      ts: float, offset: float) -> Optional[Reference]:
    """Turn in place from θ0 to θ1 (shortest way) with a trapezoidal yaw-rate profile; None if aligned."""
    delta = math.atan2(math.sin(theta1 - theta0), math.cos(theta1 - theta0))
    if abs(delta) < 1e-4:
        return None
    rate = min(max_rate, math.sqrt(abs(delta) * acceleration))
    ramp = rate / acceleration
    cruise = abs(delta) / rate - ramp
    duration = 2 * ramp + cruise
    t = np.arange(0.0, duration + 0.5 * ts, ts)
    t[-1] = duration
    angle = np.where(t < ramp, 0.5 * acceleration * t * t,
                     np.where(t < ramp + cruise, 0.5 * acceleration * ramp * ramp + rate * (t - ramp),
                              abs(delta) - 0.5 * acceleration * (duration - t) ** 2))
    omega = np.where(t < ramp, acceleration * t, np.where(t < ramp + cruise, rate, acceleration * (duration - t)))
    omega = np.clip(omega, 0.0, None) * math.copysign(1.0, delta)
    theta = theta0 + math.copysign(1.0, delta) * angle
    omega[-1] = 0.0
    n = len(t)
    return point_c_reference(t, np.full(n, x), np.full(n, y), theta, np.zeros(n), omega, offset, name="turn")


def plan_reference(costmap: Costmap, start_xy: Sequence[float], goal_xy: Sequence[float], limits: MotionLimits,
                   cost_multiplier: float) -> Tuple[Reference, np.ndarray]:
    """A* on the costmap → shortcut → smooth curve → time law, from the exact start to the exact goal of the
    robot's centre (the grid path runs between the cells that hold them). Returns the reference and the
    A* path in world coordinates."""
    frame = costmap.frame
    cells = []
    for point in (start_xy, goal_xy):
        row, col = frame.world_to_cell(float(point[0]), float(point[1]))
        cells.append((int(row), int(col)))
    search = afdsc.plan(costmap.costs, cells[0], cells[1], cost_multiplier=cost_multiplier)
    kept = shortcut(search.path, costmap.costs)
    corners = np.column_stack(frame.cell_to_world(kept[:, 0], kept[:, 1]))
    corners[0], corners[-1] = start_xy[:2], goal_xy[:2]
    along = costmap.costs[search.path[:, 0], search.path[:, 1]]
    ceiling = int(min(max(int(along.max()), 0), MAX_FREE))
    fit = smooth_curve(corners, costmap, ceiling=ceiling)
    if fit is None:
        raise RuntimeError("planner: the route from start to goal has no length")
    grid_path = np.column_stack(frame.cell_to_world(search.path[:, 0], search.path[:, 1]))
    return reference_from_curve(fit[0], limits), grid_path


# --- the simulated robot: source and sink ----------------------------------------------------------

class SimulatedRobot:
    """The TRUE robot of the simulator behind the loop's source/sink: reads the pose of C with the
    contract's noise and [v, ω] from 12000-tick encoders; ``send`` holds the torque over one period."""

    def __init__(self, mass: float, pose: Sequence[float], seed: int, ts: float,
                 pose_noise: Tuple[float, float] = (0.5e-3, 0.5e-3)):
        from afdsc.sim.plant import PHI_L, PHI_R, Plant, contract_v1
        from afdsc.sim.sensors import SensorConfig, Sensors

        config = contract_v1("A").with_mass(mass)
        self.config = config
        self.plant = Plant(config, np.asarray(pose, float)[None, :])
        self.sensors = Sensors(SensorConfig(pose_noise_m=pose_noise[0], pose_noise_rad=pose_noise[1]), [seed],
                               config.wheel_radius, config.half_track)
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


# --- the serial link: source and sink --------------------------------------------------------------

class SerialRobot:
    """The robot behind a :class:`afdsc.robot_io.RobotLink`: encoders and IMU in (no pose: the loop
    wraps this in :class:`afdsc.loop.OdometrySource`), wheel torques out. ``truth()``, when given, returns
    the emulated plant's true pose of C (metrics, lidar and collision checks, never control), else None."""

    def __init__(self, link, truth: Optional[Callable[[], Optional[np.ndarray]]] = None):
        from afdsc import protocol

        self.link = link
        self.truth = truth
        self._delta = protocol.encoder_delta
        self._counts = None
        self._raw = None
        self._t0: Optional[float] = None
        self._board_t = 0.0
        self._last_board_us: Optional[int] = None

    def read(self) -> RobotState:
        sample = self.link.latest_telemetry()
        if sample is None:
            raise RuntimeError("serial: no telemetry from the board")
        tm = sample.telemetry
        raw = np.array([tm.encoder_right, tm.encoder_left], dtype=np.int64)
        if self._raw is None:
            self._counts = np.zeros(2)
        else:  # unwrap the board's int32 counters
            self._counts = self._counts + np.array([self._delta(int(raw[i]), int(self._raw[i])) for i in range(2)])
        self._raw = raw
        if self._last_board_us is not None:
            step = (tm.board_time_us - self._last_board_us) % _board_modulo()
            self._board_t += step * 1e-6
        self._last_board_us = tm.board_time_us
        true_pose = None if self.truth is None else self.truth()
        return RobotState(t=self._board_t, wheel_counts=self._counts.copy(), yaw_rate=float(tm.yaw_rate),
                          age=float(sample.age), true_pose=true_pose)

    def send(self, wheel_torque: np.ndarray) -> None:
        self.link.send_wheel_command(float(wheel_torque[0]), float(wheel_torque[1]))


def _board_modulo() -> int:
    from afdsc import protocol

    return protocol.BOARD_TIME_MODULO


# --- one run -----------------------------------------------------------------------------------------

@dataclass
class RunRecord:
    """What one run measured (the JSON of one run is :meth:`summary`)."""

    case: str
    seed: int
    t: np.ndarray
    true_pose: np.ndarray
    measured_pose: np.ndarray
    ref_pose: np.ndarray
    torque: np.ndarray
    planned: np.ndarray  # (K, 2) first reference, robot centre
    replanned: List[np.ndarray]
    driven_centre: np.ndarray
    replan_ms: List[float]
    costmap_update_ms: List[float]
    first_sight_t: Optional[float]
    back_on_route_t: Optional[float]
    blocked_t: List[float]
    #: when the robot first drove on a replanned route (back_on_route_t: on the last one)
    first_route_t: Optional[float]
    reached_goal: bool
    final_distance: float
    collisions: int
    min_clearance: float
    loop: DeadlineStats
    pose_source: str
    obstacle_cells: int
    link: Optional[dict] = None
    scheduling: Optional[str] = None

    def errors(self) -> np.ndarray:
        e = self.true_pose - self.ref_pose
        e[:, 2] = np.arctan2(np.sin(e[:, 2]), np.cos(e[:, 2]))
        return e

    def summary(self) -> dict:
        e = np.abs(self.errors())
        rms = np.sqrt(np.mean(e ** 2, axis=0))
        m = self.measured_pose - self.true_pose
        m[:, 2] = np.arctan2(np.sin(m[:, 2]), np.cos(m[:, 2]))
        m = np.abs(m)
        avoidance = (None if self.first_sight_t is None or self.back_on_route_t is None
                     else self.back_on_route_t - self.first_sight_t)
        reaction = (None if self.first_sight_t is None or self.first_route_t is None
                    else self.first_route_t - self.first_sight_t)
        out = {
            "case": self.case, "seed": self.seed, "mass_kg": CASE_MASS[self.case],
            "x_e": float(e[:, 0].max()), "y_e": float(e[:, 1].max()), "theta_e": float(e[:, 2].max()),
            "rms": {"x_e": float(rms[0]), "y_e": float(rms[1]), "theta_e": float(rms[2])},
            "replan_ms": max(self.replan_ms) if self.replan_ms else None,
            "replans": len(self.replan_ms),
            "replan_ms_each": [round(v, 3) for v in self.replan_ms],
            "costmap_update_ms_max": max(self.costmap_update_ms) if self.costmap_update_ms else None,
            "avoidance_time_s": avoidance,
            # first sight → on the FIRST replanned route; differs from avoidance_time_s when a later scan
            # showed more of the obstacle and the route had to be replanned again
            "first_reaction_s": reaction,
            "first_sight_s": self.first_sight_t, "back_on_route_s": self.back_on_route_t,
            "blocked_at_s": self.blocked_t,
            "reached_goal": bool(self.reached_goal), "final_distance_m": self.final_distance,
            "collisions": int(self.collisions), "min_clearance_m": self.min_clearance,
            "duration_s": float(self.t[-1]) if len(self.t) else 0.0,
            "peak_torque_nm": float(np.abs(self.torque).max()) if len(self.torque) else 0.0,
            "obstacle_cells_marked": self.obstacle_cells,
            "pose_source": self.pose_source,
            # what the pose estimate the controller used added: |measured − true|, max and RMS (over the link:
            # the odometry's drift, plus v × the telemetry's age where the truth read is newer than the
            # telemetry, e.g. after the loop was preempted between the two reads; in simulation: the
            # contract's measurement noise)
            "pose_estimate_error": {"x_e": float(m[:, 0].max()), "y_e": float(m[:, 1].max()),
                                    "theta_e": float(m[:, 2].max()),
                                    "rms": dict(zip(("x_e", "y_e", "theta_e"),
                                                    (float(v) for v in np.sqrt(np.mean(m ** 2, axis=0)))))}
            if len(m) else None,
            "loop": self.loop.as_dict(),
        }
        if self.link is not None:
            out["link"] = self.link
        if self.scheduling is not None:
            out["scheduling"] = self.scheduling
        return out


def costmap_as_occupancy(costs: np.ndarray) -> np.ndarray:
    """Nav2's costmap → OccupancyGrid translation: 0 → 0, 1…252 → 1…98, 253 → 99, 254 → 100, 255 → −1."""
    costs = np.asarray(costs, np.int32)
    out = np.rint(1 + (costs - 1) * 97 / 251.0).astype(np.int16)
    out[costs == 0] = 0
    out[costs == INSCRIBED] = 99
    out[costs == LETHAL] = 100
    out[costs == UNKNOWN] = -1
    return out.astype(np.int8)


def footprint_clearance(centres: np.ndarray, occupied: np.ndarray, resolution: float, origin: Sequence[float],
                        radius: float) -> np.ndarray:
    """Exact distance from each centre (K, 2) to the nearest occupied cell square within radius + a cell,
    minus the radius (negative: the disc footprint overlaps an occupied cell)."""
    reach = int(math.ceil((radius + 0.5) / resolution))  # clearance reported exactly up to 0.5 m
    rows, cols = occupied.shape
    out = np.empty(len(centres))
    offsets = np.arange(-reach, reach + 1)
    for i, (x, y) in enumerate(centres):
        gc, gr = (x - origin[0]) / resolution, (y - origin[1]) / resolution
        r = np.clip(int(math.floor(gr)) + offsets, 0, rows - 1)
        c = np.clip(int(math.floor(gc)) + offsets, 0, cols - 1)
        patch = occupied[np.ix_(r, c)]
        if not patch.any():
            out[i] = reach * resolution - radius
            continue
        rr, cc = np.nonzero(patch)
        cell_r, cell_c = r[rr], c[cc]
        # distance from the point to each cell square (0 inside), in cells
        dx = np.maximum(np.maximum(cell_c - gc, gc - (cell_c + 1)), 0.0)
        dy = np.maximum(np.maximum(cell_r - gr, gr - (cell_r + 1)), 0.0)
        out[i] = float(np.hypot(dx, dy).min()) * resolution - radius
    return out


class Sensing:
    """The work that stays off the control loop's path: a lidar scan of the TRUE world → obstacle cells the
    map does not explain → a new costmap (and whether the reference ahead is blocked); and replanning.

    It holds no reference to the loop's objects (controller, track, log), so a real-time run can pickle it
    once into a worker process: NumPy ray casting holds the GIL for about 10 ms per scan, and in the loop's
    process that stalls the 1 kHz thread. The lidar's noise generator lives wherever the instance does; one
    scan at a time is taken, so the noise sequence is the same as in simulated time."""

    def __init__(self, config: MissionConfig, room: RoomScenario, limits: MotionLimits):
        frame = room.known.frame
        self.config, self.known, self.frame, self.goal, self.limits = config, room.known, frame, room.goal, limits
        self.known_distance = distance_transform_edt(room.known.data < OCCUPIED, sampling=frame.resolution)
        self.lidar = Lidar(room.true_occupied, frame.resolution, frame.origin[:2], config.lidar, seed=config.seed + 1000)

    def blocked(self, costmap: Costmap, xs: np.ndarray, ys: np.ndarray) -> bool:
        """Whether any sample of the path (robot centre) lies on an inscribed, lethal or unknown cell."""
        if len(xs) == 0:
            return False
        rows, cols = self.frame.world_to_cell(xs, ys)
        rows = np.clip(rows, 0, costmap.shape[0] - 1)
        cols = np.clip(cols, 0, costmap.shape[1] - 1)
        return bool((costmap.costs[rows, cols] >= INSCRIBED).any())

    def _grown(self, marked: np.ndarray) -> np.ndarray:
        """The marked cells and those within ``unseen_margin`` of them: an obstacle seen from one side
        is assumed to extend that far beyond what the lidar has shown of it."""
        return distance_transform_edt(~marked, sampling=self.frame.resolution) <= self.config.unseen_margin

    def sense(self, t: float, pose_c: np.ndarray, path_x: np.ndarray, path_y: np.ndarray, marked: np.ndarray) -> dict:
        scan = self.lidar.scan(pose_c, stamp=t)
        ranges = scan.ranges
        valid = np.isfinite(ranges) & (ranges >= scan.range_min) & (ranges <= self.config.marking_range)
        result = {"scan": scan, "t": t, "costmap": None, "seen_costmap": None, "marked": None, "blocked": False,
                  "update_ms": None}
        if not valid.any():
            return result
        angles = scan.angles[valid]
        points = np.column_stack([scan.sensor_pose[0] + ranges[valid] * np.cos(angles),
                                  scan.sensor_pose[1] + ranges[valid] * np.sin(angles)])
        rows, cols = self.frame.world_to_cell(points[:, 0], points[:, 1])
        inside = (rows >= 0) & (rows < marked.shape[0]) & (cols >= 0) & (cols < marked.shape[1])
        rows, cols = rows[inside], cols[inside]
        new = (self.known_distance[rows, cols] > self.config.known_margin) & ~marked[rows, cols]
        if not new.any():
            return result
        began = time.perf_counter()
        marked = marked.copy()
        marked[rows[new], cols[new]] = True
        seen = self._costmap(marked)
        # plan around a margin for the side not seen yet, but replan only when what IS seen blocks the way:
        # a route planned with the margin then stays clear as the rest of the obstacle comes into view
        costmap = self._costmap(self._grown(marked)) if self.config.unseen_margin > 0 else seen
        result.update(costmap=costmap, seen_costmap=seen, marked=marked,
                      update_ms=(time.perf_counter() - began) * 1e3, blocked=self.blocked(seen, path_x, path_y))
        return result

    def _costmap(self, obstacles: np.ndarray) -> Costmap:
        data = self.known.data.copy()
        data[obstacles] = OCCUPIED
        return inflate_occupancy(OccupancyMap(data, self.frame), self.config.inflation())

    def plan(self, costmap: Costmap, stop_xy: Tuple[float, float], seen_costmap: Optional[Costmap] = None
             ) -> Tuple[Reference, float]:
        """A route from ``stop_xy`` to the goal on ``costmap``; on ``seen_costmap`` (the obstacles as seen,
        without the unseen margin) when the margin closes every way or covers the stop itself."""
        began = time.perf_counter()
        try:
            reference, _ = plan_reference(costmap, stop_xy, self.goal, self.limits, self.config.cost_multiplier)
        except (ValueError, afdsc.NoPathError):
            if seen_costmap is None or seen_costmap is costmap:
                raise
            reference, _ = plan_reference(seen_costmap, stop_xy, self.goal, self.limits, self.config.cost_multiplier)
        return reference, (time.perf_counter() - began) * 1e3


# The worker process of a real-time run: one Sensing instance, pickled in once by the pool's initializer.
_worker_sensing: Optional[Sensing] = None


def _worker_init(sensing: Sensing) -> None:
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C reaches the process group: the parent shuts us down
    global _worker_sensing
    _worker_sensing = sensing


def _worker_call(method: str, *args):
    return getattr(_worker_sensing, method)(*args)


def _worker_ready() -> bool:
    return _worker_sensing is not None


def sensing_process(sensing: Sensing):
    """A one-process pool (spawned: the parent runs threads) holding ``sensing``, started and warmed up, so
    the interpreter start and the imports are not paid inside the real-time loop."""
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor

    pool = ProcessPoolExecutor(max_workers=1, mp_context=multiprocessing.get_context("spawn"),
                               initializer=_worker_init, initargs=(sensing,))
    try:
        if not pool.submit(_worker_ready).result(timeout=120):
            raise RuntimeError("sensing worker: initializer did not run")
    except BaseException:
        pool.shutdown(wait=True)
        raise
    return pool


class MissionRun:
    """One run: the policy of the fixed-rate loop (controller + lidar + costmap + replanning), and its record."""

    def __init__(self, config: MissionConfig, room: RoomScenario, controller, log: Optional[McapLog] = None,
                 log_t0: float = 0.0, progress=None):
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
        self.first_sight_t: Optional[float] = None
        self.back_on_route_tick: Optional[int] = None
        self.first_route_tick: Optional[int] = None
        self.blocked_t: List[float] = []
        self.replanned: List[np.ndarray] = []
        self._pending_route_tick: Optional[int] = None
        self._plan_future = None
        self._sense_future = None
        self._brake_ms = 0.0
        self._next_log_tick = 0
        self._next_scan_tick = 0
        # real-time runs: an executor for sensing and planning; a process pool that was given this run's
        # ``sensing`` (see sensing_process) when worker_is_process, else threads sharing it
        self.worker = None
        self.worker_is_process = False
        self.end_tick: Optional[int] = None
        self.samples: Dict[str, List] = {k: [] for k in ("t", "true", "measured", "ref", "torque")}

    # -- planning ----------------------------------------------------------------------------------
    def centre_of(self, pose_c: Sequence[float]) -> Tuple[float, float]:
        return (pose_c[0] - self.offset * math.cos(pose_c[2]), pose_c[1] - self.offset * math.sin(pose_c[2]))

    def initial_plan(self) -> None:
        start = self.room.start
        centre = self.centre_of(start)
        reference, _ = plan_reference(self.costmap, centre, self.room.goal, self.limits, self.config.cost_multiplier)
        self.track.append("start", point_c_reference([0.0], [centre[0]], [centre[1]], [start[2]], [0.0], [0.0],
                                                     self.offset))
        turn = turning_reference(centre[0], centre[1], start[2], float(reference.theta[0]), self.config.max_yaw_rate,
                                 self.config.turn_acceleration, self.config.ts, self.offset)
        if turn is not None:
            self.track.append("turn", turn)
        self.track.append("plan", reference)
        self.planned = np.column_stack([reference.x, reference.y])
        if self.log is not None:
            self.log.path(self.log_t0, _decimate(np.column_stack([reference.x, reference.y, reference.theta])), "/plan")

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
            self.log.laser_scan(self.log_t0 + t, scan.ranges, scan.angle_min, scan.angle_increment, scan.range_min,
                                scan.range_max, scan.scan_time)
            self.log.transform(self.log_t0 + t, scan.sensor_pose, "laser")
        if result["costmap"] is None:
            return
        if self.first_sight_t is None:
            self.first_sight_t = t
        self.costmap, self.marked = result["costmap"], result["marked"]
        self.seen_costmap = result["seen_costmap"]
        self.update_ms.append(result["update_ms"])
        if self.log is not None:
            self.log.occupancy_grid(self.log_t0 + t, costmap_as_occupancy(self.costmap.costs), self.frame.resolution,
                                    self.frame.origin, topic="/costmap")
        if result["blocked"] and self._plan_future is None:
            self._start_replan(tick)

    def _start_replan(self, tick: int) -> None:
        """Brake along the current path from this tick; plan (on the worker) from where the robot stops."""
        began = time.perf_counter()
        brake = braking_reference(self.track, min(tick, len(self.track) - 1), self.config.max_acceleration,
                                  self.offset)
        self._brake_ms = (time.perf_counter() - began) * 1e3
        self.track.cut(min(tick, len(self.track) - 1))
        self.track.append("brake", brake)
        self.blocked_t.append(tick * self.config.ts)
        stop = (float(brake.x[-1]), float(brake.y[-1]))
        self._plan_future = self._submit("plan", self.costmap, stop, self.seen_costmap)

    def _finish_replan(self) -> None:
        reference, plan_ms = self._plan_future.result()
        self._plan_future = None
        self.replan_ms.append(self._brake_ms + plan_ms)
        a = self.track.arrays
        stop_x, stop_y, stop_theta = float(a["x"][-1]), float(a["y"][-1]), float(a["theta"][-1])
        turn = turning_reference(stop_x, stop_y, stop_theta, float(reference.theta[0]), self.config.max_yaw_rate,
                                 self.config.turn_acceleration, self.config.ts, self.offset)
        if turn is not None:
            self.track.append("turn", turn)
        self._pending_route_tick = len(self.track) - 1  # the robot drives on the new route from here
        self.track.append("replan", reference)
        self.replanned.append(np.column_stack([reference.x, reference.y]))
        if self.log is not None:
            self.log.path(self.log_t0 + self.blocked_t[-1],
                          _decimate(np.column_stack([reference.x, reference.y, reference.theta])), "/replan")

    # -- the loop's policy ---------------------------------------------------------------------------
    def __call__(self, loop_tick: int, t: float, state: RobotState) -> Optional[np.ndarray]:
        # index the reference by time, not by the loop's count: a real-time loop skips late periods
        tick = int(round(t / self.config.ts))
        if self._plan_future is not None and self._plan_future.done():
            self._finish_replan()
        if self._sense_future is not None and self._sense_future.done():
            result, self._sense_future = self._sense_future.result(), None
            self._apply_sensing(tick, result)
            if self._plan_future is not None and self._plan_future.done():
                self._finish_replan()
        if self.end_tick is None and self._plan_future is None and t >= self.track.end_time + self.config.settle_time:
            self.end_tick = tick
        if self.end_tick is not None or t > self.track.end_time + self.config.timeout_margin:
            return None
        q_d, qd_dot, qd_ddot = self.track.at(tick)
        torque = self.controller.step(state.pose, state.velocity, q_d, qd_dot, qd_ddot)
        truth = state.true_pose if state.true_pose is not None else state.pose
        s = self.samples
        s["t"].append(t)
        s["true"].append(np.array(truth, float))
        s["measured"].append(np.array(state.pose, float))
        s["ref"].append(q_d.copy())
        s["torque"].append(np.array(torque, float))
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
        if tick >= self._next_scan_tick and self._sense_future is None:
            self._next_scan_tick = tick - tick % self.lidar_every + self.lidar_every
            # the lidar sits on the robot: it sees from the true pose (a real scanner does); over a link
            # with no simulator behind it, from the odometry estimate
            a = self.track.arrays
            ahead = slice(min(tick, len(self.track) - 1), None, 5)
            self._sense_future = self._submit("sense", t, np.asarray(truth, float), a["x"][ahead],
                                              a["y"][ahead], self.marked)
            if self.worker is None:
                result, self._sense_future = self._sense_future.result(), None
                self._apply_sensing(tick, result)
                if self._plan_future is not None:
                    self._finish_replan()
        if self.progress is not None and loop_tick % 500 == 0:
            self.progress(t, self.track.end_time + self.config.settle_time)
        return torque

    def record(self, loop_stats: DeadlineStats, pose_source: str, link: Optional[dict] = None,
               scheduling: Optional[str] = None) -> RunRecord:
        s = self.samples
        t = np.array(s["t"])
        true_pose = np.array(s["true"]).reshape(-1, 3)
        centres = true_pose[:, :2] - self.offset * np.column_stack([np.cos(true_pose[:, 2]), np.sin(true_pose[:, 2])])
        every = max(1, int(round(0.01 / self.config.ts)))
        clearance = footprint_clearance(centres[::every], self.room.true_occupied, self.frame.resolution,
                                        self.frame.origin, self.config.robot_radius)
        inside = clearance < 0
        collisions = int(inside[0]) + int(np.count_nonzero(inside[1:] & ~inside[:-1])) if len(inside) else 0
        final = float(np.hypot(*(centres[-1] - np.asarray(self.room.goal)))) if len(centres) else math.inf
        back = None if self.back_on_route_tick is None else self.back_on_route_tick * self.config.ts
        first_route = None if self.first_route_tick is None else self.first_route_tick * self.config.ts
        return RunRecord(
            case=self.config.case, seed=self.config.seed, t=t, true_pose=true_pose,
            measured_pose=np.array(s["measured"]).reshape(-1, 3), ref_pose=np.array(s["ref"]).reshape(-1, 3),
            torque=np.array(s["torque"]).reshape(-1, 2), planned=self.planned, replanned=self.replanned,
            driven_centre=centres, replan_ms=self.replan_ms, costmap_update_ms=self.update_ms,
            first_sight_t=self.first_sight_t, back_on_route_t=back, blocked_t=self.blocked_t,
            first_route_t=first_route, reached_goal=final <= self.config.goal_tolerance, final_distance=final,
            collisions=collisions,
            min_clearance=float(clearance.min()) if len(clearance) else math.inf, loop=loop_stats,
            pose_source=pose_source, obstacle_cells=int(self.marked.sum()), link=link, scheduling=scheduling)


class _Done:
    """A finished future (simulated time runs the jobs inline)."""

    def __init__(self, value):
        self.value = value

    def done(self) -> bool:
        return True

    def result(self):
        return self.value


def _decimate(poses: np.ndarray, spacing: float = 0.05) -> np.ndarray:
    """Path poses about ``spacing`` apart (a Path message per 1 ms sample would be needlessly large)."""
    s = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(poses[:, :2], axis=0).T))])
    marks = np.searchsorted(s, np.arange(0.0, s[-1], spacing))
    return poses[np.unique(np.r_[marks, len(poses) - 1])]


def run_simulated(config: MissionConfig, room: RoomScenario, log: Optional[McapLog] = None, log_t0: float = 0.0,
                  progress=None) -> RunRecord:
    """One run in simulated time against the simulator's plant."""
    controller = afdsc.Controller()
    if abs(controller.config["ts"] - config.ts) > 1e-12:
        controller = afdsc.Controller(ts=config.ts)
    mission = MissionRun(config, room, controller, log, log_t0, progress)
    mission.initial_plan()
    if log is not None:
        log.occupancy_grid(log_t0, room.known.data, room.resolution, room.origin, topic="/map")
    robot = SimulatedRobot(config.mass, room.start, config.seed, config.ts, config.pose_noise)
    stats = FixedRateLoop(robot, robot, mission, LoopConfig(rate_hz=config.rate_hz, realtime=False)).run()
    return mission.record(stats, "simulator pose of C + contract v1 noise (σ 0.5 mm, 0.5 mrad)")


def run_serial(config: MissionConfig, room: RoomScenario, url: str, log: Optional[McapLog] = None,
               log_t0: float = 0.0, progress=None) -> RunRecord:
    """One run in real time over the serial link. ``url`` "emulator": an STM32 emulator in a child process
    (:mod:`afdsc.emulator_process`: its own GIL) on a real pseudo-terminal, with the case's plant behind it;
    its true pose, published through shared memory, gives the lidar, the collision check and the metrics.
    Any other pyserial URL: that board (metrics then use the odometry estimate, said in ``pose_source``)."""
    from afdsc.robot_io import LinkConfig, RobotLink

    emulator = None
    if url == "emulator":
        from afdsc.emulator_process import EmulatorProcess, room_plant_factory

        emulator = EmulatorProcess(room_plant_factory(config.mass, room.start, config.seed),
                                   realtime_priority=config.realtime_priority)
    try:
        if emulator is not None:
            url = emulator.start().url
        with RobotLink(url, LinkConfig(realtime_priority=config.realtime_priority)) as link:
            link.open() if not link.connected else None
            deadline = time.monotonic() + 2.0
            while link.latest_telemetry() is None and time.monotonic() < deadline:
                link.send_wheel_command(0.0, 0.0)
                time.sleep(0.005)
            if link.latest_telemetry() is None:
                raise RuntimeError(f"serial: no telemetry from {url} within 2 s")
            controller = afdsc.Controller(ts=config.ts) if abs(afdsc.Controller().config["ts"] - config.ts) > 1e-12 \
                else afdsc.Controller()
            # the loop's thread records log calls; they are encoded and written after the loop (see DeferredLog)
            deferred = None if log is None else DeferredLog(log)
            mission = MissionRun(config, room, controller, deferred, log_t0, progress)
            mission.initial_plan()
            if log is not None:
                log.occupancy_grid(log_t0, room.known.data, room.resolution, room.origin, topic="/map")
            robot = SerialRobot(link, None if emulator is None else emulator.true_pose)
            odometry = Odometry(OdometryConfig(offset=mission.offset), room.start)
            source = OdometrySource(robot, odometry, config.ts)
            from concurrent.futures import ThreadPoolExecutor

            if config.sensing_worker == "process":
                worker = sensing_process(mission.sensing)
                mission.worker_is_process = True
            else:
                worker = ThreadPoolExecutor(max_workers=1, thread_name_prefix="afdsc-sense")
            try:
                fifo = _fifo(config.realtime_priority)
                with worker, _switch_interval(config.switch_interval), fifo:
                    mission.worker = worker
                    stats = FixedRateLoop(source, robot, mission, LoopConfig(rate_hz=config.rate_hz, realtime=True)).run()
            finally:
                if deferred is not None:
                    deferred.flush()
            link_stats = link.stats()
            link_counters = {k: v for k, v in vars(link_stats).items()} if hasattr(link_stats, "__dict__") else \
                dict(link_stats._asdict())
    finally:
        if emulator is not None:
            emulator.stop()
    source_text = ("odometry (encoders + IMU) for control; emulator's true pose for metrics" if emulator is not None
                   else "odometry (encoders + IMU): no true pose behind a real board")
    if config.realtime_priority is None:
        scheduling = "normal (SCHED_OTHER)"
    else:
        scheduling = (f"SCHED_FIFO {config.realtime_priority} (loop, link reader, emulator)" if fifo.previous is not None
                      else f"normal: SCHED_FIFO {config.realtime_priority} refused")
    return mission.record(stats, source_text, link=link_counters, scheduling=scheduling)


class _fifo:
    """SCHED_FIFO at ``priority`` for the calling thread during a block, the previous policy after (the
    plots and the log written after the loop run in the normal class). The sensing process keeps the
    normal class: it is the work that may wait. Under the normal class, on a busy machine, the kernel
    preempts the loop mid-tick (e.g. for the emulator each command wakes) while it holds the GIL."""

    def __init__(self, priority: Optional[int]):
        self.priority = priority
        self.previous = None

    def __enter__(self) -> None:
        if self.priority is None:
            return
        from afdsc.robot_io import set_realtime_priority

        try:
            policy, param = os.sched_getscheduler(0), os.sched_getparam(0)
        except AttributeError:  # no POSIX scheduling API (macOS, Windows): run in the normal class
            return
        if set_realtime_priority(self.priority):
            self.previous = (policy, param)

    def __exit__(self, *exc) -> None:
        if self.previous is not None:
            os.sched_setscheduler(0, *self.previous)


class _switch_interval:
    """``sys.setswitchinterval`` for a block, restored after: a thread that wants the GIL waits up to this
    long for its holder to let go (default 5 ms, five control periods)."""

    def __init__(self, seconds: Optional[float]):
        self.seconds = seconds
        self.previous: Optional[float] = None

    def __enter__(self) -> None:
        if self.seconds is not None:
            self.previous = sys.getswitchinterval()
            sys.setswitchinterval(self.seconds)

    def __exit__(self, *exc) -> None:
        if self.previous is not None:
            sys.setswitchinterval(self.previous)


# --- the demo: both cases, three runs each ------------------------------------------------------------

def _progress_bar(label: str):
    """A one-line stderr progress bar (only on a terminal, so logs and CI output stay clean)."""
    if not sys.stderr.isatty():
        return None

    def show(t: float, total: float) -> None:
        frac = min(1.0, t / total) if total > 0 else 1.0
        filled = int(frac * 30)
        sys.stderr.write(f"\r{label} [{'#' * filled}{'.' * (30 - filled)}] {t:5.1f}/{total:4.1f} s sim")
        sys.stderr.flush()

    return show


def _git_commit() -> str:
    try:
        out = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=Path(__file__).resolve().parent,
                             capture_output=True, text=True, timeout=5)
        return out.stdout.strip() or "unknown"
    except (OSError, subprocess.SubprocessError):
        return "unknown"


def run_demo(cases: Sequence[str], runs: int, out: Path, serial: Optional[str] = None,
             config: MissionConfig = MissionConfig(), room: Optional[RoomScenario] = None,
             quiet: bool = False) -> dict:
    """The experiment: ``runs`` runs (seeds 0, 1, …) per case; writes summary.json, PNGs and run.mcap."""
    from afdsc import mission_plots

    room = room or load_room()
    out.mkdir(parents=True, exist_ok=True)
    records: List[RunRecord] = []
    log_t0 = 0.0
    machine = f"{platform.node()} {platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}"
    with McapLog(out / "run.mcap", metadata={"command": " ".join(sys.argv), "commit": _git_commit()}) as log:
        for case in cases:
            for run in range(runs):
                cfg = replace(config, case=case, seed=run)
                log.prefix = f"/{case}/run{run + 1}"
                progress = None if quiet else _progress_bar(f"case {case} run {run + 1}/{runs}")
                began = time.perf_counter()
                if serial is None:
                    record = run_simulated(cfg, room, log, log_t0, progress)
                else:
                    record = run_serial(cfg, room, serial, log, log_t0, progress)
                if progress is not None:
                    sys.stderr.write("\r" + " " * 80 + "\r")
                wall = time.perf_counter() - began
                records.append(record)
                log_t0 += float(record.t[-1]) + 1.0  # the next run starts 1 s later on the log's clock
                if not quiet:
                    s = record.summary()
                    print(f"case {case} run {run + 1}: x_e {s['x_e'] * 1e3:.2f} mm, y_e {s['y_e'] * 1e3:.2f} mm, "
                          f"θ_e {s['theta_e'] * 1e3:.2f} mrad, replans {s['replans']}, goal "
                          f"{'reached' if s['reached_goal'] else 'MISSED'}, collisions {s['collisions']} "
                          f"({wall:.1f} s wall)", flush=True)
    figures = mission_plots.mission_figures(str(out), room, records, config.robot_radius)
    summary = _summary(records, config, serial, machine, figures)
    (out / "summary.json").write_text(json.dumps(summary, indent=2, default=_json_default))
    return summary


def _json_default(value):
    if isinstance(value, (np.floating, np.integer)):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return str(value)


def _summary(records: List[RunRecord], config: MissionConfig, serial: Optional[str], machine: str,
             figures: List[str]) -> dict:
    cases: Dict[str, dict] = {}
    loop_total: Optional[DeadlineStats] = None
    for record in records:
        entry = cases.setdefault(record.case, {"mass_kg": CASE_MASS[record.case], "runs": [],
                                               "paper_table3": PAPER_TABLE3[record.case]})
        entry["runs"].append(record.summary())
        loop_total = record.loop if loop_total is None else loop_total.merge(record.loop)
    return {
        "experiment": "paper section 4.1 / Table 3: room, A* from the door to the middle, unknown carton stack",
        "contract": "v1 (plant, sensors, controller rate); room scenario of afdsc/data/room_scenario.yaml",
        "mode": "serial" if serial else "simulation", "serial_url": serial,
        "commit": _git_commit(), "machine": machine, "command": " ".join(sys.argv),
        "error_statistic": "x_e, y_e, theta_e: max of |e| of the TRUE pose of C against the tracked reference over "
                           "the whole run (m, rad), as the paper's Table 3 is compared; rms: the RMS of the same",
        "goal_tolerance_m": config.goal_tolerance, "robot_radius_m": config.robot_radius,
        "avoidance_time": "first scan showing the cartons -> the robot drives on the replanned route "
                          "(braking on the old path and turning in place included); avoidance_time_s counts to the "
                          "last replanned route (a later scan that shows more of the cartons can block the first "
                          "one), first_reaction_s to the first",
        "cases": cases,
        "loop": loop_total.as_dict() if loop_total is not None else None,
        "figures": [os.path.basename(f) for f in figures],
    }


def table3_text(summary: dict) -> str:
    """The Table 3 analogue beside the paper's figures, as printed at the end of the demo."""
    lines = [f"Table 3 analogue ({summary['mode']}; max |error| over each run, RMS in brackets):",
             f"{'case':<5}{'run':>4}{'x_e mm':>16}{'y_e mm':>16}{'θ_e mrad':>16}{'replan ms':>11}{'avoid s':>9}"
             f"{'goal':>6}{'coll':>5}{'1st route s':>13}"]
    for case, entry in summary["cases"].items():
        for i, run in enumerate(entry["runs"]):
            r = run["rms"]
            avoid = "-" if run["avoidance_time_s"] is None else f"{run['avoidance_time_s']:.2f}"
            replan = "-" if run["replan_ms"] is None else f"{run['replan_ms']:.1f}"
            first = "-" if run.get("first_reaction_s") is None else f"{run['first_reaction_s']:.2f}"
            lines.append(f"{case:<5}{i + 1:>4}{run['x_e'] * 1e3:>8.2f} ({r['x_e'] * 1e3:5.2f})"
                         f"{run['y_e'] * 1e3:>8.2f} ({r['y_e'] * 1e3:5.2f}){run['theta_e'] * 1e3:>8.2f} "
                         f"({r['theta_e'] * 1e3:5.2f}){replan:>11}{avoid:>9}{'yes' if run['reached_goal'] else 'NO':>6}"
                         f"{run['collisions']:>5}{first:>13}")
        p = entry["paper_table3"]
        lines.append(f"{case:<5}{'paper':>4}  {p['x_e'][0] * 1e3:.1f}–{p['x_e'][1] * 1e3:.1f}      "
                     f"{p['y_e'][0] * 1e3:.1f}–{p['y_e'][1] * 1e3:.1f}      {p['theta_e'][0] * 1e3:.1f}–"
                     f"{p['theta_e'][1] * 1e3:.1f}{'':>11}{p['avoidance_time_s'][0]:.2f}–{p['avoidance_time_s'][1]:.2f}")
    loop = summary.get("loop")
    if loop:
        lines.append(f"loop: {loop['ticks']} ticks at {loop['rate_hz']:.0f} Hz ({'real time' if loop['realtime'] else 'simulated time'}), "
                     f"achieved {loop['achieved_rate_hz']:.0f} ticks/s, deadline misses {loop['misses']} "
                     f"({100 * loop['miss_ratio']:.3f} %), worst lateness {loop['worst_lateness_s'] * 1e3:.2f} ms, "
                     f"skipped periods {loop['skipped_periods']}")
    for case, entry in summary["cases"].items():
        for i, run in enumerate(entry["runs"]):
            if "link" in run:
                c = run["link"]
                lines.append(f"link {case} run {i + 1}: frames ok {c.get('frames_ok')}, crc errors {c.get('crc_errors')}, "
                             f"resyncs {c.get('resyncs')}, sequence gaps {c.get('sequence_gaps')}, stale commands "
                             f"{c.get('stale_commands')}, rtt median {_ms(c.get('rtt_median'))}, p99 {_ms(c.get('rtt_p99'))}")
                d = run.get("pose_estimate_error")
                if d:
                    r = d["rms"]
                    lines.append(f"  odometry vs true pose, max (RMS): x {d['x_e'] * 1e3:.2f} ({r['x_e'] * 1e3:.2f}) mm, "
                                 f"y {d['y_e'] * 1e3:.2f} ({r['y_e'] * 1e3:.2f}) mm, θ {d['theta_e'] * 1e3:.2f} "
                                 f"({r['theta_e'] * 1e3:.2f}) mrad; {run.get('scheduling', '')}")
    return "\n".join(lines)


def _ms(value) -> str:
    return "-" if value is None else f"{value * 1e3:.2f} ms"


# --- the `afdsc demo` verb ------------------------------------------------------------------------------

def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--case", choices=("A", "B", "both"), default="both",
                        help="A: 10 kg, B: 30 kg (the paper's two loads); default both")
    parser.add_argument("--runs", type=int, default=3, help="runs per case, seeds 0, 1, … (default 3)")
    parser.add_argument("--serial", metavar="URL", default=None,
                        help="run over the serial link in real time: a pyserial URL of the board (e.g. "
                             "/dev/serial/by-id/..., or the pty that `afdsc emulate` prints), or 'emulator' for an "
                             "STM32 emulator on a pseudo-terminal started here with each case's plant")
    parser.add_argument("--rate", type=float, default=1000.0, help="control rate in Hz (default 1000; e.g. 100)")
    parser.add_argument("--realtime-priority", type=int, default=None, metavar="N",
                        help="with --serial: run the control loop, the link's reader (and the emulator) under "
                             "SCHED_FIFO priority N (1..99; needs root or CAP_SYS_NICE), so a busy machine cannot "
                             "preempt them")
    parser.add_argument("--out", type=Path, default=Path("afdsc-demo"), metavar="DIR",
                        help="output folder (default ./afdsc-demo): summary.json, PNGs, run.mcap")
    parser.add_argument("--goal", type=parse_point, default=None, metavar="X,Y",
                        help="goal of the robot's centre in map metres (default: the middle of the room)")
    parser.add_argument("--quiet", action="store_true", help="no per-run lines or progress bar")


def run(args: argparse.Namespace) -> int:
    if args.runs < 1:
        raise ValueError(f"--runs: must be at least 1, got {args.runs}")
    cases = ("A", "B") if args.case == "both" else (args.case,)
    room = load_room(goal=args.goal)
    summary = run_demo(cases, args.runs, args.out, serial=args.serial, config=MissionConfig(rate_hz=args.rate, realtime_priority=args.realtime_priority),
                       room=room, quiet=args.quiet)
    print(table3_text(summary))
    print(f"wrote {args.out / 'summary.json'}, {args.out / 'run.mcap'}, " + ", ".join(summary["figures"]))
    failed = [f"case {case} run {i + 1}" for case, entry in summary["cases"].items()
              for i, r in enumerate(entry["runs"]) if not r["reached_goal"] or r["collisions"]]
    if failed:
        print(f"afdsc demo: {', '.join(failed)}: goal not reached or collision", file=sys.stderr)
        return 1
    return 0


__all__ = ["MissionConfig", "MissionRun", "PAPER_TABLE3", "ReferenceTrack", "RoomScenario", "RunRecord",
           "SerialRobot", "SimulatedRobot", "braking_reference", "footprint_clearance", "load_room",
           "plan_reference", "run_demo", "run_serial", "run_simulated", "table3_text", "turning_reference"]
