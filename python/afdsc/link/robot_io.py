"""The host's end of the STM32 link: :class:`RobotLink` over any pyserial URL.

Floor 2: this module owns the port, the reader thread and reconnection; every byte goes through
:mod:`afdsc.link.protocol`. What it promises the control loop:

* **Never blocks on input.** A reader thread does ``read(max(1, in_waiting))`` into the deframer and keeps the
  latest telemetry; the loop only reads a field. (pyserial's ``inter_byte_timeout`` does not end a read early, and
  ``PosixPollSerial`` misbehaves on a pty, hence this shape.)
* **Whole frames, one writer at a time.** Every frame is written under one lock, so an emergency stop from
  another thread (a UI, a signal handler: the lock is re-entrant) interleaves between frames, never inside one.
* **Host-side safety.** A wheel command sent while the telemetry is older than ``stale_after`` goes out as zero
  torque and is counted and logged; closing the link (normal exit, exception, Ctrl-C through ``with``, or the
  interpreter's exit via ``atexit``) sends a final emergency-stop frame.
* **Reconnection.** When the device disappears (a pty master closing looks exactly like a USB unplug: reads
  raise ``SerialException``, ``in_waiting`` raises ``OSError(EIO)``) the reader closes the port and reopens the
  same URL every ``reconnect_interval`` until it is back. Open ports by ``/dev/serial/by-id/...`` so that the
  name survives renumbering.
* **The board's version.** ``open()`` exchanges heartbeats with the board (docs/protocol.md §3.1) and raises a
  ``LinkError`` naming both versions if the board speaks another protocol version, or saying so if it does not
  answer at all.
* **A board that resets** (its clock goes backwards, or leaps ahead of ours) is accepted: sequence counting
  restarts, the parameters set through this link are sent again, ``stats().board_resets`` counts it and the
  telemetry carries a new ``board_epoch`` (its encoder counts restarted from zero).
"""

from __future__ import annotations

import atexit
import collections
import logging
import math
import threading
import time
import weakref
from typing import Any, Callable, Deque, Dict, List, Optional, Tuple

import serial

from afdsc.common import checks
from afdsc.common.realtime import set_realtime_priority
from afdsc.link import protocol as proto
from afdsc.link.port import LinkConfig, LinkError, open_port, write_all
from afdsc.link.protocol import ProtocolError
from afdsc.link.stats import BoardClock, LinkStats, TelemetrySample, _percentile

log = logging.getLogger(__name__)


_OPEN_LINKS: "weakref.WeakSet[RobotLink]" = weakref.WeakSet()


@atexit.register
def _close_open_links() -> None:
    """At interpreter exit, every link still open sends its final stop frame."""
    for link in list(_OPEN_LINKS):
        try:
            link.close()
        except Exception:  # exit must go on; the board's watchdog is the last line anyway
            log.exception("closing %s at exit failed", link.url)


