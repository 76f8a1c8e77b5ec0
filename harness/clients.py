"""Real MAVLink clients against the SITL vehicle, unmodified: MAVSDK (PyPI `mavsdk`,
native, in the test extra) and MAVProxy (PyPI `mavproxy`, installed by hand: see
docs/sitl.md). Each check spawns a real-time vehicle on loopback, drives it through the
client's own API or console — connect, list and set parameters, upload and download a
mission, arm, fly offboard setpoints and land (MAVSDK) or switch modes and, since a plain
disarm in the air is refused, force one (MAVProxy) — and returns what it saw, raising
ClientCheckError on the first thing that is wrong.

`quadcbf check-clients` runs them from the command line.
"""

from __future__ import annotations

import asyncio
import math
import os
import shutil
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

from harness.ground import spawn_vehicle, stop_vehicle
from harness.protocol import Home

MISSION_LOCAL = [(2.0, -2.0), (4.0, -2.0)]  # (north, down) [m] of the check's mission


class ClientCheckError(RuntimeError):
    pass


def _free_udp_port() -> int:
    """A port for a client that listens (udpin) and cannot report what it bound."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _vehicle_for(port: int):
    return spawn_vehicle("--gcs-bind", "127.0.0.1:0", "--gcs-remote", f"127.0.0.1:{port}",
                         "--no-api")


def mavproxy_executable() -> str | None:
    """mavproxy.py beside this interpreter (an unactivated venv), else on PATH."""
    here = Path(sys.executable).parent
    return shutil.which("mavproxy.py",
                        path=os.pathsep.join([str(here), os.environ.get("PATH", "")]))


def _expect(ok: bool, what: str) -> None:
    if not ok:
        raise ClientCheckError(what)


async def _disarmed(telemetry) -> bool:
    async for armed in telemetry.subscribe_armed():
        if not armed:
            return True
    return False


def check_mavsdk(timeout_s: float = 10.0) -> dict:
    """MAVSDK: discovery, parameters, mission_raw, arm, offboard position setpoint, land."""
    from mavsdk.asyncio import ComponentType, Configuration, Mavsdk
    from mavsdk.asyncio.plugins.action import ActionAsync
    from mavsdk.asyncio.plugins.mission_raw import MissionRawAsync
    from mavsdk.asyncio.plugins.offboard import OffboardAsync
    from mavsdk.asyncio.plugins.param import ParamAsync
    from mavsdk.asyncio.plugins.telemetry import TelemetryAsync
    from mavsdk.plugins.mission_raw import MissionItem
    from mavsdk.plugins.offboard import PositionNedYaw
    from mavsdk.plugins.telemetry import FlightMode

    async def run(port: int) -> dict:
        seen = {}
        config = Configuration.create_with_component_type(ComponentType.GROUND_STATION)
        async with Mavsdk(config) as sdk:
            await sdk.add_any_connection(f"udpin://127.0.0.1:{port}")
            system = await sdk.first_autopilot(timeout_s=timeout_s)
            _expect(system is not None, "MAVSDK found no autopilot")
            param, action = ParamAsync(system), ActionAsync(system)
            mission, offboard = MissionRawAsync(system), OffboardAsync(system)
            telemetry = TelemetryAsync(system)
            params = await param.get_all_params()
            names = {p.name for p in params.float_params}
            seen["parameters"] = len(names)
            _expect({"QC_CTRL", "EB_DELTA"} <= names, f"parameters missing: {sorted(names)}")
            await param.set_param_float("EB_DELTA", 0.25)
            seen["EB_DELTA"] = await param.get_param_float("EB_DELTA")
            _expect(abs(seen["EB_DELTA"] - 0.25) < 1e-6, "EB_DELTA did not take 0.25")
            items = [MissionItem(i, 1, 16, int(i == 0), 1, 0, 0, 0, float("nan"),
                                 round(n * 1e4), 0, d, 0)
                     for i, (n, d) in enumerate(MISSION_LOCAL)]
            await mission.upload_mission(items)
            down = await mission.download_mission()
            seen["mission"] = [(it.x * 1e-4, it.z) for it in down]
            _expect(seen["mission"] == MISSION_LOCAL, f"mission came back as {seen['mission']}")
            await action.arm()
            await offboard.set_position_ned(PositionNedYaw(0.0, 0.0, -1.0, 0.0))
            await offboard.start()
            deadline = time.monotonic() + 3 * timeout_s  # the condition, not a fixed sleep
            while True:
                mode = await telemetry.flight_mode()
                pv = await telemetry.position_velocity_ned()
                tracked = abs(pv.position.down_m + 1.0) < 0.3
                if (mode == FlightMode.OFFBOARD and tracked) or time.monotonic() > deadline:
                    break
                await asyncio.sleep(0.2)
            seen["flight_mode"], seen["down_m"] = FlightMode(mode).name, pv.position.down_m
            _expect(mode == FlightMode.OFFBOARD,
                    f"flight mode {seen['flight_mode']}, not OFFBOARD")
            _expect(tracked,
                    f"offboard setpoint down = -1 m not tracked: at {pv.position.down_m:.3f} m")
            await offboard.stop()
            # PX4 refuses a disarm in the air: land, and the vehicle disarms on touchdown
            await action.land()
            seen["landed_disarmed"] = await asyncio.wait_for(_disarmed(telemetry), timeout_s)
            await action.disarm()  # accepted on the ground
        return seen

    port = _free_udp_port()
    proc, _ = _vehicle_for(port)
    try:
        seen = asyncio.run(run(port))
    finally:
        seen_vehicle = stop_vehicle(proc)
    return seen | {"vehicle": seen_vehicle}


def check_mavproxy(workdir: Path, timeout_s: float = 15.0) -> dict:
    """MAVProxy's console: every parameter of the vehicle received, waypoint upload and
    download, arm, mode, disarm."""
    from firmware_sim.vehicle import Options, Vehicle
    table = Vehicle(Options(lockstep=True))  # the default vehicle's parameters
    parameters = len(table.params)
    table.close()
    exe = mavproxy_executable()
    if exe is None:
        raise ClientCheckError("mavproxy.py not found: pip install --no-deps mavproxy "
                               "pyserial fastcrc lxml (docs/sitl.md)")
    workdir = Path(workdir)
    workdir.mkdir(parents=True, exist_ok=True)
    wp = workdir / "check.waypoints"
    # Global frame (3: relative altitude) about the vehicle's home: MAVProxy scales every
    # MISSION_ITEM_INT x, y by 1e7, so a local-frame file would put the points 2 km away.
    home = Home()
    rows = ["QGC WPL 110"] + [
        f"{i}\t{int(i == 0)}\t3\t16\t0\t0\t0\t0\t{lat:.8f}\t{lon:.8f}\t{-d}\t1"
        for i, (n, d) in enumerate(MISSION_LOCAL) for lat, lon in [home.to_global(n, 0.0)]]
    wp.write_text("\n".join(rows) + "\n")
    port = _free_udp_port()
    proc, _ = _vehicle_for(port)
    mp = subprocess.Popen([exe, f"--master=udpin:127.0.0.1:{port}",
                           "--default-modules=link,param,wp,cmdlong,mode,arm",
                           f"--state-basedir={workdir}"], stdin=subprocess.PIPE,
                          stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    lines: list[str] = []
    threading.Thread(target=lambda: lines.extend(mp.stdout), daemon=True).start()

    def console(command: str | None, expect: str, repeat_s: float = math.inf) -> str:
        """Wait for a console line containing `expect`, (re)typing `command` first and
        every `repeat_s`."""
        deadline = time.monotonic() + timeout_s
        typed = -math.inf
        while (now := time.monotonic()) < deadline:
            if command is not None and now - typed >= repeat_s:
                typed = now
                mp.stdin.write(command + "\n")
                mp.stdin.flush()
                repeat_s = min(repeat_s, timeout_s)  # inf: type once
            hit = next((ln for ln in reversed(lines) if expect in ln), None)
            if hit is not None:
                return hit.strip()
            time.sleep(0.05)
        raise ClientCheckError(f"MAVProxy: no {expect!r} after {command!r}:\n"
                               + "".join(lines[-20:]))

    seen = {}
    try:
        seen["parameters"] = console(None, f"Received {parameters} parameters")  # the list
        seen["mode_shown"] = console(None, "LOITER>")  # the PX4 mode, decoded
        mp.stdin.write("param set EB_DELTA 0.3\n")  # silent; the echo updates the cache
        seen["EB_DELTA"] = console("param show EB_DELTA", "EB_DELTA         0.3000000",
                                   repeat_s=1.0)
        seen["upload"] = console(f"wp load {wp}", "MISSION_ACK: TYPE_MISSION: ACCEPTED")
        seen["download"] = console("wp list", "Saved 2 waypoints")
        seen["arm"] = console("arm throttle", "ARMED")
        # `mode MISSION` fails in MAVProxy 1.8 for PX4 (it hands pymavlink a tuple);
        # the console's `long` command sends the same DO_SET_MODE (AUTO.MISSION).
        console("long DO_SET_MODE 1 4 4", "DO_SET_MODE: ACCEPTED")
        seen["mission_mode"] = console(None, "MISSION>")
        # in the air a plain disarm is refused, as PX4 refuses it; `disarm force` is obeyed
        seen["disarm_refused"] = console("disarm", "disarm refused: not landed")
        seen["disarm"] = console("disarm force", "DISARMED")
    finally:
        mp.stdin.close()
        mp.terminate()
        try:
            mp.wait(timeout=5)
        except subprocess.TimeoutExpired:
            mp.kill()
        seen_vehicle = stop_vehicle(proc)
    return seen | {"vehicle": seen_vehicle}
