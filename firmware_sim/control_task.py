"""The controller's own task (real time): a process of its own that runs one control step
at a time, as a flight computer runs its controller in a task of its own.

The vehicle loop submits a step (a snapshot of state, time and obstacles) at each
control instant and never waits for it: while a step is still running, the next
instant is skipped and counted, and the physics goes on under the last command. A
finished step is taken by the loop at its next physics period and applied there: the
command in force is always the latest finished one.

Why a process and not a thread: the interpreter lock. A thread's Python around the
generated call (obstacle slots, reference, output copies: a large share of a 1 ms
closed-form period, several periods for an MPC's step) holds the lock the physics loop
needs, so the physics could wait for the controller after all. A process has its own
interpreter and runs beside the loop on the other core. (The deadline misses of the two
designs did not differ beyond the machine's noise; `quadcbf bench-flood` counts them.)

The task holds its own copy of the controller, built from the same generated code with
the same parameters (`Config`): the loop sends the configuration at start-up and when it
changes (the task builds the controller then, before any step), and the trajectory with
the first step after it changed. The two talk by request and reply, one request at a
time (ControlTask), so the loop never blocks on the pipe. Steps and results cross it as
flat float64 records, not pickles: pickling the outputs' arrays cost more than the step.
The task dies with the vehicle: it exits when its pipe closes, and the kernel kills it
when the vehicle dies (PR_SET_PDEATHSIG), even while it is stopped or stuck. Under
SCHED_FIFO (`priority`) it runs one level below the loop, so that on a busy core an MPC
step yields to the physics periods, as a flight stack's controller yields to its rate
loop.
"""

from __future__ import annotations

import gc
import multiprocessing
import os
import pickle
import signal
import struct
import time
from dataclasses import dataclass, field

import numpy as np

from firmware_sim.clock import die_with_parent, request_fifo
from harness.scenario import reference_at
from harness.simulate import make_controller


@dataclass(frozen=True)
class Config:
    """The controller a step is for. `airframe` counts the vehicle's airframe switches:
    a new one starts a fresh controller (no warm start from another), a parameter change
    updates the running one."""

    airframe: int
    controller: str
    dim: int
    solver: str | None
    overrides: dict = field(default_factory=dict)


@dataclass
class Step:
    """One control step to run: the state x at t_us (trajectory time t_s) and the obstacle
    slots (positions, velocities, accelerations, radii)."""

    t_us: int
    t_s: float
    x: np.ndarray
    obstacles: tuple


@dataclass
class Result:
    """A finished step: the controller's outputs for the state at t_us, or the exception
    it raised (then outputs is None)."""

    airframe: int
    t_us: int
    outputs: dict | None
    call_ns: int = 0
    step_us: float = 0.0
    error: Exception | None = None


# The wire. Vehicle to task: one request at a time, a tag byte, the length of a pickle of
# (configuration or None, trajectory or None), that pickle, then a step's flat float64
# record or nothing. Task to vehicle: exactly one reply per request (and HELLO once, first):
# a result's flat record, a pickled failed result, or ACK for a request without a step.
REQUEST, HELLO, RESULT, FAILED, ACK, CLOSE = b"Q", b"H", b"R", b"E", b"A", b"X"
LENGTH = struct.Struct("<I")


def _encode_request(config, trajectory, step) -> bytes:
    head = pickle.dumps((config, trajectory))
    return REQUEST + LENGTH.pack(len(head)) + head + (b"" if step is None
                                                       else _encode_step(step))


def _decode_request(data: bytes):
    (n,) = LENGTH.unpack_from(data, 1)
    config, trajectory = pickle.loads(data[5:5 + n])
    rest = data[5 + n:]
    return config, trajectory, (np.frombuffer(rest, dtype=float) if rest else None)


def _encode_step(step: Step) -> bytes:
    pos, vel, acc, radii = step.obstacles
    head = np.array([step.t_us, step.t_s, len(step.x), len(radii)], dtype=float)
    return np.concatenate([head, step.x, pos.ravel(), vel.ravel(), acc.ravel(),
                           radii]).tobytes()


