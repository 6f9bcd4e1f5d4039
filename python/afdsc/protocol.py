"""Binary protocol between the host (Jetson) and the STM32F407 motor board, version 1.

Floor 1: bytes in, messages out. Nothing here opens a port, starts a thread or reads a clock, so the
firmware writer, the emulator and the tests can all use it alone. ``docs/protocol.md`` is the byte-by-byte
description; this module is its reference implementation and the doc's test vectors are checked against it.

Wire format of one frame::

    0x00 | COBS( version | type | seq_lo | seq_hi | payload ... | crc_lo | crc_hi ) | 0x00

* All multi-byte fields are little-endian (the STM32's native order); floats are IEEE-754 binary32.
* The CRC is CRC-16/CCITT-FALSE (poly 0x1021, init 0xFFFF, no reflection, no final XOR; check value of
  ``b"123456789"`` is 0x29B1), computed by :func:`binascii.crc_hqx` over version..payload. The STM32F4's
  hardware CRC unit computes CRC-32/MPEG-2 over 32-bit words, which is a *different* CRC: firmware must use a
  software CRC-16 (a 256-entry table, ~1 µs per frame at 168 MHz).
* A zero byte goes *before* and *after* every frame: the leading one ends any garbage that preceded the frame,
  so the first frame after delimiter-free noise is not swallowed into the garbage chunk.
"""

from __future__ import annotations

import binascii
import enum
import math
import struct
from dataclasses import dataclass
from typing import Dict, List, Optional, Tuple, Type, Union

from cobs import cobs

PROTOCOL_VERSION = 1
DELIMITER = b"\x00"
HEADER = struct.Struct("<BBH")  # version, type, seq
CRC = struct.Struct("<H")
SEQ_MODULO = 1 << 16
ENCODER_TICKS_PER_REV = 12000
BOARD_TIME_MODULO = 1 << 32  # board_time_us wraps after ~71.6 min


class ProtocolError(Exception):
    """Malformed bytes on the link. The only exception that decoding untrusted input raises."""


class MessageType(enum.IntEnum):
    WHEEL_COMMAND = 0x01
    TELEMETRY = 0x02
    HEARTBEAT = 0x03
    HEARTBEAT_REPLY = 0x04
    PARAM_SET = 0x05
    PARAM_GET = 0x06
    PARAM_ACK = 0x07
    EMERGENCY_STOP = 0x08


class CommandMode(enum.IntEnum):
    TORQUE = 0  # values are wheel torques, N·m
    DUTY = 1  # values are PWM duty cycles in [-1, 1]; the board's motor model turns them into torque


class StatusFlag(enum.IntFlag):
    """Bits of ``Telemetry.status``."""

    WATCHDOG = 0x0001  # no valid wheel command within the watchdog timeout: torques are held at zero
    EMERGENCY_STOP = 0x0002  # an emergency stop is latched: wheel commands are ignored until released
    RX_ERROR = 0x0004  # the board discarded a corrupt frame since the previous telemetry
    SATURATED = 0x0008  # the last command was clipped to the torque / duty limit
    MOTOR_FAULT = 0x0010  # driver over-current or over-temperature (emulator: by fault injection)
    IMU_FAULT = 0x0020  # IMU read failed; yaw_rate / acceleration are not to be trusted


class Param(enum.IntEnum):
    """Parameter ids for PARAM_SET / PARAM_GET; values are always float32."""

    WATCHDOG_TIMEOUT_MS = 0x0001  # command watchdog, 1..1000 ms, default 100
    TORQUE_LIMIT_NM = 0x0002  # per-wheel torque saturation, 0..20 N·m, default 10
    TELEMETRY_PERIOD_MS = 0x0003  # idle telemetry period (telemetry also answers every command), 1..1000
    PROTOCOL_VERSION = 0x0004  # read-only


class ParamResult(enum.IntEnum):
    OK = 0
    UNKNOWN_PARAM = 1
    OUT_OF_RANGE = 2
    READ_ONLY = 3


def _check_int(name: str, value: object, lo: int, hi: int) -> None:
    if isinstance(value, bool) or not isinstance(value, int):
        raise ValueError(f"{name} must be an int, got {value!r}")
    if not lo <= value <= hi:
        raise ValueError(f"{name} must be in [{lo}, {hi}], got {value}")


