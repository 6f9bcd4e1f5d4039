"""The configuration of one run of the room experiment."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Optional, Tuple

from afdsc.common import checks
from afdsc.common.realtime import check_priority
from afdsc.contract import CASE_MASS, ROOM_EXPERIMENT_CONTRACT, V3_CREEP_SPEED, check_contract
from afdsc.nav.maps.costmap import InflationConfig
from afdsc.nav.route import MotionLimits
from afdsc.sim.lidar import LidarConfig


@dataclass(frozen=True)
class MissionConfig:
    """One run of the experiment. Lengths in m, times in s.

    ``robot_radius``: the disc footprint around the axle midpoint (track 0.6 m plus the wheels) and the
    costmap's inscribed radius; ``inflation_radius``/``cost_scaling``: Nav2's inflation layer;
    ``marking_range``: lidar echoes farther than this are not marked (Nav2's obstacle_max_range, 2.5 m);
    ``known_margin``: echoes this close to a mapped obstacle are the mapped obstacle (range noise on walls
    is not a new obstacle); ``unseen_margin``: routes are planned as if each newly seen obstacle extended
    this much beyond what the lidar has shown of it (its far side is not seen yet: the route is planned at
    first sight, up to ``marking_range`` away, when the lidar has shown a sliver of its near face), while a
    route is judged blocked only by what has been seen (so it stays valid as the rest comes into view); ``goal_tolerance``:
    reached when the robot's centre stops this close to the goal; ``replan_horizon``: a replan starts from the
    reference's state this far ahead of the tick that found the way blocked, and takes over there (so a plan
    that takes a few ms, or arrives late from the worker, still joins the reference it replaces);
    ``turn_acceleration``: the yaw acceleration of turns in place and the most the route's total yaw
    acceleration may be (|v̇·κ + v²·dκ/ds|); ``settle_time``: the run goes on this long after the reference ends;
    ``log_every``: ticks
    between logged odometry/torque samples. Real-time runs only: ``sensing_worker`` "process" (default:
    lidar, costmap and replanning in a worker process, off the loop's GIL) or "thread";
    ``switch_interval``: ``sys.setswitchinterval`` while the loop runs (None: Python's 5 ms, which showed
    as 5–7 ms loop stalls whenever another thread of the process ran Python at the wrong moment);
    ``realtime_priority``: SCHED_FIFO priority (1–99) of the loop's and the link reader's threads while the
    loop runs, and one below it for the sensing worker (needs root or CAP_SYS_NICE; refused: a warning, and the
    run goes on without).

    ``grip_utilisation``: the wheel torque the controller may command is this share of what a driven wheel of
    the nominal robot transmits on the design floor (μ N_w r of the controller's traction model: 1.88 N·m at
    10 kg, μ 0.8), not the drive's 10 N·m. The route never needs more (its peak is about 1.5 N·m), and a
    catch-up after a host stall that asks for more only spins the wheel: measured over both emulators under
    contract v2, without the cap 2–4 runs in 6 fell into a ±10 N·m limit cycle on a spinning wheel (one missed
    the goal by 11 cm, its odometry fooled by the spin); with it none did. None: the drive's limit.

    ``gyro_calibration`` (over the serial link): the robot stands still this long, s, commanded zero, before the
    run's clock starts, and the odometry starts from the IMU's mean yaw rate over that time as the gyro's bias
    (0: learnt on the move, leaving the heading a permanent offset of about 2 mrad per mrad/s of bias).

    ``lidar_mode`` (with an RPLIDAR): the scan mode to start, "best" (the fastest the device offers: Boost on an
    A1M8) or a mode's name ("Standard" is SCAN).
    ``contract``: the benchmark contract of the simulated robot and the emulator's plant (floor, tyre, drive,
    IMU; :data:`afdsc.contract.ROOM_EXPERIMENT_CONTRACT` by default). Under v3 the controller reads the IMU
    where the robot reports one: the simulated robot's yaw rate and acceleration, a board's yaw rate.

    ``odometry_creep_speed`` (over the serial link): the tyre's creep band ε (m/s) that the dead reckoning
    takes the axle's sideways creep in the turns from (:class:`afdsc.experiment.odometry.OdometryConfig`);
    None: the emulated tyre's on an emulated board (contract v3's ε, none under v1 and v2), none on a real
    board, whose tyre a user measures."""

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
    turn_acceleration: float = 1.0
    marking_range: float = 2.5
    known_margin: float = 0.1
    unseen_margin: float = 0.4
    goal_tolerance: float = 0.05
    replan_horizon: float = 0.1
    settle_time: float = 1.0
    timeout_margin: float = 20.0
    log_every: int = 10
    pose_noise: Tuple[float, float] = (0.5e-3, 0.5e-3)
    lidar: LidarConfig = field(default_factory=LidarConfig)
    switch_interval: Optional[float] = 1e-3
    sensing_worker: str = "process"
    realtime_priority: Optional[int] = None
    grip_utilisation: Optional[float] = 0.95
    gyro_calibration: float = 1.0
    lidar_mode: str = "best"
    contract: str = ROOM_EXPERIMENT_CONTRACT
    odometry_creep_speed: Optional[float] = None

    def __post_init__(self) -> None:
        check_contract(self.contract)
        if self.odometry_creep_speed is not None:
            checks.check_non_negative("odometry_creep_speed", self.odometry_creep_speed)
        if self.case not in CASE_MASS:
            raise ValueError(f"case: expected one of {sorted(CASE_MASS)}, got {self.case!r}")
        checks.positive(
            self,
            "rate_hz",
            "robot_radius",
            "cost_scaling",
            "max_speed",
            "max_acceleration",
            "max_yaw_rate",
            "turn_acceleration",
            "marking_range",
            "goal_tolerance",
            "replan_horizon",
        )
        if self.inflation_radius < self.robot_radius:
            raise ValueError(
                f"inflation_radius: must be >= robot_radius ({self.robot_radius}), got {self.inflation_radius}"
            )
        checks.non_negative(self, "known_margin", "unseen_margin", "settle_time", "timeout_margin", "cost_multiplier")
        checks.in_range(self, "gyro_calibration", 0.0, 60.0)
        if self.sensing_worker not in ("process", "thread"):
            raise ValueError(f"sensing_worker: expected 'process' or 'thread', got {self.sensing_worker!r}")
        if self.switch_interval is not None and not (0 < self.switch_interval <= 0.1):
            raise ValueError(f"switch_interval: must be in (0, 0.1] s or None, got {self.switch_interval!r}")
        check_priority("realtime_priority", self.realtime_priority)
        if self.grip_utilisation is not None and not (0 < self.grip_utilisation <= 1):
            raise ValueError(f"grip_utilisation: must be in (0, 1] or None, got {self.grip_utilisation!r}")
        checks.check_int("log_every", self.log_every, 1)
        if not isinstance(self.lidar_mode, str) or not self.lidar_mode:
            raise ValueError(f"lidar_mode: expected 'best' or a scan mode's name, got {self.lidar_mode!r}")

    def odometry_creep(self, emulator: object = None) -> float:
        """The creep band the dead reckoning assumes over the serial link (``odometry_creep_speed``; unset, an
        emulated board's (``emulator`` not None) tyre: contract v3's band, none under v1 and v2; a real board's:
        none)."""
        if self.odometry_creep_speed is not None:
            return self.odometry_creep_speed
        return V3_CREEP_SPEED if emulator is not None and self.contract == "v3" else 0.0

    @property
    def ts(self) -> float:
        return 1.0 / self.rate_hz

    @property
    def mass(self) -> float:
        return CASE_MASS[self.case]

    def limits(self, offset: float) -> MotionLimits:
        return MotionLimits(
            self.max_speed,
            self.max_acceleration,
            self.max_yaw_rate,
            offset,
            self.ts,
            max_yaw_acceleration=self.turn_acceleration,
        )

    def inflation(self) -> InflationConfig:
        return InflationConfig(self.robot_radius, self.inflation_radius, self.cost_scaling)


__all__ = ["MissionConfig"]
