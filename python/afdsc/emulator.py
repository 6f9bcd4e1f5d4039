"""An STM32F407 motor-board emulator that speaks protocol v1 exactly as the firmware must.

Floor 3: it uses :mod:`afdsc.protocol` for every byte and never :mod:`afdsc.robot_io`, so the host's link is tested
against an independent peer. Three layers, each usable alone:

* a plant behind the board: any :class:`afdsc.sim.plant.EmulatedPlant`; by default the simulator's true robot
  (:class:`afdsc.sim.plant.SingleRobotPlant`, contract v1's case A plant, IMU with noise and bias).
* :class:`EmulatedBoard` — the firmware's logic, driven by explicit timestamps (no I/O, no clock): decoding,
  command watchdog, emergency-stop latch, parameters, telemetry.
* :class:`Stm32Emulator` — the board behind a pseudo-terminal (its path is printed) or a TCP port, with fault
  injection (flipped bits, dropped / duplicated bytes, delays, a pause, a disconnect).

``add_arguments(parser)`` and ``main(args)`` are the hooks for an ``afdsc emulate`` verb; ``python -m
afdsc.emulator --help`` runs the same thing stand-alone.
"""

from __future__ import annotations

import argparse
import collections
import errno
import json
import math
import os
import random
import select
import socket
import sys
import threading
import time
import tty
from dataclasses import dataclass, field
from typing import Any, Callable, Deque, Dict, List, Optional, Tuple

import numpy as np

from afdsc import protocol as proto
from afdsc.sim.plant import EmulatedPlant, SingleRobotPlant, contract_v1

# ---------------------------------------------------------------------------------------------- board logic


@dataclass(frozen=True)
class BoardConfig:
    watchdog_timeout: float = 0.100  # s; zero torque when no valid wheel command for this long
    torque_limit: float = 10.0  # N·m per wheel (contract v1 actuator saturation)
    telemetry_period: float = 0.010  # s; idle telemetry when no command triggered one
    motor: proto.MotorModel = field(default_factory=proto.MotorModel)

    def __post_init__(self) -> None:
        _check_range("watchdog_timeout", self.watchdog_timeout, 0.001, 1.0)
        _check_range("torque_limit", self.torque_limit, 0.0, 20.0)
        _check_range("telemetry_period", self.telemetry_period, 0.001, 1.0)


def _check_range(name: str, value: object, lo: float, hi: float) -> None:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not (lo <= value <= hi):
        raise ValueError(f"{name} must be a number in [{lo}, {hi}], got {value!r}")


_PARAM_RANGES = {
    proto.Param.WATCHDOG_TIMEOUT_MS: (1.0, 1000.0),
    proto.Param.TORQUE_LIMIT_NM: (0.0, 20.0),
    proto.Param.TELEMETRY_PERIOD_MS: (1.0, 1000.0),
}

TorqueSegment = Tuple[float, float, float, float]  # (t_start, t_end, τ_right, τ_left), board seconds


