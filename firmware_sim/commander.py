"""The commander of the SITL vehicle: arming and its interlocks, mode transitions and the
failsafes, after PX4's commander. Functions take the vehicle `v`; each transition that can
be refused returns why (a text for STATUSTEXT), or None."""

from __future__ import annotations

import math

import numpy as np

from firmware_sim import navigator
from firmware_sim.envelope import FENCE_MARGIN_M, MAX_ALTITUDE_M, nearest_inside, outside
from harness.protocol import DLL_ACTIONS, MODE_OF, MODES

OFFBOARD_ENTRY_S = 0.5  # OFFBOARD needs a setpoint this fresh (setpoints streamed ≥ 2 Hz)
MIN_TAKEOFF_M = 0.1  # a takeoff target lower than this above home is refused


def in_air(v) -> bool:
    return v.armed and not navigator.on_ground(v)


def begin(v, mode: str, altitude_amsl: float = math.nan) -> str | None:
    """Enter `mode` while armed; returns why not, or None."""
    here = v.x[v.axes].copy()
    if mode == "LOITER":
        navigator.hold_here(v)
    elif mode == "TAKEOFF":
        up = (altitude_amsl - v.opts.home.alt_m if math.isfinite(altitude_amsl)
              else v.params["MIS_TAKEOFF_ALT"])
        if not MIN_TAKEOFF_M <= up <= MAX_ALTITUDE_M:
            return (f"TAKEOFF refused: {up:g} m above home outside "
                    f"[{MIN_TAKEOFF_M:g}, {MAX_ALTITUDE_M:g}] m")
        target = here.copy()
        target[-1] = -up
        trajectory = navigator.segment(v, target)
        # already there: airborne, holding
        navigator.fly(v, "LOITER" if isinstance(trajectory, navigator.Hold) else "TAKEOFF",
                      trajectory)
    elif mode == "LAND":
        target = here.copy()
        target[-1] = 0.0
        navigator.fly(v, "LAND", navigator.segment(v, target))
    elif mode == "RTL":
        target = here.copy()
        target[:-1] = 0.0
        navigator.fly(v, "RTL", navigator.segment(v, target))
    elif mode == "MISSION":
        why = navigator.start_mission(v)
        if why is None and not v.mission_segments:  # at its last waypoint already
            finish_mission(v)
        return why
    elif mode == "OFFBOARD":
        sp = v.setpoint
        if sp is None or (v.t_us - sp.received_us) * 1e-6 > OFFBOARD_ENTRY_S:
            return "OFFBOARD refused: stream setpoints (>= 2 Hz) first"
        v.mode, v.trajectory, v.trajectory_t0_us = MODE_OF["OFFBOARD"], sp, sp.received_us
    return None


def set_mode(v, mode: str) -> str | None:
    """Switch mode (armed: at once; disarmed: on arming). Returns why not, or None."""
    if not v.armed:
        if mode == "OFFBOARD" and v.setpoint is None:
            return "OFFBOARD refused: stream setpoints (>= 2 Hz) first"
        if mode == "MISSION" and not navigator.has_mission(v):
            return navigator.NO_MISSION
        v.mode = MODE_OF[mode]
        return None
    return begin(v, mode)


def set_current_item(v, seq: int) -> None:
    """MISSION_SET_CURRENT, as PX4 takes it: the mission goes on from item `seq`, at once
    if it is being flown (from here to that item), else when it is next started."""
    v.mission_seq, v.mission_disarmed = seq, False
    if v.armed and v.mode == MODE_OF["MISSION"]:
        begin(v, "MISSION")


def disarmed(v) -> None:
    v.armed = False
    v.mission_disarmed = True