class RobotLink:
    """The serial link to the motor board. ``with RobotLink("/dev/serial/by-id/...") as link: ...``.

    ``on_frame(frame, received_at)`` — if given — is called in the reader thread for every intact frame; it must
    be quick (it delays the next read).
    """

    def __init__(
        self,
        url: str,
        config: Optional[LinkConfig] = None,
        on_frame: Optional[Callable[[proto.Frame, float], None]] = None,
    ) -> None:
        if not isinstance(url, str) or not url:
            checks.fail("url", f"must be a non-empty pyserial port name or URL, got {url!r}")
        if config is not None and not isinstance(config, LinkConfig):
            checks.fail("config", f"must be a LinkConfig, got {type(config).__name__}")
        if on_frame is not None and not callable(on_frame):
            checks.fail("on_frame", f"must be callable, got {type(on_frame).__name__}")
        self.url = url
        self.config = config or LinkConfig()
        self.on_frame = on_frame
        self._ser: Optional[serial.SerialBase] = None
        self._write_lock = threading.RLock()  # re-entrant: an e-stop from a signal handler must not deadlock
        self._state_lock = threading.Lock()
        self._connected = threading.Event()
        self._stopping = threading.Event()
        self._thread: Optional[threading.Thread] = None
        self._encoder = proto.FrameEncoder()
        self._deframer = proto.Deframer()
        self._rx_seq = proto.SequenceTracker()
        self._latest: Optional[Tuple[proto.Telemetry, int, float, int]] = None
        self._pending_commands: Deque[Tuple[int, float]] = collections.deque(maxlen=4096)
        self._heartbeats: Dict[int, float] = {}
        self._next_nonce = 1
        self._param_waiters: Dict[int, Tuple[threading.Event, List[proto.ParamAck]]] = {}
        self._rtt: Deque[float] = collections.deque(maxlen=self.config.rtt_window)
        self._hb_rtt: Deque[float] = collections.deque(maxlen=self.config.rtt_window)
        self._stale = False
        self._closed = False
        self._n = collections.Counter()
        self._last_open_error: Optional[str] = None
        self._board_version: Optional[int] = None  # from the latest HeartbeatReply
        self._reply = threading.Event()  # a HeartbeatReply arrived
        self._mismatch_logged = False
        self._opened = False  # open() returned: the handshake (if any) is behind us
        self._board_clock = BoardClock()
        self._board_epoch = 0
        self._params: Dict[int, float] = {}  # set through this link and acknowledged: restored after a reset

    # -- lifecycle -----------------------------------------------------------------------------------------

    def open(self, wait: float = 2.0) -> "RobotLink":
        """Start the I/O thread, wait up to ``wait`` s for the port to open, then exchange heartbeats for up to
        ``config.handshake_timeout`` s to learn the board's protocol version. A LinkError says which failed: the
        port (missing, busy: the OS's words), a board that does not answer, or one that speaks another version.

        With ``wait=0`` it returns at once (no handshake) and the thread keeps trying in the background.
        """
        checks.check_non_negative("wait", wait)
        if self._closed:
            raise LinkError("this RobotLink was closed; make a new one")
        if self._thread is None:
            self._thread = threading.Thread(target=self._run, name=f"robot-link {self.url}", daemon=True)
            self._thread.start()
            _OPEN_LINKS.add(self)
        if wait > 0 and not self._connected.wait(wait):
            error = self._last_open_error
            self.close()
            busy = " (busy: another program holds it)" if error and "lock" in error else ""
            raise LinkError(f"could not open {self.url} within {wait:g} s" + (f": {error}{busy}" if error else ""))
        if wait > 0 and self.config.handshake_timeout is not None:
            try:
                self._handshake(self.config.handshake_timeout)
            except LinkError:
                self.close()
                raise
        self._opened = True
        return self

    def _handshake(self, timeout: float) -> None:
        """Heartbeats until the board answers with its protocol version (docs/protocol.md §3.1)."""
        deadline = time.perf_counter() + timeout
        sent = 0
        while True:
            if self._reply.is_set():
                if self._board_version != proto.PROTOCOL_VERSION:
                    raise LinkError(self._version_text(self._board_version))
                return
            # two frames of another version: a board of that version (one could be noise that passed its CRC)
            if self._deframer.version_mismatches >= 2:
                raise LinkError(self._version_text(self._deframer.peer_version))
            left = deadline - time.perf_counter()
            if left <= 0:
                if self._deframer.peer_version is not None:
                    raise LinkError(self._version_text(self._deframer.peer_version))
                raise LinkError(
                    f"no answer from the board on {self.url} within {timeout:g} s ({sent} heartbeats sent, "
                    f"{self._deframer.frames_ok} frames and {self._deframer.resyncs} unreadable chunks received): "
                    "is it powered, and running firmware that speaks the afdsc protocol?"
                )
            sent += self.send_heartbeat() is not None
            self._reply.wait(min(0.1, left))

    def _version_text(self, version: Optional[int]) -> str:
        return (
            f"the board on {self.url} speaks protocol version {version}; this host speaks version "
            f"{proto.PROTOCOL_VERSION} (docs/protocol.md: update the board's firmware, or use the afdsc release "
            f"that speaks version {version})"
        )

    def close(self) -> None:
        """Send the final stop frame (if configured and connected), stop the thread, close the port. Idempotent."""
        if self._closed:
            return
        self._closed = True
        _OPEN_LINKS.discard(self)
        if self.config.final_stop and self._ser is not None:
            self._write(proto.EmergencyStop(engage=True))
        self._stopping.set()
        ser = self._ser
        if ser is not None and hasattr(ser, "cancel_read"):
            try:
                ser.cancel_read()
            except Exception:  # cancel is a courtesy; the read times out anyway
                pass
        if self._thread is not None and self._thread is not threading.current_thread():
            self._thread.join(timeout=self.config.read_timeout * 4 + self.config.reconnect_interval + 1.0)
        self._drop_port()

    def __enter__(self) -> "RobotLink":
        return self.open()

    def __exit__(self, *exc: Any) -> None:
        self.close()

    @property
    def connected(self) -> bool:
        return self._connected.is_set()

    def wait_connected(self, timeout: float) -> bool:
        return self._connected.wait(timeout)

    # -- port ----------------------------------------------------------------------------------------------

    def _open_port(self) -> Optional[serial.SerialBase]:
        ser, error = open_port(self.url, self.config)
        if error is not None:
            log.debug("opening %s failed: %s", self.url, error)
            self._last_open_error = error
        return ser

    def _drop_port(self) -> None:
        with self._write_lock:
            ser, self._ser = self._ser, None
        self._connected.clear()
        if ser is not None:
            try:
                ser.close()
            except Exception:  # closing a vanished device may fail in any way; it is gone either way
                pass

    # -- reader thread -------------------------------------------------------------------------------------

    def _run(self) -> None:
        c = self.config
        if c.realtime_priority is not None:
            set_realtime_priority(c.realtime_priority)
        ever_connected = False
        next_heartbeat = time.perf_counter()
        while not self._stopping.is_set():
            ser = self._ser
            if ser is None:
                ser = self._open_port()
                if ser is None:
                    self._stopping.wait(c.reconnect_interval)
                    continue
                with self._write_lock:
                    if self._stopping.is_set():
                        ser.close()
                        break
                    self._ser = ser
                self._deframer.discard_partial()
                self._rx_seq.reset()  # frames sent while the lead was out are not transmission losses
                with self._state_lock:
                    self._pending_commands.clear()
                    self._heartbeats.clear()
                if ever_connected:
                    self._n["reconnects"] += 1
                    log.warning("link %s reconnected", self.url)
                    self.send_heartbeat()  # its reply names the version of whatever board is there now
                ever_connected = True
                self._connected.set()
            try:
                data = ser.read(max(1, ser.in_waiting))
            except (serial.SerialException, OSError, TypeError, AttributeError) as exc:
                # TypeError/AttributeError: pyserial's posix read after a concurrent close() sees fd None.
                if self._stopping.is_set():
                    break
                self._n["disconnects"] += 1
                log.warning("link %s lost: %s; reconnecting", self.url, exc)
                self._drop_port()
                self._stopping.wait(c.reconnect_interval)
                continue
            now = time.perf_counter()
            if data:
                self._n["bytes_received"] += len(data)
                for frame in self._deframer.feed(data):
                    self._dispatch(frame, now)
                # after open(): at open() the handshake raises the same words as a LinkError
                if self._deframer.version_mismatches and self._opened and not self._mismatch_logged:
                    self._mismatch_logged = True
                    log.error("link %s: %s", self.url, self._version_text(self._deframer.peer_version))
            if c.heartbeat_interval is not None and now >= next_heartbeat:
                self.send_heartbeat()
                next_heartbeat = now + c.heartbeat_interval

    def _dispatch(self, frame: proto.Frame, now: float) -> None:
        msg = frame.message
        if isinstance(msg, (proto.Telemetry, proto.HeartbeatReply)):
            self._watch_board_clock(msg.board_time_us, now)
        self._rx_seq.observe(frame.seq)
        if isinstance(msg, proto.Telemetry):
            self._n["telemetry_received"] += 1
            with self._state_lock:
                self._latest = (msg, frame.seq, now, self._board_epoch)
                self._ack(msg.ack_seq, now)
            if self._stale:
                self._stale = False
                log.warning("link %s: telemetry fresh again", self.url)
        elif isinstance(msg, proto.HeartbeatReply):
            with self._state_lock:
                sent = self._heartbeats.pop(msg.nonce, None)
            if sent is not None:
                self._hb_rtt.append(now - sent)
            self._board_version = msg.protocol_version
            self._reply.set()
            if msg.protocol_version != proto.PROTOCOL_VERSION and self._opened:
                self._n["version_mismatches"] += 1
                log.error("link %s: %s", self.url, self._version_text(msg.protocol_version))
        elif isinstance(msg, proto.ParamAck):
            with self._state_lock:
                waiter = self._param_waiters.get(msg.request_seq)
            if waiter is not None:
                waiter[1].append(msg)
                waiter[0].set()
        if self.on_frame is not None:
            try:
                self.on_frame(frame, now)
            except Exception:  # a faulty callback must not kill the reader (and with it the telemetry)
                self._n["callback_errors"] += 1
                log.exception("on_frame callback failed")

    def _watch_board_clock(self, board_us: int, now: float) -> None:
        """A board that reset counts from zero again (docs/protocol.md §2), and so must we."""
        last = self._board_clock.last
        if not self._board_clock.observe(board_us, now):
            return
        self._n["board_resets"] += 1
        self._rx_seq.reset()
        with self._state_lock:
            self._board_epoch = self._board_clock.epoch
            self._pending_commands.clear()  # the new firmware acknowledges none of them
            params = dict(self._params)
        for param, value in params.items():  # it booted with the defaults: give it back what we had set
            if self._write(proto.ParamSet(param=param, value=value)) is not None:
                self._n["params_restored"] += 1
        log.warning(
            "link %s: the board reset (its clock went from %.3f s to %.3f s); sequence counting restarted, "
            "%d parameters sent again",
            self.url,
            last[0] * 1e-6 if last else math.nan,
            board_us * 1e-6,
            len(params),
        )

    def _ack(self, ack_seq: int, now: float) -> None:
        """Pair a telemetry's ack_seq with the command it acknowledges (state lock held)."""
        pending = self._pending_commands
        while pending:
            seq, sent = pending[0]
            behind = (ack_seq - seq) % proto.SEQ_MODULO
            if behind >= proto.SEQ_MODULO // 2:  # the oldest pending command is newer than this ack
                return
            pending.popleft()
            if behind == 0:
                self._rtt.append(now - sent)
                return

    # -- writing -------------------------------------------------------------------------------------------

    def _write(
        self, message: proto.Message, before_write: Optional[Callable[[int, float], None]] = None
    ) -> Optional[int]:
        """Encode and write one whole frame under the writer lock; return its seq, or None if it did not go out."""
        with self._write_lock:
            ser = self._ser
            if ser is None:
                self._n["send_failures"] += 1
                return None
            seq, wire = self._encoder.encode(message)
            if before_write is not None:
                before_write(seq, time.perf_counter())
            try:
                written = write_all(ser, wire, self.config.write_timeout)
            except (serial.SerialException, OSError, TypeError, AttributeError) as exc:
                self._n["send_failures"] += 1
                log.debug("write to %s failed: %s", self.url, exc)
                return None
            self._n["bytes_sent"] += written
            if written < len(wire):
                # Half a frame may be on the line; the next frame's leading zero resyncs the board.
                self._n["send_failures"] += 1
                self._n["torn_frames"] += written > 0
                return None
            self._n["frames_sent"] += 1
            return seq

    def send_wheel_command(
        self, right: float, left: float, mode: proto.CommandMode = proto.CommandMode.TORQUE
    ) -> Optional[int]:
        """Send one wheel command; return its seq, or None if the port is down.

        If the latest telemetry is missing or older than ``stale_after``, zero is sent instead (the loop would
        be steering blind) and ``stats().stale_commands`` counts it.
        """
        command = proto.WheelCommand(right=right, left=left, mode=mode)  # ValueError naming right/left/mode
        if self.telemetry_age() > self.config.stale_after:
            self._n["stale_commands"] += 1
            if not self._stale:
                self._stale = True
                log.warning(
                    "link %s: telemetry older than %.0f ms, commanding zero", self.url, self.config.stale_after * 1e3
                )
            command = proto.WheelCommand(right=0.0, left=0.0, mode=mode)

        def remember(seq: int, t: float) -> None:
            with self._state_lock:
                self._pending_commands.append((seq, t))

        return self._write(command, remember)

    def emergency_stop(self) -> bool:
        """Latch the board's emergency stop. Safe from any thread, also while the control loop is busy."""
        return self._write(proto.EmergencyStop(engage=True)) is not None

    def release_emergency_stop(self) -> bool:
        return self._write(proto.EmergencyStop(engage=False)) is not None

    def send_heartbeat(self) -> Optional[int]:
        """Send a heartbeat; its echo's round trip goes into ``stats().heartbeat_rtt_median``. Returns the nonce."""
        with self._state_lock:
            nonce = self._next_nonce
            self._next_nonce = (nonce % 0xFFFFFFFF) + 1

        def remember(seq: int, t: float) -> None:
            with self._state_lock:
                if len(self._heartbeats) > 1024:
                    self._heartbeats.clear()  # unanswered ones: the board is gone or lossy
                self._heartbeats[nonce] = t

        return nonce if self._write(proto.Heartbeat(nonce=nonce), remember) is not None else None

    def _param_request(self, message: proto.Message, timeout: float) -> proto.ParamAck:
        checks.check_positive("timeout", timeout)
        event: threading.Event = threading.Event()
        box: List[proto.ParamAck] = []
        registered: List[int] = []

        def register(seq: int, t: float) -> None:
            with self._state_lock:
                self._param_waiters[seq] = (event, box)
            registered.append(seq)

        try:
            if self._write(message, register) is None:
                raise LinkError(f"{type(message).__name__} not sent: {self.url} is not connected")
            if not event.wait(timeout):
                raise LinkError(f"no ParamAck for {type(message).__name__} within {timeout} s")
            return box[0]
        finally:
            with self._state_lock:
                for seq in registered:
                    self._param_waiters.pop(seq, None)

    def set_param(self, param: int, value: float, timeout: float = 0.5) -> proto.ParamAck:
        """Set a board parameter and wait for its acknowledgement (check ``.result``). A value the board took is
        remembered and sent again if the board resets."""
        ack = self._param_request(proto.ParamSet(param=param, value=value), timeout)
        if ack.result == proto.ParamResult.OK:
            with self._state_lock:
                self._params[int(param)] = ack.value
        return ack

    def get_param(self, param: int, timeout: float = 0.5) -> proto.ParamAck:
        return self._param_request(proto.ParamGet(param=param), timeout)

    # -- reading state -------------------------------------------------------------------------------------

    def latest_telemetry(self) -> Optional[TelemetrySample]:
        with self._state_lock:
            latest = self._latest
        if latest is None:
            return None
        telemetry, seq, received_at, epoch = latest
        return TelemetrySample(telemetry, seq, received_at, time.perf_counter() - received_at, epoch)

    def telemetry_age(self) -> float:
        """Seconds since the latest telemetry arrived (infinity if none yet)."""
        with self._state_lock:
            latest = self._latest
        return math.inf if latest is None else time.perf_counter() - latest[2]

    @property
    def telemetry_stale(self) -> bool:
        return self.telemetry_age() > self.config.stale_after

    def rtt_samples(self) -> List[float]:
        """Every command → telemetry round trip kept (s), oldest first."""
        with self._state_lock:
            return list(self._rtt)

    def stats(self) -> LinkStats:
        d = self._deframer
        rtt = sorted(self.rtt_samples())
        hb = sorted(self._hb_rtt)
        n = self._n
        return LinkStats(
            frames_ok=d.frames_ok,
            crc_errors=d.crc_errors,
            decode_errors=d.decode_errors,
            malformed=d.malformed,
            version_mismatches=d.version_mismatches + n["version_mismatches"],
            peer_version=self._board_version if d.peer_version is None else d.peer_version,
            resyncs=d.resyncs,
            bytes_discarded=d.bytes_discarded,
            sequence_gaps=self._rx_seq.lost,
            out_of_order=self._rx_seq.out_of_order,
            telemetry_received=n["telemetry_received"],
            frames_sent=n["frames_sent"],
            send_failures=n["send_failures"],
            torn_frames=n["torn_frames"],
            bytes_received=n["bytes_received"],
            bytes_sent=n["bytes_sent"],
            disconnects=n["disconnects"],
            reconnects=n["reconnects"],
            stale_commands=n["stale_commands"],
            board_resets=n["board_resets"],
            params_restored=n["params_restored"],
            rtt_count=len(rtt),
            rtt_median=_percentile(rtt, 0.5),
            rtt_p99=_percentile(rtt, 0.99),
            heartbeat_rtt_median=_percentile(hb, 0.5),
        )


__all__ = ["LinkConfig", "LinkError", "ProtocolError", "RobotLink"]