class EmulatedBoard:
    """The firmware's logic. Every method takes ``now`` (seconds, any monotonic origin) and does no I/O.

    The plant is integrated piecewise: torque is held between events, and the watchdog deadline splits an
    interval exactly, as a hardware timer interrupt would, so a late wake-up of the emulator's loop never lets
    torque run past the watchdog limit.
    """

    CHUNK = 1e-3  # s; longest plant step, so DUTY mode re-reads wheel speed at least every millisecond

    def __init__(self, plant: Optional[EmulatedPlant] = None, config: Optional[BoardConfig] = None,
                 now: float = 0.0, torque_log_size: int = 0) -> None:
        self.plant = plant if plant is not None else SingleRobotPlant(contract_v1("A"))
        self.config = config or BoardConfig()
        self.watchdog_timeout = self.config.watchdog_timeout
        self.torque_limit = self.config.torque_limit
        self.telemetry_period = self.config.telemetry_period
        self._boot = now
        self._t = now
        self._mode = proto.CommandMode.TORQUE
        self._command = (0.0, 0.0)
        self._last_command_time: Optional[float] = None
        self.watchdog_tripped = True  # at boot no command has been received: motors are off
        self.estop = False
        self._saturated = False
        self._rx_error = False
        self._ack_seq = 0
        self._wheel_speed = np.zeros(2)
        self.applied_torque = np.zeros(2)
        self.last_telemetry_time = -math.inf
        self.watchdog_trips = 0
        self.watchdog_trip_times: List[float] = []  # board seconds at which the watchdog zeroed the torque
        self.commands_accepted = 0
        self.unexpected_messages = 0
        self.rx_sequence = proto.SequenceTracker()
        self.torque_log: Deque[TorqueSegment] = collections.deque(maxlen=torque_log_size or None)
        self._log_torque = torque_log_size > 0

    # -- time ----------------------------------------------------------------------------------------------

    def board_time_us(self, now: float) -> int:
        return int((now - self._boot) * 1e6) % proto.BOARD_TIME_MODULO

    def _torque_now(self) -> np.ndarray:
        if self.watchdog_tripped or self.estop:
            return np.zeros(2)
        if self._mode == proto.CommandMode.TORQUE:
            return np.array(self._command)
        m = self.config.motor
        tau = np.array([m.torque_for_duty(self._command[0], float(self._wheel_speed[0])),
                        m.torque_for_duty(self._command[1], float(self._wheel_speed[1]))])
        return np.clip(tau, -self.torque_limit, self.torque_limit)

    def advance(self, now: float) -> None:
        """Integrate the plant up to ``now``, tripping the watchdog exactly at its deadline."""
        while self._t < now:
            end = min(now, self._t + self.CHUNK)
            deadline = None
            if not self.watchdog_tripped and self._last_command_time is not None:
                deadline = self._last_command_time + self.watchdog_timeout
                if deadline <= self._t:
                    self._trip(self._t)
                    deadline = None
                elif deadline < end:
                    end = deadline
            tau = self._torque_now()
            self.applied_torque = tau
            before = self.plant.wheel_angles()
            dt = end - self._t
            self.plant.step(tau, dt)
            if dt > 0:
                self._wheel_speed = (self.plant.wheel_angles() - before) / dt
            if self._log_torque and (tau[0] != 0.0 or tau[1] != 0.0):
                self.torque_log.append((self._t, end, float(tau[0]), float(tau[1])))
            self._t = end
            if deadline is not None and end >= deadline:
                self._trip(deadline)

    def _trip(self, at: float) -> None:
        self.watchdog_tripped = True
        self.watchdog_trips += 1
        self.watchdog_trip_times.append(at)
        self.applied_torque = np.zeros(2)

    # -- messages ------------------------------------------------------------------------------------------

    def note_rx_error(self) -> None:
        self._rx_error = True

    def handle(self, frame: proto.Frame, now: float) -> List[proto.Message]:
        """Act on one received frame at ``now``; return the replies to send, in order."""
        self.advance(now)
        self.rx_sequence.observe(frame.seq)
        msg = frame.message
        if isinstance(msg, proto.WheelCommand):
            limit = self.torque_limit if msg.mode == proto.CommandMode.TORQUE else 1.0
            right = max(-limit, min(limit, msg.right))
            left = max(-limit, min(limit, msg.left))
            self._saturated = (right, left) != (msg.right, msg.left)
            self._mode, self._command = msg.mode, (right, left)
            self._last_command_time = now
            self.watchdog_tripped = False
            self._ack_seq = frame.seq
            self.commands_accepted += 1
            return [self.telemetry(now)]
        if isinstance(msg, proto.Heartbeat):
            return [proto.HeartbeatReply(nonce=msg.nonce, board_time_us=self.board_time_us(now))]
        if isinstance(msg, proto.EmergencyStop):
            self.estop = msg.engage
            return [self.telemetry(now)]
        if isinstance(msg, (proto.ParamSet, proto.ParamGet)):
            return [self._param(frame.seq, msg)]
        self.unexpected_messages += 1  # a board→host message sent to the board: ignore it, as firmware would
        return []

    def _param_value(self, param: int) -> Optional[float]:
        return {
            proto.Param.WATCHDOG_TIMEOUT_MS: self.watchdog_timeout * 1e3,
            proto.Param.TORQUE_LIMIT_NM: self.torque_limit,
            proto.Param.TELEMETRY_PERIOD_MS: self.telemetry_period * 1e3,
            proto.Param.PROTOCOL_VERSION: float(proto.PROTOCOL_VERSION),
        }.get(param)

    def _param(self, seq: int, msg: Any) -> proto.ParamAck:
        current = self._param_value(msg.param)
        if current is None:
            return proto.ParamAck(seq, msg.param, proto.ParamResult.UNKNOWN_PARAM, 0.0)
        if isinstance(msg, proto.ParamGet):
            return proto.ParamAck(seq, msg.param, proto.ParamResult.OK, current)
        if msg.param not in _PARAM_RANGES:
            return proto.ParamAck(seq, msg.param, proto.ParamResult.READ_ONLY, current)
        lo, hi = _PARAM_RANGES[proto.Param(msg.param)]
        if not lo <= msg.value <= hi:
            return proto.ParamAck(seq, msg.param, proto.ParamResult.OUT_OF_RANGE, current)
        if msg.param == proto.Param.WATCHDOG_TIMEOUT_MS:
            self.watchdog_timeout = msg.value / 1e3
        elif msg.param == proto.Param.TORQUE_LIMIT_NM:
            self.torque_limit = msg.value
        else:
            self.telemetry_period = msg.value / 1e3
        return proto.ParamAck(seq, msg.param, proto.ParamResult.OK, self._param_value(msg.param))

    def status(self) -> proto.StatusFlag:
        s = proto.StatusFlag(0)
        if self.watchdog_tripped:
            s |= proto.StatusFlag.WATCHDOG
        if self.estop:
            s |= proto.StatusFlag.EMERGENCY_STOP
        if self._rx_error:
            s |= proto.StatusFlag.RX_ERROR
        if self._saturated:
            s |= proto.StatusFlag.SATURATED
        return s

    def telemetry(self, now: float) -> proto.Telemetry:
        self.advance(now)
        ticks = np.floor(self.plant.wheel_angles() * (proto.ENCODER_TICKS_PER_REV / (2 * math.pi)))
        wrap = lambda x: int((int(x) + (1 << 31)) % (1 << 32) - (1 << 31))  # noqa: E731 - firmware's int32 wrap
        t = proto.Telemetry(
            board_time_us=self.board_time_us(now), ack_seq=self._ack_seq, status=self.status(),
            encoder_right=wrap(ticks[0]), encoder_left=wrap(ticks[1]),
            yaw_rate=float(self.plant.yaw_rate()), acceleration=float(self.plant.acceleration()),
        )
        self._rx_error = False
        self.last_telemetry_time = now
        return t

    def idle_telemetry_due(self, now: float) -> bool:
        return now - self.last_telemetry_time >= self.telemetry_period