def _decode_step(record: np.ndarray, dim: int) -> Step:
    t_us, t_s, nx, n = record[:4]
    nx, n = int(nx), int(n)
    x, rest = record[4:4 + nx], record[4 + nx:]
    pos, vel, acc = (rest[k * n * dim:(k + 1) * n * dim].reshape(n, dim) for k in range(3))
    return Step(int(t_us), float(t_s), x, (pos, vel, acc, rest[3 * n * dim:]))


def _encode_result(result: Result) -> bytes:
    if result.error is not None:
        return FAILED + pickle.dumps(result)
    head = np.array([result.airframe, result.t_us, result.call_ns, result.step_us])
    return RESULT + np.concatenate([head, *(v.ravel() for v in result.outputs.values())]
                                   ).tobytes()


def _decode_result(data: bytes, like: dict) -> Result:
    """A result off the wire; its outputs shaped as `like` (the vehicle's own controller's
    outputs, the same generated function), read-only views of the record."""
    if data[:1] == FAILED:
        return pickle.loads(data[1:])
    record = np.frombuffer(data, dtype=float, offset=1)
    airframe, t_us, call_ns, step_us = record[:4]
    outputs, at = {}, 4
    for k, v in like.items():
        outputs[k] = record[at:at + v.size].reshape(v.shape)
        at += v.size
    if at != len(record):  # another airframe's layout: _apply drops it by its number
        outputs = None
    return Result(int(airframe), int(t_us), outputs, int(call_ns), float(step_us))


def run_step(ctrl, airframe: int, step: Step, trajectory, dim: int) -> Result:
    """One control step of `ctrl` (harness.controllers) on the snapshot `step`, flying
    `trajectory`: in the task, or in the physics period itself (lockstep)."""
    t0 = time.perf_counter_ns()
    try:
        ctrl.set_obstacles(*step.obstacles)
        ctrl.step(step.t_s, step.x, lambda t: reference_at(trajectory, t, dim))
    except Exception as e:  # noqa: BLE001 — handed to the loop, which terminates
        return Result(airframe, step.t_us, None, error=e)
    return Result(airframe, step.t_us, {k: v.copy() for k, v in ctrl.outputs.items()},
                  ctrl.call_ns, (time.perf_counter_ns() - t0) * 1e-3)


def _serve(conn, vehicle_end, vehicle_pid: int, priority: int) -> None:
    """The task's process: requests in, one reply each, until the pipe closes or the
    vehicle dies."""
    vehicle_end.close()  # forked open: kept, the vehicle's death would not close the pipe
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C stops the vehicle, which closes us
    signal.signal(signal.SIGHUP, signal.SIG_IGN)
    try:  # killed with the vehicle even while stopped or stuck in a step
        die_with_parent(vehicle_pid, signal.SIGKILL)
    except (ValueError, OSError):
        return
    granted = priority if priority and request_fifo(priority) is None else 0
    conn.send_bytes(HELLO + pickle.dumps(granted or os.sched_getparam(0).sched_priority))
    config = ctrl = trajectory = failure = None
    while True:
        try:
            data = conn.recv_bytes()
        except (EOFError, OSError):
            return
        if data[:1] != REQUEST:
            return  # CLOSE
        new, new_trajectory, record = _decode_request(data)
        if new is not None:
            try:
                if config is None or new.airframe != config.airframe:
                    ctrl = make_controller(new.controller, new.dim, new.overrides, new.solver)
                    gc.collect()  # built while disarmed: long-lived from here (firmware_sim.cli)
                    gc.freeze()
                else:
                    ctrl.set_params(new.overrides)
                failure = None
            except Exception as e:  # noqa: BLE001 — reported with the next step
                failure = e
            config = new
        if new_trajectory is not None:
            trajectory = new_trajectory
        if record is None:
            reply = ACK
        else:
            step = _decode_step(record, config.dim)
            reply = _encode_result(
                Result(config.airframe, step.t_us, None, error=failure) if failure
                else run_step(ctrl, config.airframe, step, trajectory, config.dim))
        try:
            conn.send_bytes(reply)
        except OSError:
            return


