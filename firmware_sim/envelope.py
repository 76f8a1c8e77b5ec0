"""The flight envelope of the SITL vehicle: every commanded position, velocity and
acceleration (offboard setpoints, mission items, takeoff altitude, obstacles) is checked
against it. A value outside is refused with a reason, never clipped. In flight, the
reference as it is flown and the vehicle itself are held to it too, as PX4's geofence
holds them (firmware_sim.commander.failsafes)."""

from __future__ import annotations

import numpy as np

# The envelope's bounds, shared with the offline scenarios (harness.scenario).
from codegen.params import (MAX_ACCEL_M_S2, MAX_ALTITUDE_M, MAX_OBSTACLE_RADIUS_M,
                            MAX_RANGE_M, MAX_SPEED_M_S)

OBSTACLE_STAMP_S = 60.0  # an obstacle state stamped further from the vehicle's clock is refused
# The vehicle itself may overshoot a reference at the envelope's edge by this much before
# the geofence holds it (a quintic arrival overshoots by millimetres)
FENCE_MARGIN_M = 1.0


class EnvelopeError(ValueError):
    """A commanded value outside the flight envelope; the text says which."""


def outside(p_ned: np.ndarray, margin_m: float = 0.0, bottom_z: float = 0.0) -> str | None:
    """Why a NED position lies outside the envelope grown by `margin_m` (non-finite
    included), or None. Its bottom is home, or NED z `bottom_z` below it (the vehicle
    itself may go down to a lower ground)."""
    p = np.asarray(p_ned, dtype=float)
    if not np.isfinite(p).all():
        return "position not finite"
    if (r := np.hypot(p[0], p[1])) > MAX_RANGE_M + margin_m:
        return f"{r:.6g} m from home, more than {MAX_RANGE_M:g} m"
    if not -MAX_ALTITUDE_M - margin_m <= p[2] <= bottom_z + margin_m:
        return f"altitude {-p[2]:.6g} m outside [0, {MAX_ALTITUDE_M:g}] m"
    return None


def nearest_inside(p_ned: np.ndarray) -> np.ndarray:
    """The point of the envelope nearest a finite NED position."""
    p = np.array(p_ned, dtype=float)
    r = np.hypot(p[0], p[1])
    if r > MAX_RANGE_M:
        p[:2] *= MAX_RANGE_M / r
    p[2] = min(max(p[2], -MAX_ALTITUDE_M), 0.0)
    return p


def check_position(p_ned: np.ndarray, what: str) -> None:
    """Refuse a NED position outside the envelope (non-finite included)."""
    if (why := outside(p_ned)) is not None:
        raise EnvelopeError(f"{what}: {why}")


def check_motion(velocity, acceleration, what: str) -> None:
    for name, value, limit, unit in (("velocity", velocity, MAX_SPEED_M_S, "m/s"),
                                     ("acceleration", acceleration, MAX_ACCEL_M_S2, "m/s²")):
        value = np.asarray(value, dtype=float)
        if not (np.isfinite(value).all() and np.linalg.norm(value) <= limit):
            raise EnvelopeError(f"{what}: {name} not finite or above {limit:g} {unit}")


def check_obstacle(p_ned, v_ned, a_ned, radius: float, age_s: float) -> None:
    """Refuse an obstacle state the controller cannot use: non-finite, far outside the
    envelope, moving beyond its limits, or stamped far from the vehicle's clock."""
    p = np.asarray(p_ned, dtype=float)
    if not (np.isfinite(p).all() and np.abs(p).max() <= MAX_RANGE_M):
        raise EnvelopeError(f"position not finite or beyond {MAX_RANGE_M:g} m")
    check_motion(v_ned, a_ned, "obstacle")
    if not 0.0 <= radius <= MAX_OBSTACLE_RADIUS_M:  # also NaN
        raise EnvelopeError(f"radius {radius:g} outside [0, {MAX_OBSTACLE_RADIUS_M:g}] m")
    if not abs(age_s) <= OBSTACLE_STAMP_S:
        raise EnvelopeError(f"stamped {age_s:.3g} s from the vehicle's clock "
                            f"(at most {OBSTACLE_STAMP_S:g} s)")