# ---------------------------------------------------------------------------------------------- faults


@dataclass(frozen=True)
class FaultConfig:
    """Faults the emulator injects. Byte rates are probabilities per byte; ``direction`` picks the stream(s)."""

    bit_flip_rate: float = 0.0  # flip one random bit of a byte
    drop_rate: float = 0.0  # lose a byte
    duplicate_rate: float = 0.0  # send a byte twice
    delay_rate: float = 0.0  # probability per outgoing frame of holding it (and all after it) back
    delay: float = 0.005  # s
    pause_at: Optional[float] = None  # s after start: go silent both ways (the board keeps running)
    pause_for: float = 0.2  # s
    disconnect_at: Optional[float] = None  # s after start: unplug the port, plug it back after disconnect_for
    disconnect_for: float = 0.5  # s
    direction: str = "both"  # "tx" (board → host), "rx" (host → board) or "both"
    seed: int = 0

    def __post_init__(self) -> None:
        for name in ("bit_flip_rate", "drop_rate", "duplicate_rate", "delay_rate"):
            _check_range(name, getattr(self, name), 0.0, 1.0)
        for name in ("delay", "pause_for", "disconnect_for"):
            _check_range(name, getattr(self, name), 0.0, 3600.0)
        for name in ("pause_at", "disconnect_at"):
            if getattr(self, name) is not None:
                _check_range(name, getattr(self, name), 0.0, 1e9)
        if self.direction not in ("tx", "rx", "both"):
            raise ValueError(f"direction must be 'tx', 'rx' or 'both', got {self.direction!r}")
        if isinstance(self.seed, bool) or not isinstance(self.seed, int):
            raise ValueError(f"seed must be an int, got {self.seed!r}")

    @property
    def corrupts_bytes(self) -> bool:
        return self.bit_flip_rate > 0 or self.drop_rate > 0 or self.duplicate_rate > 0