def arm(v, want_armed: bool, force: bool) -> str | None:
    """Arm or disarm. A disarm that is not forced is refused in the air, as on PX4, and so
    is an arm (a vehicle falling after a disarm is caught only if forced)."""
    mav = v.mav
    if not want_armed:
        if in_air(v) and not force:
            return "disarm refused: not landed (force it with param2 = 21196)"
        if v.armed:
            disarmed(v)
            v.say(mav.MAV_SEVERITY_INFO, "disarmed")
        return None
    if v.armed:
        return None
    if not force and not np.isfinite(v.x).all():
        return "arming refused: state not finite"
    if not force and not navigator.on_ground(v):
        return "arming refused: in the air (force it with param2 = 21196)"
    v.prepare_control()
    v.armed = True
    v.on_stand = False
    v.fallbacks = 0
    v.in_fallback = False
    v.next_control_us = v.t_us
    v.say(mav.MAV_SEVERITY_INFO, f"armed, controller {v.controller}")
    if v.mode == MODE_OF["LAND"] and navigator.on_ground(v):
        v.mode = MODE_OF["LOITER"]  # landing where it stands would disarm at once
    why = begin(v, MODES[v.mode])
    if why is not None:
        navigator.hold_here(v)
        v.say(mav.MAV_SEVERITY_WARNING, why)
    return None


def gcs_alive(v) -> None:
    v.last_gcs_heartbeat_us = v.t_us
    if v.gcs_lost:
        v.gcs_lost = False
        v.say(v.mav.MAV_SEVERITY_INFO, "GCS heartbeat regained")


def failsafes(v) -> None:
    """Offboard setpoint loss, the geofence and GCS loss, checked at every control step."""
    mav = v.mav
    if v.mode == MODE_OF["OFFBOARD"]:
        age = (v.t_us - v.setpoint.received_us) * 1e-6
        if age > v.params["COM_OF_LOSS_T"]:
            navigator.hold_here(v)
            v.say(mav.MAV_SEVERITY_CRITICAL,
                  f"failsafe: offboard setpoints lost for {age:.2f} s, holding")
        elif (why := navigator.setpoint_outside(v)) is not None:
            navigator.hold_here(v, at=nearest_inside(v.position_ned())[v.ned])
            v.say(mav.MAV_SEVERITY_CRITICAL,
                  f"geofence: the setpoint, extrapolated, leaves the envelope ({why}); "
                  f"holding")
    why = outside(v.position_ned(), FENCE_MARGIN_M, v.ground_z)  # below: the ground's
    if why is not None and not v.fence_breached:
        navigator.hold_here(v, at=nearest_inside(v.position_ned())[v.ned])
        v.say(mav.MAV_SEVERITY_CRITICAL,
              f"geofence: the vehicle is outside the envelope ({why}); holding at its edge")
    v.fence_breached = why is not None
    if v.last_gcs_heartbeat_us is None:
        return
    silent = (v.t_us - v.last_gcs_heartbeat_us) * 1e-6
    if not v.gcs_lost and silent > v.params["COM_DL_LOSS_T"]:
        v.gcs_lost = True
        action = DLL_ACTIONS[int(v.params["NAV_DLL_ACT"])]
        v.say(mav.MAV_SEVERITY_CRITICAL,
              f"failsafe: no GCS heartbeat for {silent:.1f} s, action: {action}")
        if action != "none":
            begin(v, {"hold": "LOITER", "return": "RTL", "land": "LAND"}[action])


def progress(v) -> None:
    """After a physics period: mission items reached, takeoffs and landings completed."""
    mav = v.mav
    t_rel = (v.t_us - v.trajectory_t0_us) * 1e-6
    if v.mode == MODE_OF["MISSION"] and v.mission_segments:
        if navigator.mission_progress(v):
            finish_mission(v)
    done = t_rel >= navigator.duration_s(v.trajectory)
    if v.mode == MODE_OF["TAKEOFF"] and done:
        navigator.hold_here(v, at=navigator.end_point(v.trajectory))
    elif v.mode == MODE_OF["RTL"] and done:
        begin(v, "LAND")
    elif v.mode == MODE_OF["LAND"] and done and navigator.on_ground(v):
        disarmed(v)
        v.say(mav.MAV_SEVERITY_INFO, "landed, disarmed")


def finish_mission(v) -> None:
    """The mission's last item is reached: land if it is a landing, else hold there."""
    v.say(v.mav.MAV_SEVERITY_INFO, "mission complete")
    v.mission_segments = []
    v.mission_finished = True
    if v.land_after:
        begin(v, "LAND")
    else:
        navigator.hold_here(v, at=navigator.end_point(v.trajectory))


def terminate(v, why: str) -> None:
    """Flight termination: the motors stop, and the vehicle falls (firmware_sim.world)."""
    v.say(v.mav.MAV_SEVERITY_EMERGENCY, f"terminated: {why}")
    disarmed(v)
