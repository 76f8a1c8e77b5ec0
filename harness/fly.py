"""`quadcbf fly`: fly a scenario through the SITL vehicle over MAVLink, and score it
exactly as `quadcbf simulate` scores an offline run.

The scenario travels as a real ground station would send it: controller parameters by
PARAM_SET; the reference as a mission (waypoints with DO_CHANGE_SPEED; a line becomes a
constant-speed segment) or, when it is not piecewise linear, as offboard setpoints with
velocity and acceleration feed-forward; obstacles as QUADCBF_OBSTACLE states, moving ones
re-sent at 10 Hz. The record is the vehicle's telemetry (float32 on the wire), asked for at
the physics rate, and its controller status stream.

In lockstep the clock is granted in slices and every ground message is sent while it is
paused, so a run is a pure function of the scenario: the equivalence test compares it with
the offline simulation (tests/test_sitl.py).
"""

from __future__ import annotations

import contextlib
import math
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from codegen.params import MAX_ALTITUDE_M
from harness import metrics, report
from harness.controllers import CONTROLLERS, controller_config, with_vehicle_radius
from harness.generated import load_manifest
from harness.ground import GroundError, GroundStation, mission_item, spawned
from harness.protocol import PROFILES, VEHICLE_SOLVERS, controller_params, param_name
from harness.scenario import Scenario, ned_index
from harness.simulate import SimResult, seconds

OBSTACLE_PERIOD_S = 0.1  # moving obstacles re-sent at 10 Hz
SLICE_S = 0.02  # lockstep grant; offboard setpoints at 50 Hz. Small enough that a slice of
# 1 kHz telemetry (~60 datagrams) fits a default UDP receive buffer.
START_TOLERANCE_M = 0.5  # a connected vehicle must be this close to the scenario's start


@dataclass
class _Record:
    """Telemetry of one flight, keyed by vehicle time."""

    position: dict[int, tuple] = field(default_factory=dict)  # ms → (x, y, z, vx, vy, vz)
    attitude: dict[int, tuple] = field(default_factory=dict)  # ms → (φ, θ, ψ, rates)
    status: list = field(default_factory=list)  # QUADCBF_CONTROLLER_STATUS, in order

    def listen(self, m) -> None:
        kind = m.get_type()
        if kind == "LOCAL_POSITION_NED":
            self.position[m.time_boot_ms] = (m.x, m.y, m.z, m.vx, m.vy, m.vz)
        elif kind == "ATTITUDE":
            self.attitude[m.time_boot_ms] = (m.roll, m.pitch, m.yaw, m.rollspeed,
                                             m.pitchspeed, m.yawspeed)
        elif kind == "QUADCBF_CONTROLLER_STATUS":
            self.status.append(m)


def wire_rounded(sc: Scenario) -> Scenario:
    """The scenario as the vehicle receives it: QUADCBF_OBSTACLE carries float32, so
    obstacle positions, velocities and radii are rounded to it. (Mission waypoints are
    exact for positions on a 0.1 mm grid and speeds that are float32 numbers.)"""
    data = sc.model_dump()

    def r(v):
        return None if v is None else [float(np.float32(x)) for x in v]
    for o in data["obstacles"]:
        o["position_m"], o["velocity_m_s"] = r(o["position_m"]), r(o["velocity_m_s"])
        o["radius_m"] = float(np.float32(o["radius_m"]))
    return Scenario.model_validate(data)


def _obstacle_messages(gs: GroundStation, sc: Scenario, t_scn: float, stamp_us: int,
                       moving_only: bool) -> list:
    pos, vel, acc = sc.obstacles_at(t_scn)
    out = []
    for i, o in enumerate(sc.obstacles):
        if moving_only and not any(o.velocity_m_s or []):
            continue
        full = [np.zeros(3) for _ in range(3)]
        for f, v in zip(full, (pos[i], vel[i], acc[i])):
            f[ned_index(sc.dim)] = v
        out.append(gs.mav.MAVLink_quadcbf_obstacle_message(
            stamp_us, *gs.target, i, 1, *full[0], *full[1], *full[2], o.radius_m))
    return out