class _ByteFaults:
    def __init__(self, config: FaultConfig, rng: random.Random) -> None:
        self.c = config
        self.rng = rng
        self.bits_flipped = 0
        self.bytes_dropped = 0
        self.bytes_duplicated = 0

    def apply(self, data: bytes) -> bytes:
        c, rng = self.c, self.rng
        if not c.corrupts_bytes:
            return data
        out = bytearray()
        for b in data:
            r = rng.random()
            if r < c.drop_rate:
                self.bytes_dropped += 1
                continue
            r -= c.drop_rate
            if r < c.bit_flip_rate:
                b ^= 1 << rng.randrange(8)
                self.bits_flipped += 1
            elif r - c.bit_flip_rate < c.duplicate_rate:
                out.append(b)
                self.bytes_duplicated += 1
            out.append(b)
        return bytes(out)


# ---------------------------------------------------------------------------------------------- ports


class PtyPort:
    """A pseudo-terminal whose slave end the host opens as a serial port.

    The emulator keeps its own handle on the slave so the master never sees EIO while no host is attached.
    ``link_path`` is a symlink kept pointing at the current slave, like ``/dev/serial/by-id/...`` for a real
    board: an unplug removes it and closes the master (the host's reads then fail exactly as on a USB unplug),
    a replug makes a new pty and points the link at it.
    """

    def __init__(self, link_path: Optional[str] = None) -> None:
        self.link_path = link_path
        self.master: Optional[int] = None
        self._slave: Optional[int] = None
        self.path: Optional[str] = None
        self.plug()

    @property
    def url(self) -> str:
        return self.link_path or self.path or ""

    def plug(self) -> None:
        master, slave = os.openpty()
        tty.setraw(slave)  # no echo, no CR/LF translation: the line discipline must not touch our bytes
        os.set_blocking(master, False)
        self.master, self._slave, self.path = master, slave, os.ttyname(slave)
        if self.link_path:
            tmp = f"{self.link_path}.{os.getpid()}.tmp"
            if os.path.lexists(tmp):
                os.unlink(tmp)
            os.symlink(self.path, tmp)
            os.replace(tmp, self.link_path)  # atomic: a host never sees a half-made link

    def unplug(self) -> None:
        if self.link_path and os.path.lexists(self.link_path):
            os.unlink(self.link_path)
        for fd in (self.master, self._slave):
            if fd is not None:
                os.close(fd)
        self.master = self._slave = None

    close = unplug

    @property
    def connected(self) -> bool:
        return self.master is not None

    def fileno(self) -> Optional[int]:
        return self.master

    def read(self) -> bytes:
        try:
            return os.read(self.master, 4096)
        except OSError as exc:
            if exc.errno in (errno.EAGAIN, errno.EWOULDBLOCK, errno.EIO):
                return b""
            raise

    def write(self, data: bytes) -> int:
        try:
            return os.write(self.master, data)
        except OSError as exc:
            if exc.errno in (errno.EAGAIN, errno.EWOULDBLOCK, errno.EIO):
                return 0
            raise


