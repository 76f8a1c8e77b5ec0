"""Named layouts of the vectors that cross the generated-code boundary.

Every input and output of a generated function is a dense column whose elements are named
here once; the manifest carries these names, so the harness and the SITL vehicle fill and
read buffers by name and no index is typed twice.
"""

from __future__ import annotations

from dataclasses import dataclass

AXES = {2: ("x", "z"), 3: ("x", "y", "z")}


@dataclass(frozen=True)
class Signal:
    """A named column (`columns` = 1), or a matrix whose every column has these fields
    (one column per physics period in the generated closed loops)."""

    name: str
    fields: tuple[str, ...]
    columns: int = 1

    @property
    def size(self) -> int:
        return len(self.fields)


def state_fields(dim: int) -> tuple[str, ...]:
    """Planar: [x, ẋ, z, ż, θ, θ̇] (paper §III-B); 3D: ξ of §II-A."""
    if dim == 2:
        return ("x", "vx", "z", "vz", "theta", "theta_dot")
    return ("x", "y", "z", "vx", "vy", "vz", "phi", "theta", "psi",
            "phi_dot", "theta_dot", "psi_dot")


def position_velocity_indices(dim: int) -> tuple[list[int], list[int]]:
    """Where the position and the velocity sit in state_fields(dim)."""
    return ([0, 2], [1, 3]) if dim == 2 else ([0, 1, 2], [3, 4, 5])


def input_fields(dim: int) -> tuple[str, ...]:
    """Planar: u = [U1 pitch torque, U2 thrust] (paper §III-B); 3D: [T, τφ, τθ, τψ]."""
    if dim == 2:
        return ("tau_theta", "thrust")
    return ("thrust", "tau_phi", "tau_theta", "tau_psi")


def reference_fields(dim: int) -> tuple[str, ...]:
    """Desired position, velocity and acceleration (eq. 5: O_d, Ȯ_d, Ö_d)."""
    ax = AXES[dim]
    return ax + tuple(f"v{a}" for a in ax) + tuple(f"a{a}" for a in ax)


def obstacle_slot_fields(dim: int) -> tuple[str, ...]:
    """One obstacle: centre, velocity, acceleration (NED), radius [m], active flag (0/1)."""
    return reference_fields(dim) + ("radius", "active")


def obstacle_fields(dim: int, slots: int) -> tuple[str, ...]:
    return tuple(f"o{i}.{f}" for i in range(slots) for f in obstacle_slot_fields(dim))


def boundary_axis_fields(dim: int) -> tuple[str, ...]:
    """The closed form's runtime parameters that are eq. 10's semi-axes, in axis order."""
    return ("a", "c") if dim == 2 else ("a", "b", "c")


def cbf_param_fields(dim: int) -> tuple[str, ...]:
    """Runtime parameters of the closed-form controller (units in codegen.params). 2D has
    no att_rate_ff (it flies the literal attitude law, θ̇d = 0) and no brake_ahead (its
    attitude lag is 0.057 s, not 0.3 s): docs/deviations.md."""
    if dim == 2:
        return ("kp", "kd", "kzp", "kzd", "k_att_p", "k_att_d",
                *boundary_axis_fields(2), "delta", "mu", "tilt_max", "up_min",
                *_CBF_SAFETY_FIELDS)
    return ("kp", "kd", "kzp", "kzd", "k_att_p", "k_att_d", "k_yaw_p", "k_yaw_d",
            "att_rate_ff", *boundary_axis_fields(3), "delta", "mu", "tilt_max", "up_min",
            *_CBF_SAFETY_FIELDS, "brake_ahead")


# Not in the paper (docs/deviations.md): radius-aware boundary, recovery, escape, speed cap,
# D⊥'s reading, the hard floor.
_CBF_SAFETY_FIELDS = ("r_vehicle", "radius_scale", "kappa", "k_escape", "escape_bias",
                      "v_max", "keep_outward", "floor_margin", "hard_floor")