def _check_finite(name: str, value: object) -> None:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ValueError(f"{name} must be a real number, got {value!r}")
    if not math.isfinite(value):
        raise ValueError(f"{name} must be finite, got {value}")


def _check_float(name: str, value: object) -> None:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ValueError(f"{name} must be a real number, got {value!r}")


def _f32(x: float) -> float:
    """Round to binary32, so that a message equals its own decode."""
    return struct.unpack("<f", struct.pack("<f", x))[0]


# ---------------------------------------------------------------------------------------------- messages


@dataclass(frozen=True)
class WheelCommand:
    """Host → board. ``right``/``left`` are N·m in TORQUE mode, duty in [-1, 1] in DUTY mode.

    Only a valid WheelCommand feeds the board's command watchdog (a heartbeat does not: a host whose control
    loop has died but whose link thread still runs must not keep the motors alive).
    """

    right: float
    left: float
    mode: CommandMode = CommandMode.TORQUE

    TYPE = MessageType.WHEEL_COMMAND
    LAYOUT = struct.Struct("<Bff")

    def __post_init__(self) -> None:
        _check_finite("right", self.right)
        _check_finite("left", self.left)
        try:
            object.__setattr__(self, "mode", CommandMode(self.mode))
        except ValueError:
            raise ValueError(f"mode must be one of {[m.value for m in CommandMode]}, got {self.mode!r}") from None
        if self.mode == CommandMode.DUTY and not (abs(self.right) <= 1.0 and abs(self.left) <= 1.0):
            raise ValueError(f"duty must be in [-1, 1], got right={self.right}, left={self.left}")
        object.__setattr__(self, "right", _f32(float(self.right)))
        object.__setattr__(self, "left", _f32(float(self.left)))

    def pack(self) -> bytes:
        return self.LAYOUT.pack(int(self.mode), self.right, self.left)

    @classmethod
    def unpack(cls, payload: bytes) -> "WheelCommand":
        mode, right, left = cls.LAYOUT.unpack(payload)
        return cls(right=right, left=left, mode=mode)


@dataclass(frozen=True)
class Telemetry:
    """Board → host: sent in answer to every accepted wheel command, and every TELEMETRY_PERIOD_MS when idle.

    ``ack_seq`` is the sequence number of the last wheel command the board accepted (the host measures the
    round trip from it). Encoder counts are cumulative signed 32-bit, 12000 ticks per wheel revolution,
    positive when the wheel drives the robot forward; they wrap modulo 2**32 (use :func:`encoder_delta`).
    """

    board_time_us: int
    ack_seq: int
    status: StatusFlag
    encoder_right: int
    encoder_left: int
    yaw_rate: float  # rad/s, counter-clockwise positive
    acceleration: float  # m/s², forward

    TYPE = MessageType.TELEMETRY
    LAYOUT = struct.Struct("<IHHiiff")

    def __post_init__(self) -> None:
        _check_int("board_time_us", self.board_time_us, 0, BOARD_TIME_MODULO - 1)
        _check_int("ack_seq", self.ack_seq, 0, SEQ_MODULO - 1)
        _check_int("status", int(self.status), 0, 0xFFFF)
        object.__setattr__(self, "status", StatusFlag(int(self.status)))
        _check_int("encoder_right", self.encoder_right, -(1 << 31), (1 << 31) - 1)
        _check_int("encoder_left", self.encoder_left, -(1 << 31), (1 << 31) - 1)
        # Non-finite IMU values are legal on the wire: a failing IMU is reported, not hidden.
        _check_float("yaw_rate", self.yaw_rate)
        _check_float("acceleration", self.acceleration)
        object.__setattr__(self, "yaw_rate", _f32(float(self.yaw_rate)))
        object.__setattr__(self, "acceleration", _f32(float(self.acceleration)))

    def pack(self) -> bytes:
        return self.LAYOUT.pack(
            self.board_time_us, self.ack_seq, int(self.status), self.encoder_right, self.encoder_left,
            self.yaw_rate, self.acceleration,
        )

    @classmethod
    def unpack(cls, payload: bytes) -> "Telemetry":
        return cls(*cls.LAYOUT.unpack(payload))

    def __eq__(self, other: object) -> bool:  # NaN-safe: compare the wire bytes
        return isinstance(other, Telemetry) and self.pack() == other.pack()

    def __hash__(self) -> int:
        return hash(self.pack())


