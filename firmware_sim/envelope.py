"""The flight envelope of the SITL vehicle: every commanded position, velocity and
acceleration (offboard setpoints, mission items, takeoff altitude, obstacles) is checked
against it. A value outside is refused with a reason, never clipped."""

from __future__ import annotations

import numpy as np

# The envelope's bounds, shared with the offline scenarios (harness.scenario).
from codegen.params import (MAX_ACCEL_M_S2, MAX_ALTITUDE_M, MAX_OBSTACLE_RADIUS_M,
                            MAX_RANGE_M, MAX_SPEED_M_S)

OBSTACLE_STAMP_S = 60.0  # an obstacle state stamped further from the vehicle's clock is refused


class EnvelopeError(ValueError):
    """A commanded value outside the flight envelope; the text says which."""


def check_position(p_ned: np.ndarray, what: str) -> None:
    """Refuse a NED position outside the envelope (non-finite included)."""
    p = np.asarray(p_ned, dtype=float)
    if not np.isfinite(p).all():
        raise EnvelopeError(f"{what}: position not finite")
    if np.hypot(p[0], p[1]) > MAX_RANGE_M:
        raise EnvelopeError(f"{what}: more than {MAX_RANGE_M:g} m from home")
    if not -MAX_ALTITUDE_M <= p[2] <= 0.0:
        raise EnvelopeError(f"{what}: altitude {-p[2]:g} m outside [0, {MAX_ALTITUDE_M:g}] m")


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