class ControlTask:
    """The task as the vehicle loop sees it. The loop never blocks on it: it writes a
    request only when the task has answered the previous one, so the pipe holds at most
    one request (a stopped task cannot fill it: 300 configurations did, and the loop
    stopped), and reads only what has arrived. A configuration goes out alone when the
    vehicle says it may (`idle`: disarmed, so that the controller is built before it
    arms) and a fresh process's at once, else with the next step; changes made while a
    request is out are sent as one."""

    def __init__(self, config: Config, priority: int = 0):
        self._priority = priority
        self.skipped = 0  # control instants skipped because the previous step still ran
        self._start(config, 0)

    def _start(self, config: Config, now_us: int) -> None:
        # fork: the child starts at once from the loaded generated code (no re-import);
        # the vehicle has no thread of its own.
        ctx = multiprocessing.get_context("fork")
        self._conn, child = ctx.Pipe()
        self._process = ctx.Process(target=_serve,
                                    args=(child, self._conn, os.getpid(), self._priority),
                                    name="quadcbf-controller", daemon=True)
        self._process.start()
        child.close()
        self.priority: int | None = None  # what it runs at (0: ordinary), once it has said
        self.waiting: str | None = "start"  # the reply awaited: "start", "config", "step"
        self.since_us = now_us  # when the awaited reply was asked for
        self.busy_since_us: int | None = None  # the running step's t_us
        self._failed: Result | None = None  # the pipe broke: reported by take()
        self._trajectory = None  # the trajectory the task has
        self._config, self._config_sent = config, False

    @property
    def pid(self) -> int:
        return self._process.pid

    @property
    def alive(self) -> bool:
        return self._process.is_alive()

    @property
    def stepping(self) -> bool:
        """Up and built, and taking steps (running one, or free for the next)."""
        return self._failed is None and self.waiting in (None, "step")

    def configure(self, config: Config, now_us: int, idle: bool) -> None:
        self._config, self._config_sent = config, False
        if idle and self.waiting is None:
            self._request(None, None, now_us, "config")

    def restart(self, now_us: int) -> None:
        """A fresh process with the current configuration, the old one (dead or stuck)
        killed; it answers with HELLO when it is up, which take() reads."""
        self._process.kill()
        self._process.join()
        self._conn.close()
        self._start(self._config, now_us)

    def submit(self, step: Step, trajectory) -> bool:
        """Hand the step to the task; False (and counted) if it is still busy."""
        if self.waiting is not None:
            self.skipped += 1
            return False
        self.busy_since_us = step.t_us
        self._request(step, trajectory, step.t_us, "step")
        return True

    def _request(self, step: Step | None, trajectory, now_us: int, waiting: str) -> None:
        new_trajectory = trajectory if trajectory is not self._trajectory else None
        self._trajectory = trajectory if step is not None else self._trajectory
        config = None if self._config_sent else self._config
        self._config_sent = True
        self.waiting, self.since_us = waiting, now_us
        try:
            self._conn.send_bytes(_encode_request(config, new_trajectory, step))
        except OSError:  # the process is gone: take() reports it
            self._failed = self._died()

    def take(self, like: dict, now_us: int, idle: bool) -> Result | None:
        """The last finished step, once, its outputs shaped as `like`; None if there is
        none new. A HELLO or ACK is read here too; then, or after a step while `idle`, a
        configuration still to send goes out."""
        if self._failed is not None:
            failed, self._failed = self._failed, None
            self.busy_since_us = self.waiting = None
            return failed
        if self.waiting is None or not self._conn.poll():
            return None
        try:
            data = self._conn.recv_bytes()
        except (EOFError, OSError):
            self.busy_since_us = self.waiting = None
            return self._died()
        self.waiting = None
        tag = data[:1]
        if tag == HELLO:
            self.priority = pickle.loads(data[1:])
        if not self._config_sent and (idle or tag == HELLO):
            self._request(None, None, now_us, "config")
        if tag in (HELLO, ACK):
            return None
        self.busy_since_us = None
        return _decode_result(data, like)

    def _died(self) -> Result:
        self._process.join(timeout=1.0)
        return Result(-1, -1, None, error=RuntimeError(
            f"the controller task's process ended (exit code {self._process.exitcode})"))

    def close(self) -> None:
        """End the task: asked to, if it is idle; killed at once if it is busy or stuck."""
        if self.waiting is None:
            try:
                self._conn.send_bytes(CLOSE)
            except OSError:
                pass
            self._process.join(timeout=1.0)
        if self._process.is_alive():
            self._process.kill()
            self._process.join()
        self._conn.close()