@dataclass(frozen=True)
class Heartbeat:
    """Host → board. The board answers with HeartbeatReply carrying the same nonce (round-trip probe)."""

    nonce: int

    TYPE = MessageType.HEARTBEAT
    LAYOUT = struct.Struct("<I")

    def __post_init__(self) -> None:
        _check_int("nonce", self.nonce, 0, (1 << 32) - 1)

    def pack(self) -> bytes:
        return self.LAYOUT.pack(self.nonce)

    @classmethod
    def unpack(cls, payload: bytes) -> "Heartbeat":
        return cls(*cls.LAYOUT.unpack(payload))


@dataclass(frozen=True)
class HeartbeatReply:
    """Board → host, answers Heartbeat."""

    nonce: int
    board_time_us: int

    TYPE = MessageType.HEARTBEAT_REPLY
    LAYOUT = struct.Struct("<II")

    def __post_init__(self) -> None:
        _check_int("nonce", self.nonce, 0, (1 << 32) - 1)
        _check_int("board_time_us", self.board_time_us, 0, BOARD_TIME_MODULO - 1)

    def pack(self) -> bytes:
        return self.LAYOUT.pack(self.nonce, self.board_time_us)

    @classmethod
    def unpack(cls, payload: bytes) -> "HeartbeatReply":
        return cls(*cls.LAYOUT.unpack(payload))


@dataclass(frozen=True)
class ParamSet:
    """Host → board: set a parameter; the board answers with ParamAck."""

    param: int
    value: float

    TYPE = MessageType.PARAM_SET
    LAYOUT = struct.Struct("<Hf")

    def __post_init__(self) -> None:
        _check_int("param", self.param, 0, 0xFFFF)
        object.__setattr__(self, "param", int(self.param))
        _check_finite("value", self.value)
        object.__setattr__(self, "value", _f32(float(self.value)))

    def pack(self) -> bytes:
        return self.LAYOUT.pack(self.param, self.value)

    @classmethod
    def unpack(cls, payload: bytes) -> "ParamSet":
        return cls(*cls.LAYOUT.unpack(payload))


@dataclass(frozen=True)
class ParamGet:
    """Host → board: read a parameter; the board answers with ParamAck."""

    param: int

    TYPE = MessageType.PARAM_GET
    LAYOUT = struct.Struct("<H")

    def __post_init__(self) -> None:
        _check_int("param", self.param, 0, 0xFFFF)
        object.__setattr__(self, "param", int(self.param))

    def pack(self) -> bytes:
        return self.LAYOUT.pack(self.param)

    @classmethod
    def unpack(cls, payload: bytes) -> "ParamGet":
        return cls(*cls.LAYOUT.unpack(payload))


@dataclass(frozen=True)
class ParamAck:
    """Board → host: answer to ParamSet/ParamGet. ``value`` is the value now in force (unchanged on error)."""

    request_seq: int
    param: int
    result: ParamResult
    value: float

    TYPE = MessageType.PARAM_ACK
    LAYOUT = struct.Struct("<HHBf")

    def __post_init__(self) -> None:
        _check_int("request_seq", self.request_seq, 0, SEQ_MODULO - 1)
        _check_int("param", self.param, 0, 0xFFFF)
        object.__setattr__(self, "param", int(self.param))
        try:
            object.__setattr__(self, "result", ParamResult(self.result))
        except ValueError:
            raise ValueError(f"result must be one of {[r.value for r in ParamResult]}, got {self.result!r}") from None
        _check_float("value", self.value)
        object.__setattr__(self, "value", _f32(float(self.value)))

    def pack(self) -> bytes:
        return self.LAYOUT.pack(self.request_seq, self.param, int(self.result), self.value)

    @classmethod
    def unpack(cls, payload: bytes) -> "ParamAck":
        return cls(*cls.LAYOUT.unpack(payload))

    def __eq__(self, other: object) -> bool:  # NaN-safe
        return isinstance(other, ParamAck) and self.pack() == other.pack()

    def __hash__(self) -> int:
        return hash(self.pack())


