"""The controller's own task (real time): a worker thread that runs one control step at a
time, as a flight computer runs its controller in a task of its own.

The vehicle loop submits a step (a snapshot of state, reference and obstacles) at each
control instant and never waits for it: while a step is still running, the next
instant is skipped and counted, and the physics goes on under the last command. A
finished step is taken by the loop at its next physics period and applied there: the
command in force is always the latest finished one. The generated code releases the GIL
while it runs (cffi), so the physics periods go on meanwhile. Under SCHED_FIFO
(`priority`) the task runs one level below the loop, so that on a busy core an MPC step
yields to the physics periods, as a flight stack's controller yields to its rate loop.
"""

from __future__ import annotations

import os
import threading
from collections.abc import Callable

from firmware_sim.clock import request_fifo


class ControlTask:
    def __init__(self, priority: int = 0):
        self.priority = priority  # SCHED_FIFO priority of the task's thread; 0: ordinary
        self.lock = threading.Lock()  # held while a step runs: parameter changes take it
        self._wake = threading.Condition()
        self._job: Callable | None = None
        self._result = None
        self._busy = False
        self._closed = False
        self.submitted = 0  # control instants handed to the task
        self.skipped = 0  # control instants skipped because the previous step still ran
        self._thread = threading.Thread(target=self._work, name="controller", daemon=True)
        self._thread.start()

    def submit(self, job: Callable) -> bool:
        """Run job() in the task; False (and counted) if a step is still running."""
        with self._wake:
            if self._busy:
                self.skipped += 1
                return False
            self._job, self._busy = job, True
            self.submitted += 1
            self._wake.notify()
        return True

    def take(self):
        """The result of the last finished step (or the exception it raised), once; None
        if there is none new."""
        with self._wake:
            result, self._result = self._result, None
        return result

    def _work(self) -> None:
        if self.priority and request_fifo(self.priority) is not None:
            self.priority = os.sched_getparam(0).sched_priority  # as inherited, or 0
        while True:
            with self._wake:
                while self._job is None and not self._closed:
                    self._wake.wait()
                if self._closed:
                    return
                job, self._job = self._job, None
            with self.lock:
                try:
                    result = job()
                except Exception as e:  # noqa: BLE001 — handed to the loop, which terminates
                    result = e
            with self._wake:
                self._result, self._busy = result, False

    def close(self) -> None:
        with self._wake:
            self._closed = True
            self._wake.notify()
        self._thread.join(timeout=5.0)
