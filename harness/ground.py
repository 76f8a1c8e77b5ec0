"""Ground-station side of the SITL vehicle: a pymavlink connection speaking the quadcbf
dialect, with the request/response helpers (commands, parameters, missions, lockstep
grants) that `quadcbf fly` and the tests use, and the vehicle spawner.

Every wait is bounded; a vehicle that does not answer raises GroundError naming what
was awaited. The station sends its own HEARTBEAT (type GCS) at 1 Hz of wall time while it
waits, as a ground station must (a plain pymavlink script does not).
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import select
import socket
import struct
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

from pymavlink import mavutil

from harness.protocol import FORCE_ARM, RECEIVE_BUFFER_B, dialect, signing_key

ROOT = Path(__file__).resolve().parent.parent
COMMAND_RETRY_S = 0.5  # MAVSDK's retry period
COMMAND_TRIES = 4


class GroundError(RuntimeError):
    """The vehicle did not answer, or refused; the message says what and why."""


def spawn_vehicle(*args: str, timeout_s: float = 60.0) -> tuple[subprocess.Popen, dict]:
    """Start `python -m firmware_sim ARGS` and return (process, its ready record). The
    vehicle dies with this process, even if it is killed (--parent-pid)."""
    proc = subprocess.Popen([sys.executable, "-m", "firmware_sim", *args,
                             "--parent-pid", str(os.getpid())], cwd=ROOT,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        ready, _, _ = select.select([proc.stdout], [], [], 0.2)
        if ready:
            line = proc.stdout.readline()
            if line:
                return proc, json.loads(line)
        if proc.poll() is not None:
            raise GroundError(f"vehicle exited ({proc.returncode}): {proc.stderr.read()}")
    proc.kill()
    raise GroundError(f"vehicle not ready within {timeout_s:g} s")


def stop_vehicle(proc: subprocess.Popen, timeout_s: float = 10.0) -> dict:
    """Stop a spawned vehicle; its stop record (counters), or {} if it had none."""
    if proc.poll() is None:
        proc.terminate()
    try:
        out, err = proc.communicate(timeout=timeout_s)
    except subprocess.TimeoutExpired:
        proc.kill()
        out, err = proc.communicate()
    for line in reversed(out.splitlines()):
        if line.startswith("{"):
            return json.loads(line) | ({"stderr": err} if err else {})
    return {"stderr": err}


@contextlib.contextmanager
def spawned(*args: str, sign: str | None = None, tlog: Path | None = None):
    """A vehicle started on loopback with its GCS link on an ephemeral port, talking to a
    GroundStation; yields the station (its ``vehicle_stop`` record is set on exit)."""
    gs = GroundStation(sign=sign, tlog=tlog)
    proc = None
    try:
        proc, gs.vehicle_ready = spawn_vehicle(
            *args, "--gcs-bind", "127.0.0.1:0", "--gcs-remote", f"127.0.0.1:{gs.port}",
            "--no-api", *(["--sign-gcs", sign] if sign else []))
        gs.wait_heartbeat()
        yield gs
    finally:
        gs.vehicle_stop = stop_vehicle(proc) if proc is not None else {}
        gs.close()


class GroundStation:
    def __init__(self, address: str = "udpin:127.0.0.1:0", *, system_id: int = 255,
                 component_id: int = 190, sign: str | None = None, tlog: Path | None = None,
                 heartbeat: bool = True):
        mavutil.mavlink = self.mav = dialect()  # pymavlink's own dialect switch, to ours
        self.conn = mavutil.mavlink_connection(address, source_system=system_id,
                                               source_component=component_id)
        self.conn.mav.robust_parsing = True
        if hasattr(self.conn, "port") and hasattr(self.conn.port, "setsockopt"):  # UDP
            self.conn.port.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, RECEIVE_BUFFER_B)
        if sign is not None:
            self.conn.setup_signing(signing_key(sign), sign_outgoing=True)
        # .tlog: big-endian µs wall time, then the frame, for every message both ways.
        # (pymavlink's setup_logfile does not log UDP connections.)
        self.tlog = open(tlog, "wb") if tlog is not None else None
        self.send_heartbeat = heartbeat
        self._last_heartbeat = 0.0
        self._heard = False
        self.listeners: list[Callable] = []  # called with every message received
        self.statustexts: list[str] = []
        self._text_id = 0
        self.target = (1, 1)
        self.vehicle_ready: dict | None = None  # a spawned vehicle's ready and stop records
        self.vehicle_stop: dict = {}

    @property
    def port(self) -> int:
        return self.conn.port.getsockname()[1]

    def close(self) -> None:
        if self.tlog is not None:
            self.tlog.close()
        self.conn.close()

    def _log(self, msg) -> None:
        if self.tlog is not None:
            self.tlog.write(struct.pack(">Q", time.time_ns() // 1000) + msg.get_msgbuf())

    def send(self, msg) -> None:
        self.conn.mav.send(msg)
        self._log(msg)

    def _pump(self, timeout_s: float):
        """One received message (or None), after the 1 Hz heartbeat is due."""
        now = time.monotonic()
        if self.send_heartbeat and self._heard and now - self._last_heartbeat >= 1:
            self._last_heartbeat = now
            self.send(self.mav.MAVLink_heartbeat_message(
                self.mav.MAV_TYPE_GCS, self.mav.MAV_AUTOPILOT_INVALID, 0, 0, 0, 3))
        msg = self.conn.recv_match(blocking=True, timeout=timeout_s)
        if msg is None or msg.get_type() == "BAD_DATA":
            return None
        self._heard = True  # a udpin connection can send once it has heard someone
        self._log(msg)
        if msg.get_type() == "STATUSTEXT":  # chunks of one text share a non-zero id
            if msg.id and msg.id == self._text_id:
                self.statustexts[-1] += msg.text
            else:
                self.statustexts.append(msg.text)
            self._text_id = msg.id
        for listener in self.listeners:
            listener(msg)
        return msg

    def wait(self, accept: Callable, what: str, timeout_s: float = 5.0, resend=None,
             every_s: float = COMMAND_RETRY_S):
        """The first message for which accept(msg) is true; `resend()` is called at the
        start and every `every_s` until then."""
        deadline = time.monotonic() + timeout_s
        next_send = 0.0
        while (now := time.monotonic()) < deadline:
            if resend is not None and now >= next_send:
                resend()
                next_send = now + every_s
            msg = self._pump(min(0.05, max(0.0, deadline - now)))
            if msg is not None and accept(msg):
                return msg
        raise GroundError(f"no {what} within {timeout_s:g} s")

    def wait_heartbeat(self, timeout_s: float = 30.0):
        hb = self.wait(lambda m: m.get_type() == "HEARTBEAT" and m.type != self.mav.MAV_TYPE_GCS,
                       "vehicle HEARTBEAT", timeout_s)
        self.target = (hb.get_srcSystem(), hb.get_srcComponent())
        return hb

    def command(self, command: int, *params: float, timeout_s: float = 2.0) -> int:
        """COMMAND_LONG, resent with rising confirmation until its COMMAND_ACK; the result."""
        p = list(params) + [0.0] * (7 - len(params))
        tries = iter(range(COMMAND_TRIES))

        def send():
            self.send(self.mav.MAVLink_command_long_message(
                *self.target, command, next(tries, COMMAND_TRIES - 1), *p))
        ack = self.wait(lambda m: m.get_type() == "COMMAND_ACK" and m.command == command,
                        f"COMMAND_ACK for command {command}", timeout_s, send)
        return ack.result

    def require(self, command: int, *params: float) -> None:
        result = self.command(command, *params)
        if result != self.mav.MAV_RESULT_ACCEPTED:
            recent = "; ".join(self.statustexts[-2:])
            raise GroundError(f"command {command} refused (MAV_RESULT {result}): {recent}")

    def set_mode(self, name: str) -> None:
        base, main, sub = mavutil.px4_map[name]
        self.require(self.mav.MAV_CMD_DO_SET_MODE, base, main, sub)

    def arm(self, arm: bool = True, force: bool = False) -> None:
        """Arm or disarm; a disarm in the air must be forced (the vehicle refuses it)."""
        self.require(self.mav.MAV_CMD_COMPONENT_ARM_DISARM, 1.0 if arm else 0.0,
                     FORCE_ARM if force else 0.0)

    def set_interval(self, name: str, interval_us: float) -> None:
        msg_id = getattr(self.mav, f"MAVLINK_MSG_ID_{name}")
        self.require(self.mav.MAV_CMD_SET_MESSAGE_INTERVAL, msg_id, interval_us)

    def param_set(self, name: str, value: float) -> float:
        """PARAM_SET until its echo; the value the vehicle holds afterwards."""
        echo = self.wait(lambda m: m.get_type() == "PARAM_VALUE" and m.param_id == name,
                         f"PARAM_VALUE echo of {name}", 3.0,
                         lambda: self.send(self.mav.MAVLink_param_set_message(
                             *self.target, name.encode(), value,
                             self.mav.MAV_PARAM_TYPE_REAL32)))
        return echo.param_value

    def param_list(self, timeout_s: float = 10.0) -> dict[str, float]:
        """Every parameter, by index order, from PARAM_REQUEST_LIST (asked again halfway
        through the timeout if the count is not complete)."""
        got: dict[int, tuple[str, float]] = {}
        count = None

        def listen(m):
            nonlocal count
            if m.get_type() == "PARAM_VALUE":
                got[m.param_index] = (m.param_id, m.param_value)
                count = m.param_count
        self.listeners.append(listen)
        try:
            self.wait(lambda m: count is not None and len(got) >= count, "all PARAM_VALUEs",
                      timeout_s, lambda: self.send(
                          self.mav.MAVLink_param_request_list_message(*self.target)),
                      every_s=timeout_s / 2)
        finally:
            self.listeners.remove(listen)
        return dict(got[i] for i in sorted(got))  # in index order

    def upload_mission(self, items: list, mission_type: int = 0, timeout_s: float = 10.0) -> int:
        """The mission protocol, ground side: MISSION_COUNT, then each item the vehicle
        asks for, until its MISSION_ACK; returns the ack's MAV_MISSION_RESULT."""
        mav = self.mav
        done = {}

        def serve(m):
            if m.get_type() in ("MISSION_REQUEST_INT", "MISSION_REQUEST") and \
                    m.mission_type == mission_type and m.seq < len(items):
                self.send(items[m.seq])
            elif m.get_type() == "MISSION_ACK" and m.mission_type == mission_type:
                done["result"] = m.type
        self.listeners.append(serve)
        try:
            self.wait(lambda m: "result" in done, "MISSION_ACK", timeout_s,
                      lambda: self.send(mav.MAVLink_mission_count_message(
                          *self.target, len(items), mission_type)), every_s=timeout_s)
        finally:
            self.listeners.remove(serve)
        return done["result"]

    def download_mission(self, mission_type: int = 0, timeout_s: float = 10.0) -> list:
        mav = self.mav
        count = self.wait(lambda m: m.get_type() == "MISSION_COUNT", "MISSION_COUNT", timeout_s,
                          lambda: self.send(mav.MAVLink_mission_request_list_message(
                              *self.target, mission_type))).count
        items = []
        for seq in range(count):
            items.append(self.wait(
                lambda m, s=seq: m.get_type() == "MISSION_ITEM_INT" and m.seq == s,
                f"MISSION_ITEM_INT {seq}", timeout_s,
                lambda s=seq: self.send(mav.MAVLink_mission_request_int_message(
                    *self.target, s, mission_type))))
        self.send(mav.MAVLink_mission_ack_message(*self.target, mav.MAV_MISSION_ACCEPTED,
                                                  mission_type))
        return items

    def lockstep_to(self, time_us: int, timeout_s: float = 60.0) -> int:
        """Grant the lockstep clock up to time_us; the time it reports having reached."""
        reached = self.wait(lambda m: m.get_type() == "QUADCBF_LOCKSTEP" and
                            m.time_usec >= time_us, f"lockstep report of t = {time_us} µs",
                            timeout_s, lambda: self.send(self.mav.MAVLink_quadcbf_lockstep_message(
                                time_us, *self.target)), every_s=timeout_s / 4)
        return reached.time_usec

    def vehicle_time_us(self) -> int:
        """The vehicle's clock, by TIMESYNC (its tc1 is the vehicle's time in ns)."""
        ts1 = time.monotonic_ns()
        reply = self.wait(lambda m: m.get_type() == "TIMESYNC" and m.ts1 == ts1,
                          "TIMESYNC reply", 3.0,
                          lambda: self.send(self.mav.MAVLink_timesync_message(0, ts1)))
        return reply.tc1 // 1000


def mission_item(mav, seq: int, command: int, position=(math.nan,) * 3, speed: float = 0.0):
    """A MISSION_ITEM_INT: a DO_CHANGE_SPEED to `speed` (ground speed, m/s), or a NAV item
    at `position` in local NED (x, y in m · 1e4, as the message defines)."""
    if command == mav.MAV_CMD_DO_CHANGE_SPEED:
        frame, params, (x, y, z) = mav.MAV_FRAME_MISSION, (1.0, speed), (0, 0, 0.0)
    else:
        frame, params = mav.MAV_FRAME_LOCAL_NED, (0.0, 0.0)
        x, y, z = round(position[0] * 1e4), round(position[1] * 1e4), position[2]
    return mav.MAVLink_mission_item_int_message(
        0, 0, seq, frame, command, 0, 1, *params, 0.0, math.nan, x, y, z,
        mav.MAV_MISSION_TYPE_MISSION)