class TcpPort:
    """A TCP listener on ``host:port`` for one host at a time (``socket://host:port`` in pyserial)."""

    def __init__(self, host: str = "127.0.0.1", port: int = 0) -> None:
        self.host = host
        self.port = port
        self._listener: Optional[socket.socket] = None
        self._client: Optional[socket.socket] = None
        self.plug()

    @property
    def url(self) -> str:
        return f"socket://{self.host}:{self.port}"

    @property
    def path(self) -> str:
        return self.url

    def plug(self) -> None:
        s = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        s.bind((self.host, self.port))
        s.listen(1)
        s.setblocking(False)
        self.port = s.getsockname()[1]  # keep the port across replugs, even when 0 asked for any
        self._listener = s

    def unplug(self) -> None:
        for s in (self._client, self._listener):
            if s is not None:
                s.close()
        self._client = self._listener = None

    close = unplug

    @property
    def connected(self) -> bool:
        return self._listener is not None

    def fileno(self) -> Optional[int]:
        if self._client is not None:
            return self._client.fileno()
        return self._listener.fileno() if self._listener is not None else None

    def read(self) -> bytes:
        if self._client is None:
            if self._listener is None:
                return b""
            try:
                client, _ = self._listener.accept()
            except (BlockingIOError, InterruptedError):
                return b""
            client.setblocking(False)
            client.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)  # 33-byte frames must not wait
            self._client = client
            return b""
        try:
            data = self._client.recv(4096)
        except (BlockingIOError, InterruptedError):
            return b""
        except OSError:
            data = b""
        if not data:  # host went away: wait for the next one
            self._client.close()
            self._client = None
        return data

    def write(self, data: bytes) -> int:
        if self._client is None:
            return len(data)  # nobody listening: the bytes are gone, as on an unconnected UART
        try:
            return self._client.send(data)
        except (BlockingIOError, InterruptedError):
            return 0
        except OSError:
            self._client.close()
            self._client = None
            return len(data)


# ---------------------------------------------------------------------------------------------- emulator