@dataclass(frozen=True)
class EmergencyStop:
    """Host → board. ``engage=True`` latches zero torque (wheel commands are ignored and the EMERGENCY_STOP
    status bit is set) until an EmergencyStop with ``engage=False`` releases it. The board answers with an
    immediate Telemetry so the host sees the latch."""

    engage: bool = True

    TYPE = MessageType.EMERGENCY_STOP
    LAYOUT = struct.Struct("<B")

    def __post_init__(self) -> None:
        if not isinstance(self.engage, (bool, int)) or int(self.engage) not in (0, 1):
            raise ValueError(f"engage must be a bool, got {self.engage!r}")
        object.__setattr__(self, "engage", bool(self.engage))

    def pack(self) -> bytes:
        return self.LAYOUT.pack(int(self.engage))

    @classmethod
    def unpack(cls, payload: bytes) -> "EmergencyStop":
        (engage,) = cls.LAYOUT.unpack(payload)
        return cls(engage=engage)


Message = Union[WheelCommand, Telemetry, Heartbeat, HeartbeatReply, ParamSet, ParamGet, ParamAck, EmergencyStop]
MESSAGE_CLASSES: Dict[int, Type] = {
    cls.TYPE: cls
    for cls in (WheelCommand, Telemetry, Heartbeat, HeartbeatReply, ParamSet, ParamGet, ParamAck, EmergencyStop)
}
MAX_RAW_LEN = HEADER.size + max(c.LAYOUT.size for c in MESSAGE_CLASSES.values()) + CRC.size
# COBS adds at most one byte per 254; anything longer than this between two zeros cannot be a frame.
MAX_ENCODED_LEN = MAX_RAW_LEN + MAX_RAW_LEN // 254 + 1


@dataclass(frozen=True)
class Frame:
    """A decoded frame: the sender's sequence number and the message."""

    seq: int
    message: Message


# ---------------------------------------------------------------------------------------------- encode


def crc16(data: bytes) -> int:
    """CRC-16/CCITT-FALSE of ``data`` (check value 0x29B1 for b"123456789")."""
    return binascii.crc_hqx(data, 0xFFFF)


def encode_raw(message: Message, seq: int) -> bytes:
    """The unstuffed frame: header + payload + CRC (what the CRC and the COBS step see)."""
    if type(message) not in MESSAGE_CLASSES.values():
        raise ValueError(f"message must be one of the protocol's message classes, got {type(message).__name__}")
    _check_int("seq", seq, 0, SEQ_MODULO - 1)
    body = HEADER.pack(PROTOCOL_VERSION, int(message.TYPE), seq) + message.pack()
    return body + CRC.pack(crc16(body))


def encode_frame(message: Message, seq: int) -> bytes:
    """The bytes to put on the wire: 0x00, COBS-stuffed raw frame, 0x00."""
    return DELIMITER + cobs.encode(encode_raw(message, seq)) + DELIMITER


class FrameEncoder:
    """Numbers outgoing frames 0, 1, 2, ... modulo 2**16. Not thread-safe: one per writer, under its lock."""

    def __init__(self, first_seq: int = 0) -> None:
        _check_int("first_seq", first_seq, 0, SEQ_MODULO - 1)
        self.next_seq = first_seq

    def encode(self, message: Message) -> Tuple[int, bytes]:
        seq = self.next_seq
        wire = encode_frame(message, seq)  # raises before the counter moves if the message is bad
        self.next_seq = (seq + 1) % SEQ_MODULO
        return seq, wire


# ---------------------------------------------------------------------------------------------- decode


def decode_raw(raw: bytes) -> Frame:
    """Decode an unstuffed frame (header + payload + CRC). Raises ProtocolError only."""
    if len(raw) < HEADER.size + CRC.size:
        raise ProtocolError(f"frame too short: {len(raw)} bytes")
    body, (crc,) = raw[:-CRC.size], CRC.unpack(raw[-CRC.size:])
    if crc16(body) != crc:
        raise ProtocolError("CRC mismatch")
    version, mtype, seq = HEADER.unpack(body[:HEADER.size])
    if version != PROTOCOL_VERSION:
        raise ProtocolError(f"unsupported protocol version {version}")
    cls = MESSAGE_CLASSES.get(mtype)
    if cls is None:
        raise ProtocolError(f"unknown message type 0x{mtype:02x}")
    payload = body[HEADER.size:]
    if len(payload) != cls.LAYOUT.size:
        raise ProtocolError(f"{cls.__name__} payload must be {cls.LAYOUT.size} bytes, got {len(payload)}")
    try:
        message = cls.unpack(payload)
    except (ValueError, struct.error) as exc:  # e.g. a NaN torque or an unknown mode with a valid CRC
        raise ProtocolError(f"invalid {cls.__name__}: {exc}") from None
    return Frame(seq=seq, message=message)


