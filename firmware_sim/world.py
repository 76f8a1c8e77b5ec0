"""The world around the SITL vehicle's airframe: gravity on a vehicle whose motors are off,
and the ground.

The generated plant is the airframe in free space, flown under its controller's command,
as the offline simulator flies it. A disarmed vehicle has no command: it falls, a rigid
body under gravity alone (no thrust, no torque, no drag). And the ground stops whatever
reaches it, armed or not: at home altitude unless the vehicle was started with the
ground lower (`quadcbf fly` puts it where the offline world's envelope ends).
"""

from __future__ import annotations

import numpy as np

from codegen.params import DEFAULT

GRAVITY_M_S2 = DEFAULT.vehicle.gravity_m_s2
ANGLES = ("phi", "theta", "psi")


def fall(x: np.ndarray, fields: tuple[str, ...], dt_s: float) -> np.ndarray:
    """The state dt_s later, falling freely (NED: z down)."""
    x = x.copy()
    for a in "xyz":
        if a in fields:
            p, v = fields.index(a), fields.index(f"v{a}")
            g = GRAVITY_M_S2 if a == "z" else 0.0
            x[p] += x[v] * dt_s + 0.5 * g * dt_s * dt_s
            x[v] += g * dt_s
    for a in ANGLES:
        if a in fields:
            x[fields.index(a)] += x[fields.index(f"{a}_dot")] * dt_s
    return x


def ground(x: np.ndarray, fields: tuple[str, ...], at_rest: bool,
           ground_z: float) -> float | None:
    """Contact with the ground (NED z ≥ ground_z), in place: the vehicle is put on it,
    its downward speed removed, and, `at_rest` (motors off), every speed and rate.
    Returns the speed it hit the ground at (0 if it slid along it), or None without
    contact."""
    z, vz = fields.index("z"), fields.index("vz")
    if x[z] < ground_z:
        return None
    impact = max(float(x[vz]), 0.0)
    x[z] = ground_z
    x[vz] = min(x[vz], 0.0)
    if at_rest:
        for a in "xyz":
            if a in fields:
                x[fields.index(f"v{a}")] = 0.0
        for a in ANGLES:
            if a in fields:
                x[fields.index(f"{a}_dot")] = 0.0
    return impact