class Stm32Emulator:
    """The emulated board on a port: a loop that reads, hands frames to :class:`EmulatedBoard`, and writes.

    Use ``start()``/``stop()`` (a background thread, or as a context manager) or ``run()`` in the foreground.
    ``unplug()``, ``replug()`` and ``pause()`` may be called from any thread.
    """

    TX_BUFFER_LIMIT = 4096  # bytes; beyond this the host is not reading and whole new frames are dropped

    def __init__(self, port: Any, board: Optional[EmulatedBoard] = None, faults: Optional[FaultConfig] = None,
                 record_tx: Optional[str] = None, clock: Callable[[], float] = time.monotonic) -> None:
        self.port = port
        self.clock = clock
        self.board = board if board is not None else EmulatedBoard(now=clock())
        self.faults = faults or FaultConfig()
        rng = random.Random(self.faults.seed)
        self._tx_faults = _ByteFaults(self.faults, rng) if self.faults.direction in ("tx", "both") else None
        self._rx_faults = _ByteFaults(self.faults, rng) if self.faults.direction in ("rx", "both") else None
        self._rng = rng
        self.deframer = proto.Deframer()
        self.encoder = proto.FrameEncoder()
        self._record = open(record_tx, "wb") if record_tx else None
        self._out = bytearray()
        self._delayed: Deque[Tuple[float, bytes]] = collections.deque()
        self._release_floor = 0.0
        self._lock = threading.Lock()
        self._requests: Deque[Tuple[str, float]] = collections.deque()
        self._wake_r, self._wake_w = os.pipe()
        os.set_blocking(self._wake_w, False)
        self._stop = threading.Event()
        self._thread: Optional[threading.Thread] = None
        self._paused_until = -math.inf
        self._replug_at: Optional[float] = None
        self._start_time: Optional[float] = None
        self._pause_done = self._disconnect_done = False
        self.tx_frames = 0
        self.tx_frames_dropped = 0
        self.frames_delayed = 0
        self.unplugs = 0
        self.pauses = 0

    # -- control from other threads ------------------------------------------------------------------------

    def _request(self, what: str, arg: float = 0.0) -> None:
        self._requests.append((what, arg))
        try:
            os.write(self._wake_w, b"x")
        except BlockingIOError:
            pass

    def unplug(self, duration: Optional[float] = None) -> None:
        """Pull the lead; with ``duration``, plug it back in after that many seconds."""
        self._request("unplug", -1.0 if duration is None else duration)

    def replug(self) -> None:
        self._request("replug")

    def pause(self, duration: float) -> None:
        """Go silent both ways for ``duration`` s while the board (and its watchdog) keeps running."""
        self._request("pause", duration)

    def call(self, fn: Callable[["EmulatedBoard"], Any]) -> Any:
        """Run ``fn(board)`` under the emulator's lock (to read the board's state safely from a test)."""
        with self._lock:
            return fn(self.board)

    # -- loop ----------------------------------------------------------------------------------------------

    def start(self) -> "Stm32Emulator":
        self._thread = threading.Thread(target=self.run, name="stm32-emulator", daemon=True)
        self._thread.start()
        return self

    def stop(self) -> None:
        self._stop.set()
        self._request("stop")
        if self._thread is not None:
            self._thread.join(timeout=5)
            self._thread = None

    def __enter__(self) -> "Stm32Emulator":
        return self.start()

    def __exit__(self, *exc: Any) -> None:
        self.stop()
        self.close()

    def close(self) -> None:
        self.port.close()
        if self._record is not None:
            self._record.close()
            self._record = None
        for fd in (self._wake_r, self._wake_w):
            try:
                os.close(fd)
            except OSError:
                pass
        self._wake_r = self._wake_w = -1

    def run(self, duration: Optional[float] = None) -> None:
        now = self.clock()
        self._start_time = now
        end = now + duration if duration is not None else math.inf
        while not self._stop.is_set() and self.clock() < end:
            self._iterate()

    def _iterate(self) -> None:
        now = self.clock()
        timeout = max(0.0, min(self.board.last_telemetry_time + self.board.telemetry_period - now,
                               self._delayed[0][0] - now if self._delayed else math.inf, 0.05))
        fds = [self._wake_r]
        fd = self.port.fileno() if self.port.connected else None
        if fd is not None:
            fds.append(fd)
        wfds = [fd] if (fd is not None and self._out) else []
        try:
            readable, _, _ = select.select(fds, wfds, [], timeout)  # writable: _flush tries anyway
        except (OSError, ValueError):  # the port fd was closed under us by an unplug
            readable = []
        now = self.clock()
        with self._lock:
            if self._wake_r in readable:
                os.read(self._wake_r, 4096)
            self._service_requests(now)
            self._scheduled_faults(now)
            silent = now < self._paused_until
            if fd is not None and fd in readable and self.port.connected:
                data = self.port.read()
                if data and not silent:
                    self._receive(data, now)
            self.board.advance(now)
            if not silent and self.port.connected and self.board.idle_telemetry_due(now):
                self._send(self.board.telemetry(now), now)
            self._release_delayed(now)
            self._flush()

    def _receive(self, data: bytes, now: float) -> None:
        if self._rx_faults is not None:
            data = self._rx_faults.apply(data)
        before = self.deframer.resyncs
        frames = self.deframer.feed(data)
        if self.deframer.resyncs != before:
            self.board.note_rx_error()
        for frame in frames:
            for reply in self.board.handle(frame, now):
                self._send(reply, now)

    def _send(self, message: proto.Message, now: float) -> None:
        _, wire = self.encoder.encode(message)
        self.tx_frames += 1
        if self._record is not None:
            self._record.write(wire)
        if self._tx_faults is not None:
            wire = self._tx_faults.apply(wire)
        release = now
        if self.faults.delay_rate > 0 and self._rng.random() < self.faults.delay_rate:
            release = now + self.faults.delay
            self.frames_delayed += 1
        release = max(release, self._release_floor)  # a UART never reorders: later frames wait behind it
        self._release_floor = release
        if release > now or self._delayed:
            self._delayed.append((release, wire))
        else:
            self._queue(wire)

    def _release_delayed(self, now: float) -> None:
        while self._delayed and self._delayed[0][0] <= now:
            self._queue(self._delayed.popleft()[1])

    def _queue(self, wire: bytes) -> None:
        if not self.port.connected or len(self._out) + len(wire) > self.TX_BUFFER_LIMIT:
            self.tx_frames_dropped += 1  # whole frames only, never a torn one (firmware obligation 3)
            return
        self._out += wire

    def _flush(self) -> None:
        if self._out and self.port.connected:
            n = self.port.write(bytes(self._out))
            del self._out[:n]

    def _service_requests(self, now: float) -> None:
        while self._requests:
            what, arg = self._requests.popleft()
            if what == "unplug":
                self._do_unplug(now, None if arg < 0 else arg)
            elif what == "replug":
                self._do_replug()
            elif what == "pause":
                self._paused_until = now + arg
                self.pauses += 1
        if self._replug_at is not None and now >= self._replug_at:
            self._do_replug()

    def _scheduled_faults(self, now: float) -> None:
        elapsed = now - (self._start_time if self._start_time is not None else now)
        f = self.faults
        if f.pause_at is not None and not self._pause_done and elapsed >= f.pause_at:
            self._pause_done = True
            self._paused_until = now + f.pause_for
            self.pauses += 1
        if f.disconnect_at is not None and not self._disconnect_done and elapsed >= f.disconnect_at:
            self._disconnect_done = True
            self._do_unplug(now, f.disconnect_for)

    def _do_unplug(self, now: float, duration: Optional[float]) -> None:
        if self.port.connected:
            self.port.unplug()
            self.unplugs += 1
        self._out.clear()
        self._delayed.clear()
        self._replug_at = None if duration is None else now + duration

    def _do_replug(self) -> None:
        self._replug_at = None
        if not self.port.connected:
            self.port.plug()
            self.deframer.discard_partial()  # half a frame from before the unplug is not a line error
            self.board.rx_sequence.reset()  # the host's frames during the outage are not transmission losses

    # -- report --------------------------------------------------------------------------------------------

    def stats(self) -> Dict[str, Any]:
        with self._lock:
            b = self.board
            out: Dict[str, Any] = {
                "rx_" + k: v for k, v in self.deframer.counters().items()
            }
            out.update({
                "rx_sequence_lost": b.rx_sequence.lost, "rx_out_of_order": b.rx_sequence.out_of_order,
                "commands_accepted": b.commands_accepted, "watchdog_trips": b.watchdog_trips,
                "tx_frames": self.tx_frames, "tx_frames_dropped": self.tx_frames_dropped,
                "frames_delayed": self.frames_delayed, "unplugs": self.unplugs, "pauses": self.pauses,
            })
            for name, faults in (("tx", self._tx_faults), ("rx", self._rx_faults)):
                if faults is not None:
                    out.update({f"{name}_bits_flipped": faults.bits_flipped, f"{name}_bytes_dropped": faults.bytes_dropped,
                                f"{name}_bytes_duplicated": faults.bytes_duplicated})
            return out


