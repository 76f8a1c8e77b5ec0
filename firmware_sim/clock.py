"""The one simulation clock of the SITL vehicle, integer microseconds since boot."""

from __future__ import annotations

import ctypes
import math
import os
import signal
import sys
import time

MAX_LAG_PERIODS = 20  # real time: a loop further behind re-pins the clock (no catch-up burst)
FIFO_PRIORITIES = range(2, 100)  # --rt-priority: the loop's; the controller task's is one less


def request_fifo(priority: int) -> str | None:
    """Schedule the calling thread SCHED_FIFO at `priority` (Linux; root or CAP_SYS_NICE),
    as a flight stack runs its tasks. None if granted, else why not."""
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
    except (AttributeError, OSError) as e:  # no SCHED_FIFO here, or not permitted
        return f"SCHED_FIFO priority {priority} not granted ({e}); running unprioritised"
    return None


PR_SET_PDEATHSIG = 1  # linux/prctl.h


def die_with_parent(pid: int, signum: int = signal.SIGTERM) -> None:
    """Have the kernel send `signum` when our parent dies, even by SIGKILL; refuse if it
    is already gone (Linux, prctl PR_SET_PDEATHSIG)."""
    if not sys.platform.startswith("linux"):
        raise ValueError("dying with the parent needs Linux (prctl PR_SET_PDEATHSIG)")
    libc = ctypes.CDLL(None, use_errno=True)
    if libc.prctl(PR_SET_PDEATHSIG, signum, 0, 0, 0) != 0:
        raise OSError(ctypes.get_errno(), "prctl(PR_SET_PDEATHSIG) failed")
    if os.getppid() != pid:  # the parent died before the death signal was armed
        raise ValueError(f"parent process {pid} is gone")


class Clock:
    """The one simulation clock, integer microseconds since boot.

    Lockstep: the clock advances only up to the time granted by QUADCBF_LOCKSTEP, as
    fast as the loop runs. Real time: physics period k is due at wall time
    start + k·period / speed; a period started more than one period late is a deadline
    miss (counted; the clock is never skipped, so the simulation stays the same). A loop
    more than MAX_LAG_PERIODS behind does not race to catch up: the clock is re-pinned to
    the wall clock (counted in `slips`), so simulated time falls behind instead.
    """

    def __init__(self, period_us: int, lockstep: bool, speed: float = 1.0):
        if not (math.isfinite(speed) and speed > 0):
            raise ValueError(f"speed factor must be finite and > 0, got {speed}")
        self.period_us, self.lockstep, self.speed = period_us, lockstep, speed
        self.now_us = 0
        self.granted_us = 0
        self.deadline_misses = 0
        self.slips = 0
        self._wall0 = time.monotonic()

    def start(self) -> None:
        """Pin simulation time now_us to the wall clock now (real-time mode)."""
        self._wall0 = time.monotonic() - self.now_us * 1e-6 / self.speed

    def _due_wall(self) -> float:
        return self._wall0 + self.now_us * 1e-6 / self.speed

    def ready(self) -> bool:
        """May the next physics period run now?"""
        if self.lockstep:
            return self.now_us < self.granted_us
        return time.monotonic() >= self._due_wall()

    def wait_s(self) -> float:
        """How long the loop may sleep on its sockets before the clock needs it."""
        if self.lockstep:
            return 0.05
        return max(0.0, self._due_wall() - time.monotonic())

    def tick(self) -> None:
        if not self.lockstep:
            late = time.monotonic() - self._due_wall()
            period_s = self.period_us * 1e-6 / self.speed
            if late > period_s:
                self.deadline_misses += 1
            if late > MAX_LAG_PERIODS * period_s:
                self.slips += 1
                self.start()
        self.now_us += self.period_us