def _setpoint(gs: GroundStation, sc: Scenario, t_scn: float):
    ref = sc.reference_at(t_scn).reshape(3, sc.dim)
    full = np.zeros((3, 3))
    full[:, ned_index(sc.dim)] = ref
    mask = 0b110000000000  # position, velocity, acceleration used; yaw ignored
    return gs.mav.MAVLink_set_position_target_local_ned_message(
        0, *gs.target, gs.mav.MAV_FRAME_LOCAL_NED, mask, *full[0], *full[1], *full[2], 0, 0)


def _upload(gs: GroundStation, sc: Scenario, controller: str, overrides: dict[str, float],
            solver: str | None) -> bool:
    """Parameters and mission; True if the scenario flies as a mission."""
    mav = gs.mav
    table = gs.param_list()
    ctrl_index = [c for c in CONTROLLERS if param_name(c, "delta") in table]  # QC_CTRL order
    if controller not in ctrl_index:
        raise GroundError(f"the vehicle has no {controller} (it has {', '.join(ctrl_index)})")
    settings = {"QC_CTRL": ctrl_index.index(controller)}
    if solver is not None:
        settings["QC_SOLVER"] = VEHICLE_SOLVERS.index(solver)
    settings |= {param_name(controller, k): v for k, v in
                 with_vehicle_radius(controller, sc.vehicle_radius_m, overrides).items()}
    manifest = load_manifest()
    cfg = controller_config(manifest, controller, sc.dim)
    horizon_s = cfg["control_period_s"] * manifest["parameters"]["mpc"]["horizon"] \
        if cfg["kind"] == "mpc" else 0.0
    waypoints = sc.as_waypoints(beyond_s=horizon_s)
    if waypoints is not None:
        settings["QC_WP_PROFILE"] = PROFILES.index(waypoints.profile)
    for name, value in settings.items():
        if name not in table:
            raise GroundError(f"the vehicle has no parameter {name}")
        got = gs.param_set(name, float(value))
        if not math.isclose(got, value, rel_tol=1e-6, abs_tol=1e-9):
            raise GroundError(f"the vehicle refused {name} = {value} (holds {got}): "
                              f"{'; '.join(gs.statustexts[-2:])}")
    if waypoints is None:
        return False
    items = []
    for k, (p0, p1) in enumerate(zip(waypoints.points_m, waypoints.points_m[1:])):
        length = float(np.linalg.norm(np.subtract(p1, p0)))
        point = np.zeros(3)
        point[ned_index(sc.dim)] = p1
        if length > 0:
            items.append(mission_item(mav, len(items), mav.MAV_CMD_DO_CHANGE_SPEED,
                                      speed=length / waypoints.segment_duration_s[k]))
        items.append(mission_item(mav, len(items), mav.MAV_CMD_NAV_WAYPOINT, point))
    result = gs.upload_mission(items)
    if result != mav.MAV_MISSION_ACCEPTED:
        raise GroundError(f"mission refused (MAV_MISSION_RESULT {result}): "
                          f"{'; '.join(gs.statustexts[-2:])}")
    return True


def _result(sc: Scenario, controller: str, rec: _Record, t0_us: int, params: dict,
            execution_s: float, solver: str | None) -> SimResult:
    manifest = load_manifest()
    cfg = controller_config(manifest, controller, sc.dim)
    fn = manifest["functions"][cfg["plant"]]
    fields = tuple(next(i["fields"] for i in fn["inputs"] if i["name"] == "x"))
    t0_ms = t0_us // 1000
    times = sorted(k for k in rec.position if t0_ms <= k <= t0_ms + round(sc.duration_s * 1e3))
    if not times:
        raise GroundError("no LOCAL_POSITION_NED received during the flight")
    t = (np.array(times) - t0_ms) * 1e-3
    values = {}
    for k in times:
        x, y, z, vx, vy, vz = rec.position[k]
        att = rec.attitude.get(k, (math.nan,) * 6)
        values[k] = dict(x=x, y=y, z=z, vx=vx, vy=vy, vz=vz, phi=att[0], theta=att[1],
                         psi=att[2], phi_dot=att[3], theta_dot=att[4], psi_dot=att[5])
    state = np.array([[values[k][f] for f in fields] for k in times])
    ref = np.array([sc.reference_at(s) for s in t])
    obstacles = np.array([sc.obstacles_at(s)[0] for s in t]).reshape(len(t), -1, sc.dim)
    status = [m for m in rec.status if t0_us <= m.time_usec < t0_us + sc.duration_s * 1e6]
    if not status:
        raise GroundError("no QUADCBF_CONTROLLER_STATUS received during the flight")
    stamps = np.array([m.time_usec for m in status])
    control_index = np.clip(np.searchsorted(stamps, t0_us + t * 1e6, side="right") - 1, 0,
                            len(status) - 1)
    info = {}
    if cfg["kind"] == "cbf":
        info["h1"] = np.array([m.h1 for m in status])
        info["active"] = np.array([m.filter_active for m in status], dtype=float)
        names = None
    else:
        count = np.array([m.fallback_count for m in status])
        info["fallback"] = np.diff(count, prepend=0).astype(float)
        info["status"] = np.array([m.solver_status for m in status], dtype=float)
        info["iterations"] = np.array([m.solver_iterations for m in status], dtype=float)
        names = manifest["functions"][cfg["function"]]["baked"]["status"]
    info["call_s"] = np.array([m.decision_time_us for m in status]) * 1e-6
    return SimResult(sc, controller, params, fields, t, state, ref, obstacles, control_index,
                     np.empty((len(status), 0)),
                     np.array([m.step_time_us for m in status]) * 1e-6, execution_s, info,
                     solver=solver, status_names=names, plant_name=cfg["plant"])