def run_emulator(*, tcp: Optional[str] = None, link: Optional[str] = None, duration: Optional[float] = None,
                 plant: Optional[EmulatedPlant] = None, config: Optional[BoardConfig] = None,
                 faults: Optional[FaultConfig] = None, record_tx: Optional[str] = None,
                 stats_json: Optional[str] = None, announce: Callable[[str], None] = print) -> Dict[str, Any]:
    """Run the emulator in the foreground until ``duration`` (s) elapses or Ctrl-C; return its counters.

    ``tcp="host:port"`` listens on TCP; otherwise a pseudo-terminal is opened (``link`` = a stable symlink to it).
    """
    if tcp is not None:
        host, _, port_text = tcp.rpartition(":")
        try:
            port_number = int(port_text)
        except ValueError:
            raise ValueError(f"tcp must be 'host:port', got {tcp!r}") from None
        port: Any = TcpPort(host or "127.0.0.1", port_number)
    else:
        port = PtyPort(link)
    emulator = Stm32Emulator(port, EmulatedBoard(plant, config, now=time.monotonic()), faults, record_tx)
    where = port.path if tcp is None else port.url
    suffix = f" (link {link})" if link and tcp is None else ""
    announce(f"STM32 emulator on {where}{suffix}; open it with RobotLink({port.url!r})")
    try:
        emulator.run(duration)
    except KeyboardInterrupt:
        pass
    finally:
        stats = emulator.stats()
        emulator.close()
        if stats_json:
            with open(stats_json, "w", encoding="utf-8") as fh:
                json.dump(stats, fh, indent=2, sort_keys=True)
    return stats


# ---------------------------------------------------------------------------------------------- CLI