def decode_frame(data: bytes) -> Frame:
    """Decode one COBS-stuffed frame, with or without its zero delimiters. Raises ProtocolError only."""
    if not isinstance(data, (bytes, bytearray, memoryview)):
        raise ProtocolError(f"expected bytes, got {type(data).__name__}")
    chunk = bytes(data).strip(DELIMITER)
    if DELIMITER in chunk:
        raise ProtocolError("more than one frame in input")
    if not chunk:
        raise ProtocolError("empty frame")
    try:
        raw = cobs.decode(chunk)
    except cobs.DecodeError as exc:
        raise ProtocolError(f"COBS decode failed: {exc}") from None
    return decode_raw(raw)


class Deframer:
    """Incremental decoder: feed it whatever the port returned, get back every intact frame.

    Never raises on bad input. It splits the stream at zero bytes; each non-empty chunk is COBS-decoded and
    checked, and a chunk that fails is thrown away and counted (that is a *resync*: the next zero byte is the
    next frame boundary). Empty chunks (the 0x00 0x00 between two frames) are skipped silently, since
    ``cobs.decode(b"")`` would return b"" without complaint. A chunk that grows past the longest possible
    frame is dropped at once (counted as an overflow) so garbage without zeros cannot grow the buffer.
    """

    def __init__(self) -> None:
        self._buf = bytearray()
        self._overflowing = False
        self.frames_ok = 0
        self.crc_errors = 0  # COBS-valid chunk whose CRC did not match
        self.decode_errors = 0  # chunk that was not valid COBS or too short to be a frame
        self.malformed = 0  # CRC matched but version / type / length / field values were wrong
        self.overflows = 0  # chunk longer than any frame
        self.resyncs = 0  # chunks thrown away, for any of the reasons above
        self.bytes_discarded = 0

    def feed(self, data: bytes) -> List[Frame]:
        if not isinstance(data, (bytes, bytearray)):
            data = bytes(data)
        frames: List[Frame] = []
        start = 0
        n = len(data)
        while start < n:
            end = data.find(0, start)
            if end < 0:
                self._append(data[start:])
                break
            self._append(data[start:end])
            frame = self._finish_chunk()
            if frame is not None:
                frames.append(frame)
            start = end + 1
        return frames

    def discard_partial(self) -> None:
        """Forget a half-received chunk without counting it (after a reconnection it is not a line error)."""
        self._buf.clear()
        self._overflowing = False

    def _append(self, part: bytes) -> None:
        if self._overflowing:
            self.bytes_discarded += len(part)
            return
        self._buf += part
        if len(self._buf) > MAX_ENCODED_LEN:
            self.overflows += 1
            self.resyncs += 1
            self.bytes_discarded += len(self._buf)
            self._buf.clear()
            self._overflowing = True

    def _finish_chunk(self) -> Optional[Frame]:
        if self._overflowing:
            self._overflowing = False
            return None
        if not self._buf:
            return None
        chunk = bytes(self._buf)
        self._buf.clear()
        try:
            raw = cobs.decode(chunk)
        except cobs.DecodeError:
            return self._reject(chunk, "decode_errors")
        if len(raw) < HEADER.size + CRC.size:
            return self._reject(chunk, "decode_errors")
        if crc16(raw[:-CRC.size]) != CRC.unpack(raw[-CRC.size:])[0]:
            return self._reject(chunk, "crc_errors")
        try:
            frame = decode_raw(raw)
        except ProtocolError:
            return self._reject(chunk, "malformed")
        self.frames_ok += 1
        return frame

    def _reject(self, chunk: bytes, counter: str) -> None:
        setattr(self, counter, getattr(self, counter) + 1)
        self.resyncs += 1
        self.bytes_discarded += len(chunk)
        return None

    def counters(self) -> Dict[str, int]:
        return {
            "frames_ok": self.frames_ok, "crc_errors": self.crc_errors, "decode_errors": self.decode_errors,
            "malformed": self.malformed, "overflows": self.overflows, "resyncs": self.resyncs,
            "bytes_discarded": self.bytes_discarded,
        }