def fly(sc: Scenario, controller: str, out: Path, *, connect: str | None = None,
        lockstep: bool = True, speed: float = 1.0, overrides: dict | None = None,
        solver: str | None = None, sign: str | None = None,
        obstacle_period_s: float = OBSTACLE_PERIOD_S, record_interval_us: int = 1000,
        timeout_s: float = 600.0) -> tuple[SimResult, dict]:
    """Fly `sc` with `controller` through a SITL vehicle; (result, run record).

    Moving obstacles are re-sent every `obstacle_period_s` of simulation time (0: only
    their initial state, which the vehicle predicts at constant acceleration). Position
    and attitude are recorded every `record_interval_us` (default: every physics period);
    the controller status at every control step.

    `connect` ("udpin:HOST:PORT") uses a running vehicle instead of spawning one (it must
    be disarmed near the scenario's start); a spawned vehicle starts there.
    """
    obstacle_us = round(obstacle_period_s * 1e6)
    if obstacle_us < 0 or obstacle_us % round(SLICE_S * 1e6):
        raise ValueError(f"obstacle period must be a multiple of {SLICE_S} s (or 0), got "
                         f"{obstacle_period_s}")
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    stem = out / f"{sc.name}_{controller}_sitl"
    rec = _Record()
    if connect is None:
        start = ",".join(f"{v:.17g}" for v in sc.initial.position_m)
        # The offline world has no ground within its envelope: the vehicle's lies as deep
        args = ["--controller", controller, "--dim", str(sc.dim), f"--start={start}",
                "--speed", str(speed), "--ground-depth", f"{MAX_ALTITUDE_M:g}",
                *(["--lockstep"] if lockstep else [])]
        session = spawned(*args, sign=sign, tlog=stem.with_suffix(".tlog"))
    else:
        session = contextlib.closing(GroundStation(connect, sign=sign,
                                                   tlog=stem.with_suffix(".tlog")))
    with session as gs:
        if connect is not None:
            gs.wait_heartbeat()
        if _probe_lockstep(gs) != lockstep:
            mode = "lockstep" if lockstep else "real time"
            raise GroundError(f"the vehicle does not run in {mode} mode "
                              f"(fly --realtime selects real time)")
        mission = _upload(gs, sc, controller, overrides or {}, solver)
        _check_start(gs, sc)
        for name in ("LOCAL_POSITION_NED", "ATTITUDE"):
            gs.set_interval(name, record_interval_us)
        gs.set_interval("QUADCBF_CONTROLLER_STATUS", 1000)  # sent at control steps only
        gs.listeners.append(rec.listen)
        t_run = time.perf_counter()
        t0_us = gs.vehicle_time_us()
        for msg in _obstacle_messages(gs, sc, 0.0, t0_us, moving_only=False):
            gs.send(msg)
        if mission:
            gs.set_mode("MISSION")
            gs.arm()
        else:
            gs.send(_setpoint(gs, sc, 0.0))
            gs.arm()
            gs.set_mode("OFFBOARD")
        if not lockstep:  # the mission started at the first control step: restamp
            t0_us = _first_status_time(gs, rec)
            for msg in _obstacle_messages(gs, sc, 0.0, t0_us, moving_only=False):
                gs.send(msg)
        _fly_until(gs, sc, t0_us, lockstep, mission, obstacle_us, timeout_s)
        execution = time.perf_counter() - t_run
        gs.arm(False, force=True)  # the scenario ends in the air
        params = controller_params(gs.param_list(), controller)
    stopped = gs.vehicle_stop
    res = _result(sc, controller, rec, t0_us, params, execution, solver)
    run = report.run_json(res) | {"sitl": {
        "lockstep": lockstep, "speed": speed, "reference": "mission" if mission else "offboard",
        "samples": len(res.t), "control_steps": len(res.decision_s),
        "samples_lost": round(sc.duration_s * 1e6) // record_interval_us + 1 - len(res.t),
        "call_time_s": metrics.timing_stats(res.info["call_s"]),
        "deadline_misses": int(rec.status[-1].deadline_misses) if rec.status else None,
        "statustext": gs.statustexts, "vehicle": stopped, "tlog": str(stem.with_suffix(".tlog"))}}
    report.write_json(run, stem.with_suffix(".json"))
    report.write_csv(res, stem.with_suffix(".csv"))
    return res, run


