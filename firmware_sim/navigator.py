"""The navigator of the SITL vehicle: the reference trajectory each mode flies (hold,
segment, mission, offboard setpoint, each checked against the flight envelope), mission
progress and the land detector.

Functions take the vehicle `v` (firmware_sim.vehicle.Vehicle), as PX4's navigator reads
the vehicle status; the commander decides which of them runs.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from firmware_sim.envelope import (MAX_SPEED_M_S, EnvelopeError, check_motion, check_position,
                                   outside)
from firmware_sim.mission import mission_reference
from harness.protocol import MODE_OF, PROFILES
from harness.scenario import WaypointReference

LANDED_Z_M = -0.05  # NED z from the ground above which (and slow) the vehicle is on it
LANDED_SPEED_M_S = 0.2
NO_MISSION = "MISSION refused: no mission waypoint uploaded"


class Hold:
    """A reference that stays at one point."""

    def __init__(self, point):
        self.point = np.asarray(point, dtype=float)

    @property
    def end(self) -> np.ndarray:
        return self.point

    def evaluate(self, t, dim: int):
        """As a scenario's reference: (dim,) each, or (n, dim) for n times."""
        shape = (*np.shape(t), dim)
        return np.broadcast_to(self.point, shape).copy(), np.zeros(shape), np.zeros(shape)


@dataclass
class Setpoint:
    """One SET_POSITION_TARGET_LOCAL_NED, extrapolated at constant acceleration from its
    receipt; fields the type mask ignores are 0 (velocity, acceleration) or the position
    at receipt."""

    position: np.ndarray
    velocity: np.ndarray
    acceleration: np.ndarray
    received_us: int

    def evaluate(self, t, dim: int):
        """As a scenario's reference: (dim,) each, or (n, dim) for n times."""
        t = np.asarray(t, dtype=float)[..., None]
        return (self.position + self.velocity * t + 0.5 * self.acceleration * t * t,
                self.velocity + self.acceleration * t,
                np.broadcast_to(self.acceleration, (*t.shape[:-1], dim)).copy())


@dataclass
class ObstacleState:
    position: np.ndarray  # (dim,), at stamp_us
    velocity: np.ndarray
    acceleration: np.ndarray
    radius: float
    stamp_us: int


def end_point(trajectory) -> np.ndarray:
    """Where a hold or waypoint reference ends (the last point)."""
    if isinstance(trajectory, Hold):
        return trajectory.end
    return np.asarray(trajectory.points_m[-1], dtype=float)


def duration_s(trajectory) -> float:
    d = getattr(trajectory, "segment_duration_s", None)
    return float(sum(d)) if d else 0.0


def fly(v, mode: str, trajectory, land_after: bool = False) -> None:
    if mode != "MISSION":
        v.mission_segments = []  # leaving a mission (a failsafe included) ends it
    v.mode = MODE_OF[mode]
    v.trajectory, v.trajectory_t0_us = trajectory, v.t_us
    v.land_after = land_after


def hold_here(v, mode: str = "LOITER", at=None) -> None:
    fly(v, mode, Hold(np.array(v.x[v.axes] if at is None else at, dtype=float)))


def segment(v, target) -> WaypointReference | Hold:
    """Rest-to-rest from here to target at QC_CRUISE (a hold if already there)."""
    here = v.x[v.axes].copy()
    length = float(np.linalg.norm(np.asarray(target) - here))
    if length < 1e-6:
        return Hold(here)
    return WaypointReference(kind="waypoints", points_m=[list(here), list(target)],
                             segment_duration_s=[length / v.params["QC_CRUISE"]])


def setpoint_of(v, msg) -> Setpoint:
    """The Setpoint a SET_POSITION_TARGET_LOCAL_NED asks for; EnvelopeError if refused."""
    if msg.coordinate_frame != v.mav.MAV_FRAME_LOCAL_NED:
        raise EnvelopeError(f"setpoint refused: frame {msg.coordinate_frame}, "
                            f"only LOCAL_NED (1)")
    m = msg.type_mask
    ignored = np.array([(m >> bit) & 1 for bit in range(9)], bool).reshape(3, 3)
    values = np.array([[msg.x, msg.y, msg.z], [msg.vx, msg.vy, msg.vz],
                       [msg.afx, msg.afy, msg.afz]], dtype=float)
    values[ignored] = 0.0
    here = v.position_ned()
    values[0] = np.where(ignored[0], here, values[0])
    check_position(values[0], "setpoint refused")
    check_motion(values[1], values[2], "setpoint refused")
    p, vel, a = (row[v.ned] for row in values)
    return Setpoint(p, vel, a, v.t_us)


