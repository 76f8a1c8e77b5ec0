"""Quadrotor model (paper §II-A, eqs. 1–4) and the plant integrator built on it."""

from __future__ import annotations

import casadi as ca

from codegen.attitude import gain_fields, plant_input, setpoint_fields
from codegen.layout import Signal, input_fields, state_fields
from codegen.params import Plant, Vehicle


def translational_acceleration(thrust, phi, theta, psi, vehicle: Vehicle):
    """Eqs. 1–3, NED (z down): [ẍ, ÿ, z̈] under thrust T with roll φ, pitch θ, yaw ψ."""
    m, g = vehicle.mass_kg, vehicle.gravity_m_s2
    a = thrust / m
    return ca.vertcat(
        -a * (ca.cos(phi) * ca.sin(theta) * ca.cos(psi) + ca.sin(phi) * ca.sin(psi)),
        -a * (ca.cos(phi) * ca.sin(theta) * ca.sin(psi) - ca.sin(phi) * ca.cos(psi)),
        g - a * ca.cos(phi) * ca.cos(theta),
    )


def angular_acceleration(torque, inertia):
    """Eq. 4: decoupled axes, [φ̈, θ̈, ψ̈] = τ / I (element-wise)."""
    return torque / ca.DM(inertia)


def planar_dynamics(x, u, vehicle: Vehicle):
    """Eqs. 1, 3, 4 restricted to the x–z plane (φ = ψ = 0): ẋ = f(x, u), the model of eq. 19.

    x = [x, ẋ, z, ż, θ, θ̇], u = [U1 = τθ, U2 = T].
    """
    acc = translational_acceleration(u[1], 0, x[4], 0, vehicle)
    theta_dd = angular_acceleration(u[0], vehicle.inertia_kg_m2[1])
    return ca.vertcat(x[1], acc[0], x[3], acc[2], x[5], theta_dd)


def spatial_dynamics(x, u, vehicle: Vehicle):
    """Eqs. 1–4 for ξ = [p, ṗ, (φ, θ, ψ), (φ̇, θ̇, ψ̇)], u = [T, τφ, τθ, τψ]."""
    acc = translational_acceleration(u[0], x[6], x[7], x[8], vehicle)
    ang = angular_acceleration(u[1:4], vehicle.inertia_kg_m2)
    return ca.vertcat(x[3:6], acc, x[9:12], ang)


def dynamics(dim: int, x, u, vehicle: Vehicle):
    return planar_dynamics(x, u, vehicle) if dim == 2 else spatial_dynamics(x, u, vehicle)


def rk4_step(f, x, u, h):
    """One classical Runge–Kutta step of ẋ = f(x, u) with u held (zero-order hold)."""
    k1 = f(x, u)
    k2 = f(x + h / 2 * k1, u)
    k3 = f(x + h / 2 * k2, u)
    k4 = f(x + h * k3, u)
    return x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)


def plant_function(dim: int, vehicle: Vehicle, plant: Plant, name: str, *,
                   attitude_loop: bool):
    """Generated plant: `substeps` RK4 steps of length h with the input held.

    attitude_loop=False: the input is u (torques and thrust), as an MPC commands it.
    attitude_loop=True: the input is a thrust + attitude setpoint with the attitude gains,
    and the attitude PD (codegen.attitude) is evaluated at every RK4 stage.
    h is a runtime input so the simulator can halve it (and call twice) to check that the
    integration has converged. Built as a CasADi fold over [x; input; h] so the C is a
    loop and the workspace stays small.
    """
    nx = len(state_fields(dim))
    substeps = plant.substeps_2d if dim == 2 else plant.substeps_3d
    if attitude_loop:
        inputs = (Signal("setpoint", setpoint_fields(dim)), Signal("k_att", gain_fields(dim)))
    else:
        inputs = (Signal("u", input_fields(dim)),)
    xs, hs = ca.SX.sym("x", nx), ca.SX.sym("h")
    ins = [ca.SX.sym(s.name, s.size) for s in inputs]

    def f(x, _):
        u = plant_input(dim, x, ins[0], ins[1]) if attitude_loop else ins[0]
        return dynamics(dim, x, u, vehicle)

    held = ca.vertcat(*ins, hs)
    step = ca.Function("rk4_step", [ca.vertcat(xs, held)],
                       [ca.vertcat(rk4_step(f, xs, None, hs), held)])
    x = ca.MX.sym("x", nx)
    ins_mx = [ca.MX.sym(s.name, s.size) for s in inputs]
    h = ca.MX.sym("h")
    x_next = step.fold(substeps)(ca.vertcat(x, *ins_mx, h))[:nx]
    signals_in = (Signal("x", state_fields(dim)), *inputs, Signal("h", ("h",)))
    signals_out = (Signal("x_next", state_fields(dim)),)
    fn = ca.Function(name, [x, *ins_mx, h], [x_next],
                     [s.name for s in signals_in], [s.name for s in signals_out])
    return fn, signals_in, signals_out, {"substeps": substeps,
                                         "h_default_s": plant.physics_period_s / substeps}