class SequenceTracker:
    """Counts frames lost between two received sequence numbers (16-bit, wrapping).

    A jump forward of k means k-1 frames were lost. A jump "backwards" (more than half the range forward) is a
    duplicate or a reordering and is counted separately, never as a loss. :meth:`reset` after a reconnection,
    since frames sent while the cable was out are not transmission losses.
    """

    def __init__(self) -> None:
        self.last: Optional[int] = None
        self.lost = 0
        self.out_of_order = 0

    def observe(self, seq: int) -> int:
        """Record ``seq``; return how many frames were lost just before it."""
        if self.last is None:
            self.last = seq
            return 0
        step = (seq - self.last) % SEQ_MODULO
        if step == 0 or step > SEQ_MODULO // 2:
            self.out_of_order += 1
            return 0
        self.last = seq
        self.lost += step - 1
        return step - 1

    def reset(self) -> None:
        self.last = None


# ---------------------------------------------------------------------------------------------- helpers


def encoder_delta(new_count: int, old_count: int) -> int:
    """Ticks between two encoder readings, correct across the signed 32-bit wrap."""
    d = (new_count - old_count) % (1 << 32)
    return d - (1 << 32) if d >= (1 << 31) else d


def ticks_to_radians(ticks: int) -> float:
    return ticks * (2.0 * math.pi / ENCODER_TICKS_PER_REV)


@dataclass(frozen=True)
class MotorModel:
    """The board's DC-motor model that maps PWM duty to wheel torque (DUTY mode), per wheel.

    Armature: ``V = R i + k_e N ω_wheel`` with ``V = duty · V_bus``; wheel torque ``τ = k_t N i``, hence::

        τ(duty, ω) = k_t N (duty V_bus − k_e N ω) / R
        duty(τ, ω) = (τ R / (k_t N) + k_e N ω) / V_bus          (clipped to [-1, 1])

    Defaults: a 24 V brushed motor, k_t = k_e = 0.05 N·m/A (SI units make them equal), R = 1 Ω, gear N = 20:
    stall torque at the wheel 24 N·m, no-load wheel speed 24 rad/s (1.44 m/s with r = 0.06 m).
    Inductance and friction are neglected (electrical time constant ≪ 1 ms).
    """

    bus_voltage: float = 24.0
    torque_constant: float = 0.05  # k_t, N·m/A at the motor shaft
    back_emf_constant: float = 0.05  # k_e, V·s/rad at the motor shaft
    resistance: float = 1.0  # R, Ω
    gear_ratio: float = 20.0  # N, motor turns per wheel turn

    def __post_init__(self) -> None:
        for name in ("bus_voltage", "torque_constant", "back_emf_constant", "resistance", "gear_ratio"):
            value = getattr(self, name)
            _check_finite(name, value)
            if value <= 0:
                raise ValueError(f"{name} must be > 0, got {value}")

    def torque_for_duty(self, duty: float, wheel_speed: float) -> float:
        """Wheel torque (N·m) for a duty in [-1, 1] at wheel speed ``wheel_speed`` (rad/s)."""
        _check_finite("duty", duty)
        _check_finite("wheel_speed", wheel_speed)
        if abs(duty) > 1.0:
            raise ValueError(f"duty must be in [-1, 1], got {duty}")
        n = self.gear_ratio
        return self.torque_constant * n * (duty * self.bus_voltage - self.back_emf_constant * n * wheel_speed) / self.resistance

    def duty_for_torque(self, torque: float, wheel_speed: float) -> float:
        """Duty (clipped to [-1, 1]) that gives ``torque`` (N·m) at ``wheel_speed`` (rad/s)."""
        _check_finite("torque", torque)
        _check_finite("wheel_speed", wheel_speed)
        n = self.gear_ratio
        duty = (torque * self.resistance / (self.torque_constant * n) + self.back_emf_constant * n * wheel_speed) / self.bus_voltage
        return max(-1.0, min(1.0, duty))
