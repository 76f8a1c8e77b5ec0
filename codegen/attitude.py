"""Attitude loop: the inner loop of the closed-form cascade (pitch gains read as torques).

With the paper's torque gains the loop's fast pole sits at −k_d/I (−2·10⁴ 1/s in 2D): no
sampled loop below ~20 kHz realises it (a 1 kHz zero-order hold diverges within 0.1 s).
So the simulated vehicle evaluates this law continuously, inside the plant integrator, as
the fast inner loop of a flight stack would; the generated controller still reports the
torques it implies at the sampling instant.

The derivative term acts on the error rate θ̇d − θ̇, as eq. 5 does for position; the
3D controller scales its θ̇d by the runtime parameter att_rate_ff; the 2D one sends
θ̇d = 0. With θ̇d = 0 the law is the literal τ = k_p (θd − θ) − k_d θ̇, whose attitude
response is a lag of k_d/k_p: 0.057 s in 2D (stable), 0.3 s with the 3D gains, where
the position loop over it (0.3 s³ + s² + 10 s + 60) fails Routh's test and diverges.
The 3D default is therefore 1.
"""

from __future__ import annotations

import casadi as ca


def attitude_pd(angle_d, angle, rate_d, rate, k_p, k_d):
    """τ = k_p (θd − θ) + k_d (θ̇d − θ̇) [N·m] per axis (torque reading of the paper's gains)."""
    return k_p * (angle_d - angle) + k_d * (rate_d - rate)


def axis_system(k_p, k_d, inertia) -> ca.SX:
    """The attitude loop of one axis as a linear system: d/dt [θ, θ̇, θd, θ̇d] = A [θ, θ̇, θd, θ̇d]
    with the setpoints held (eq. 4 under attitude_pd, θ̈ = τ / I): the matrix A (4 × 4)."""
    y = ca.SX.sym("y", 4)
    theta_dd = attitude_pd(y[2], y[0], y[3], y[1], k_p, k_d) / inertia
    return ca.substitute(ca.jacobian(ca.vertcat(y[1], theta_dd, 0, 0), y), y, ca.DM.zeros(4))


def setpoint_fields(dim: int) -> tuple[str, ...]:
    """Thrust [N], attitude [rad] and attitude-rate [rad/s] setpoints of the inner loop."""
    if dim == 2:
        return ("thrust", "theta_d", "theta_dot_d")
    return ("thrust", "phi_d", "theta_d", "psi_d", "phi_dot_d", "theta_dot_d", "psi_dot_d")


def gain_fields(dim: int) -> tuple[str, ...]:
    return ("k_att_p", "k_att_d") if dim == 2 else ("k_att_p", "k_att_d", "k_yaw_p", "k_yaw_d")


def attitude_axes(dim: int) -> list[tuple[str, int, int]]:
    """(angle field, gain pair of gain_fields, inertia index) per attitude axis: roll and
    pitch under the attitude gains, yaw under the yaw gains."""
    if dim == 2:
        return [("theta", 0, 1)]
    return [("phi", 0, 0), ("theta", 0, 1), ("psi", 1, 2)]


def plant_input(dim: int, x, setpoint, gains):
    """The plant input u (layout.input_fields) that the attitude loop applies at state x."""
    if dim == 2:
        tau = attitude_pd(setpoint[1], x[4], setpoint[2], x[5], gains[0], gains[1])
        return ca.vertcat(tau, setpoint[0])
    pairs = [g for _, g, _ in attitude_axes(dim)]
    k_p = ca.vertcat(*(gains[2 * g] for g in pairs))
    k_d = ca.vertcat(*(gains[2 * g + 1] for g in pairs))
    tau = attitude_pd(setpoint[1:4], x[6:9], setpoint[4:7], x[9:12], k_p, k_d)
    return ca.vertcat(setpoint[0], tau)