def _probe_lockstep(gs: GroundStation) -> bool:
    """A lockstep vehicle answers a grant of time 0 with its clock; a real-time one ignores it."""
    try:
        gs.wait(lambda m: m.get_type() == "QUADCBF_LOCKSTEP", "lockstep report", 1.5,
                lambda: gs.send(gs.mav.MAVLink_quadcbf_lockstep_message(0, *gs.target)))
        return True
    except GroundError:
        return False


def _check_start(gs: GroundStation, sc: Scenario) -> None:
    gs.require(gs.mav.MAV_CMD_REQUEST_MESSAGE, gs.mav.MAVLINK_MSG_ID_LOCAL_POSITION_NED)
    m = gs.wait(lambda m: m.get_type() == "LOCAL_POSITION_NED", "LOCAL_POSITION_NED", 5.0)
    here = np.array([m.x, m.y, m.z])[ned_index(sc.dim)]
    gap = float(np.linalg.norm(here - np.asarray(sc.initial.position_m)))
    if gap > START_TOLERANCE_M:
        raise GroundError(f"the vehicle is {gap:.2f} m from the scenario's start "
                          f"{sc.initial.position_m}: spawn it there (quadcbf sitl --start)")


def _first_status_time(gs: GroundStation, rec: _Record) -> int:
    gs.wait(lambda m: rec.status, "first controller status after arming", 5.0)
    return rec.status[0].time_usec


def _fly_until(gs, sc, t0_us, lockstep, mission, obstacle_us, timeout_s) -> None:
    """Fly to the scenario's end in slices, re-sending moving obstacles and offboard
    setpoints at slice boundaries (in lockstep the clock is paused there)."""
    slice_us = round(SLICE_S * 1e6)
    duration_us = round(sc.duration_s * 1e6)
    deadline = time.monotonic() + timeout_s
    for at_us in range(0, duration_us, slice_us):
        if at_us:
            if obstacle_us and at_us % obstacle_us == 0:
                for msg in _obstacle_messages(gs, sc, seconds(at_us), t0_us + at_us,
                                              moving_only=True):
                    gs.send(msg)
            if not mission:
                gs.send(_setpoint(gs, sc, seconds(at_us)))
        # the last slice runs one physics period on, to record the state at the end
        end_us = at_us + slice_us
        target = t0_us + (end_us if end_us < duration_us else duration_us + 1000)
        if lockstep:
            gs.lockstep_to(target)
        else:
            gs.wait(lambda m: m.get_type() == "LOCAL_POSITION_NED" and
                    m.time_boot_ms * 1000 >= target, f"vehicle time {target} µs", 10.0)
        if time.monotonic() > deadline:
            raise GroundError(f"flight not finished within {timeout_s:g} s of wall time")
    if any("terminated" in s for s in gs.statustexts):
        raise GroundError(f"the vehicle terminated the flight: {'; '.join(gs.statustexts[-3:])}")