def has_mission(v) -> bool:
    """A stored mission with an item to fly to (not only speed changes)."""
    return any(item.command != v.mav.MAV_CMD_DO_CHANGE_SPEED for item in v.mission_items())


def start_mission(v) -> str | None:
    """Fly the stored mission from here, as PX4 does: from its current item on (a
    resume goes on where the mission was left), or from its first if it was flown to its
    last item and the vehicle disarmed since. Returns why not, or None; with no segment
    left (already at the last waypoint) v.mission_segments is empty."""
    mav = v.mav
    items = v.mission_items()
    if not has_mission(v):
        return NO_MISSION
    if v.mission_disarmed and v.mission_seq + 1 >= len(items):
        v.mission_seq = 0
    v.mission_disarmed = v.mission_finished = False
    ref, segments = mission_reference(
        mav, items, v.x[v.axes], v.opts.home, v.params["QC_CRUISE"],
        PROFILES[int(v.params["QC_WP_PROFILE"])], v.dim, first=v.mission_seq)
    v.mission_reached = 0
    land = items[-1].command == mav.MAV_CMD_NAV_LAND
    if ref is None:
        hold_here(v, "MISSION")
        v.mission_segments, v.land_after = [], land
        return None
    v.mission_segments = segments
    fly(v, "MISSION", ref, land_after=land)
    v.say(mav.MAV_SEVERITY_INFO, f"mission started at item {v.mission_seq}: "
                                 f"{len(segments)} segment(s), {duration_s(ref):.1f} s")
    return None


def mission_progress(v) -> bool:
    """MISSION_ITEM_REACHED for the segments completed; True when the mission is done."""
    t_rel = (v.t_us - v.trajectory_t0_us) * 1e-6
    ends = np.cumsum(v.trajectory.segment_duration_s)
    while v.mission_reached < len(ends) and t_rel >= ends[v.mission_reached]:
        seq = v.mission_segments[v.mission_reached]
        v.broadcast(v.mav.MAVLink_mission_item_reached_message(seq))
        v.mission_reached += 1
        v.mission_seq = min(seq + 1, len(v.mission_items()) - 1)
    return v.mission_reached == len(ends)


def setpoint_outside(v) -> str | None:
    """Why the offboard setpoint, extrapolated to now, has left the envelope (a position
    outside it, a speed above MAX_SPEED_M_S), or None: one setpoint at the limits flew a
    vehicle to 4,396 m at 420 m/s in 20 s."""
    sp = v.trajectory
    t = (v.t_us - v.trajectory_t0_us) * 1e-6
    p, vel = np.zeros(3), np.zeros(3)
    p[v.ned] = sp.position + sp.velocity * t + 0.5 * sp.acceleration * t * t
    vel[v.ned] = sp.velocity + sp.acceleration * t
    if (speed := float(np.linalg.norm(vel))) > MAX_SPEED_M_S:
        return f"speed {speed:.3g} m/s above {MAX_SPEED_M_S:g} m/s"
    return outside(p)


def on_ground(v) -> bool:
    """The land detector: at ground level and slow, or on the stand it was spawned on."""
    return v.on_stand or bool(v.position_ned()[2] > v.ground_z + LANDED_Z_M
                              and np.linalg.norm(v.velocity_ned()) < LANDED_SPEED_M_S)


def landed_state(v) -> int:
    """MAV_LANDED_STATE from the land detector and the mode, as PX4 reports it."""
    mav = v.mav
    if on_ground(v):
        return mav.MAV_LANDED_STATE_ON_GROUND
    if v.armed and v.mode == MODE_OF["TAKEOFF"]:
        return mav.MAV_LANDED_STATE_TAKEOFF
    if v.armed and v.mode == MODE_OF["LAND"]:
        return mav.MAV_LANDED_STATE_LANDING
    return mav.MAV_LANDED_STATE_IN_AIR
