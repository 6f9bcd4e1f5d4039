"""Real-time scheduling of the threads that must keep their deadlines (the 1 kHz control loop, the link's
reader, the emulated board), the interpreter's GIL switch interval, and the other end: a process that may
run only on a core nobody else wants (the live view).

SCHED_FIFO needs root or CAP_SYS_NICE; where it is refused the thread stays in the normal class and the
caller is told (False), so a run goes on, with its scheduling stated in its summary.
"""

from __future__ import annotations

import logging
import os
import sys
from typing import Optional

log = logging.getLogger("afdsc.realtime")


def check_priority(name: str, priority: Optional[int]) -> None:
    """``priority`` must be None or an integer SCHED_FIFO priority in [1, 99]."""
    if priority is not None and not (
        isinstance(priority, int) and not isinstance(priority, bool) and 1 <= priority <= 99
    ):
        raise ValueError(f"{name}: must be an integer in [1, 99] or None, got {priority!r}")


def set_realtime_priority(priority: int) -> bool:
    """Puts the calling thread under SCHED_FIFO at ``priority``; False (and a log line) where not permitted.

    On Linux the scheduling policy is per thread, so call it from the thread itself."""
    check_priority("priority", priority)
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
        return True
    except (AttributeError, OSError) as exc:  # no such API (macOS, Windows), or not permitted
        log.warning("could not set SCHED_FIFO %d: %s", priority, exc)
        return False


def run_when_idle() -> None:
    """The calling process under SCHED_IDLE (any process may lower itself), or at nice 19 where there is none."""
    try:
        os.sched_setscheduler(0, os.SCHED_IDLE, os.sched_param(0))
    except (AttributeError, OSError):
        os.nice(19)


class fifo:
    """SCHED_FIFO at ``priority`` for the calling thread during a ``with`` block, the previous policy after
    (the plots and logs written after a real-time loop run in the normal class). ``priority`` None does
    nothing. ``granted`` says whether the policy was set (and stays so after the block)."""

    def __init__(self, priority: Optional[int]):
        check_priority("realtime_priority", priority)
        self.priority = priority
        self.previous = None
        self.granted = False

    def __enter__(self) -> "fifo":
        if self.priority is None:
            return self
        try:
            policy, param = os.sched_getscheduler(0), os.sched_getparam(0)
        except AttributeError:  # no POSIX scheduling API: run in the normal class
            return self
        if set_realtime_priority(self.priority):
            self.previous = (policy, param)
            self.granted = True
        return self

    def __exit__(self, *exc) -> None:
        if self.previous is not None:
            os.sched_setscheduler(0, *self.previous)
            self.previous = None


class switch_interval:
    """``sys.setswitchinterval`` for a block, restored after: a thread that wants the GIL waits up to this
    long for its holder to let go (Python's default is 5 ms, five control periods). None does nothing."""

    def __init__(self, seconds: Optional[float]):
        self.seconds = seconds
        self.previous: Optional[float] = None

    def __enter__(self) -> "switch_interval":
        if self.seconds is not None:
            self.previous = sys.getswitchinterval()
            sys.setswitchinterval(self.seconds)
        return self

    def __exit__(self, *exc) -> None:
        if self.previous is not None:
            sys.setswitchinterval(self.previous)
            self.previous = None


__all__ = ["check_priority", "fifo", "set_realtime_priority", "switch_interval"]