def add_arguments(parser: argparse.ArgumentParser) -> argparse.ArgumentParser:
    """Options of ``afdsc emulate`` (also ``python -m afdsc.emulator``)."""
    where = parser.add_mutually_exclusive_group()
    where.add_argument("--tcp", metavar="HOST:PORT", help="listen on TCP instead of a pseudo-terminal")
    where.add_argument("--link", metavar="PATH", help="keep a symlink at PATH pointing at the pty (stable name)")
    parser.add_argument("--duration", type=float, default=None, help="stop after this many seconds (default: Ctrl-C)")
    parser.add_argument("--watchdog-ms", type=float, default=100.0, help="command watchdog timeout (default 100)")
    parser.add_argument("--telemetry-ms", type=float, default=10.0, help="idle telemetry period (default 10)")
    parser.add_argument("--torque-limit", type=float, default=10.0, help="per-wheel torque limit, N·m (default 10)")
    parser.add_argument("--case", choices=("A", "B", "B50"), default="A",
                        help="the plant behind the board: contract v1's case A (10 kg), B (30 kg) or B50 (50 kg)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the plant's IMU noise (default 0)")
    f = parser.add_argument_group("fault injection")
    f.add_argument("--flip-rate", type=float, default=0.0, help="probability per byte of one flipped bit")
    f.add_argument("--drop-rate", type=float, default=0.0, help="probability per byte of losing it")
    f.add_argument("--dup-rate", type=float, default=0.0, help="probability per byte of sending it twice")
    f.add_argument("--delay-rate", type=float, default=0.0, help="probability per frame of a delay")
    f.add_argument("--delay-ms", type=float, default=5.0, help="length of an injected delay (default 5)")
    f.add_argument("--pause-at", type=float, default=None, help="go silent at this time (s)")
    f.add_argument("--pause-for", type=float, default=0.2, help="... for this long (s, default 0.2)")
    f.add_argument("--disconnect-at", type=float, default=None, help="unplug the port at this time (s)")
    f.add_argument("--disconnect-for", type=float, default=0.5, help="... and replug after this long (s)")
    f.add_argument("--fault-direction", choices=("tx", "rx", "both"), default="both")
    f.add_argument("--fault-seed", type=int, default=0)
    parser.add_argument("--realtime-priority", type=int, default=None, metavar="N",
                        help="run under SCHED_FIFO priority N (1..99), as firmware is never descheduled")
    parser.add_argument("--record-tx", metavar="FILE", help="write every frame sent, before faults, to FILE")
    parser.add_argument("--stats-json", metavar="FILE", help="write the counters to FILE on exit")
    return parser


def main(args: argparse.Namespace) -> int:
    """Entry of ``afdsc emulate``: build the configuration from ``args`` and run until done."""
    try:
        config = BoardConfig(watchdog_timeout=args.watchdog_ms / 1e3, torque_limit=args.torque_limit,
                             telemetry_period=args.telemetry_ms / 1e3)
        faults = FaultConfig(
            bit_flip_rate=args.flip_rate, drop_rate=args.drop_rate, duplicate_rate=args.dup_rate,
            delay_rate=args.delay_rate, delay=args.delay_ms / 1e3, pause_at=args.pause_at, pause_for=args.pause_for,
            disconnect_at=args.disconnect_at, disconnect_for=args.disconnect_for, direction=args.fault_direction,
            seed=args.fault_seed,
        )
    except ValueError as exc:
        print(f"afdsc emulate: {exc}", file=sys.stderr)
        return 2
    if args.realtime_priority is not None:
        try:
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(args.realtime_priority))
        except (AttributeError, OSError, ValueError) as exc:
            print(f"afdsc emulate: no real-time priority ({exc}); running without", file=sys.stderr)
    announce = lambda line: print(line, flush=True)  # noqa: E731 - a script reading our stdout needs the path now
    plant = SingleRobotPlant(contract_v1(args.case), seed=args.seed)
    stats = run_emulator(tcp=args.tcp, link=args.link, duration=args.duration, plant=plant, config=config, faults=faults,
                         record_tx=args.record_tx, stats_json=args.stats_json, announce=announce)
    print(json.dumps(stats, sort_keys=True), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main(add_arguments(argparse.ArgumentParser(prog="python -m afdsc.emulator",
                                                        description=__doc__.splitlines()[0])).parse_args()))
