"""Quadrotor model (paper §II-A, eqs. 1–4) and the plant integrator built on it."""

from __future__ import annotations

import math
from typing import NamedTuple

import casadi as ca

from codegen.attitude import attitude_axes, axis_system, gain_fields, setpoint_fields
from codegen.expm import expm_function
from codegen.fixed_order import gauss_legendre
from codegen.layout import Signal, input_fields, position_velocity_indices, state_fields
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
    acc = attitude_acceleration(2, u[1], x[4:5], vehicle)
    theta_dd = angular_acceleration(u[0], vehicle.inertia_kg_m2[1])
    return ca.vertcat(x[1], acc[0], x[3], acc[1], x[5], theta_dd)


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
    """Generated plant: (x, input…, h) → the state one physics period on.

    attitude_loop=False: the input is u (torques and thrust), as an MPC commands it; eqs.
    1–4 by `rk4_substeps` RK4 steps of length h with u held.
    attitude_loop=True: the input is a thrust + attitude setpoint with the attitude gains,
    the attitude PD (codegen.attitude) acting continuously: one step of
    exact_attitude_step over the period h, as attitude_transition and exact_attitude_step
    compose it.
    h is a runtime input so the simulator can halve it (and call twice) to check that the
    integration has converged.
    """
    nx = len(state_fields(dim))
    x, h = ca.MX.sym("x", nx), ca.MX.sym("h")
    signals_out = (Signal("x_next", state_fields(dim)),)
    if attitude_loop:
        parts = attitude_plant(dim, vehicle, plant)
        inputs = (Signal("setpoint", setpoint_fields(dim)), Signal("k_att", gain_fields(dim)))
        ins = [ca.MX.sym(s.name, s.size) for s in inputs]
        x_next = parts.advance(x, ins[0], parts.transition(ins[1], h))
        baked = {"substeps": 1, "h_default_s": plant.physics_period_s,
                 "graded_levels": graded_levels(dim, plant), "gauss_nodes": plant.gauss_nodes}
    else:
        inputs = (Signal("u", input_fields(dim)),)
        xs, hs, us = ca.SX.sym("x", nx), ca.SX.sym("h"), ca.SX.sym("u", inputs[0].size)
        # a CasADi fold over [x; u; h], so the C is a loop and the workspace stays small
        step = ca.Function("rk4_step", [ca.vertcat(xs, us, hs)], [ca.vertcat(
            rk4_step(lambda x_, u_: dynamics(dim, x_, u_, vehicle), xs, us, hs), us, hs)])
        ins = [ca.MX.sym("u", inputs[0].size)]
        x_next = step.fold(plant.rk4_substeps)(ca.vertcat(x, ins[0], h))[:nx]
        baked = {"substeps": plant.rk4_substeps,
                 "h_default_s": plant.physics_period_s / plant.rk4_substeps}
    signals_in = (Signal("x", state_fields(dim)), *inputs, Signal("h", ("h",)))
    fn = ca.Function(name, [x, *ins, h], [x_next],
                     [s.name for s in signals_in], [s.name for s in signals_out])
    return fn, signals_in, signals_out, baked


# The exact attitude plant ------------------------------------------------------------
#
# Under the attitude PD with its setpoint held, each attitude axis is the linear system
# ẏ = A y, y = [θ, θ̇, θd, θ̇d] (codegen.attitude.axis_system), solved exactly by exp(A t).
# The translational acceleration (eqs. 1–3) is then a function of time alone, integrated by
# Gauss–Legendre quadrature with the exact angles at the nodes: v(h) = v + ∫ a dt,
# p(h) = p + v h + ∫ (h − t) a dt. The fast mode −k_d/I (−2·10⁴ 1/s in 2D, −3·10⁵ in 3D)
# lives in the first few of its time constants after each setpoint change, so the nodes
# sit on a dyadic mesh graded towards t = 0, and the part of the quadrature error linear
# in the angles is removed exactly: ∫ θ dt and ∫ (h − t) θ dt come from the same
# exponential, and the quadrature's error on them, times ∂a/∂angles at the period's start,
# is added back (a control variate; what is left is second order in the fast mode).


class AttitudePlant(NamedTuple):
    transition: ca.Function  # (k_att, h) → phi: the exponentials, once per gains and h
    advance: ca.Function  # (x, setpoint, phi) → x_next: one physics period


def graded_levels(dim: int, plant: Plant) -> int:
    return plant.graded_levels_2d if dim == 2 else plant.graded_levels_3d


def gauss_unit(q: int) -> tuple[list[float], list[float]]:
    """The q-point Gauss–Legendre nodes c_i and weights on [0, 1] (fixed_order: they are
    baked into generated/, so no LAPACK)."""
    c, w = gauss_legendre(q)
    return [(v + 1) / 2 for v in c], [v / 2 for v in w]


def graded_nodes(q: int, levels: int) -> tuple[list[float], list[float], list[tuple[int, int]]]:
    """Nodes and weights on the unit period: q-point Gauss–Legendre on [0, 2⁻ᴸ] and on each
    [2⁻ᵐ, 2¹⁻ᵐ], m = L … 1 (L = levels). Also, per node, (m, i): the node is 2⁻ᵐ (1 + c_i)
    (m ≥ 1) or 2⁻ᴸ c_i (m = 0), c_i the i-th Gauss node on [0, 1] (gauss_unit)."""
    c, w = gauss_unit(q)
    L = levels
    nodes, weights, where = [], [], []
    for i in range(len(c)):
        nodes.append(c[i] / 2**L)
        weights.append(w[i] / 2**L)
        where.append((0, i))
    for m in range(L, 0, -1):
        for i in range(len(c)):
            nodes.append((1 + c[i]) / 2**m)
            weights.append(w[i] / 2**m)
            where.append((m, i))
    return [float(v) for v in nodes], [float(v) for v in weights], where


def _systems(dim: int, vehicle: Vehicle) -> list[tuple[int, float]]:
    """The distinct (gain pair, inertia) of the axes: roll and pitch share one if Ix = Iy."""
    return sorted({(g, vehicle.inertia_kg_m2[i]) for _, g, i in attitude_axes(dim)})


def attitude_plant(dim: int, vehicle: Vehicle, plant: Plant) -> AttitudePlant:
    """The exact attitude plant as two generated-code pieces (see the comment above)."""
    transition = attitude_transition(dim, vehicle, plant)
    return AttitudePlant(transition, exact_attitude_step(dim, vehicle, plant, transition))


def attitude_transition(dim: int, vehicle: Vehicle, plant: Plant) -> ca.Function:
    """(k_att, h) → phi = [h; per system: the θ row of exp(A t) at each node (n × 4); the θ
    and θ̇ rows of exp(A h) (2 × 4); the correction rows, ∫θ and ∫(h − t)θ minus their
    quadrature (2 × 4)], every row acting on [θ, θ̇, θd, θ̇d] at the period's start."""
    q, L = plant.gauss_nodes, graded_levels(dim, plant)
    nodes, weights, where = graded_nodes(q, L)
    # MX, the exponentials called (one function per matrix size), so the C stays small
    k_att, h = ca.MX.sym("k_att", len(gain_fields(dim))), ca.MX.sym("h")
    exp4, exp6 = (expm_function(n_, plant.expm_squarings) for n_ in (4, 6))
    kp, kd, inertia_sym = ca.SX.sym("kp"), ca.SX.sym("kd"), ca.SX.sym("I")
    system = ca.Function("axis_system", [kp, kd, inertia_sym],
                         [axis_system(kp, kd, inertia_sym)])
    rows_of = []
    for g, inertia in _systems(dim, vehicle):
        a = system(k_att[2 * g], k_att[2 * g + 1], inertia)
        # Balanced: the exponentials and their products are taken of D A D⁻¹, D = diag(d),
        # θ̇ scaled by 1/ω, ω ≈ √(k_p/I) + 1 s⁻¹, which turns the entries 1 and k_p/I into
        # ω and k_p/(I ω): the scaling step then takes the squarings the dynamics need
        # (rates √(k_p/I) and k_d/I), not those of k_p/I (each squaring doubles the rounding
        # error). The rows are brought back by D (exp(A t) = D⁻¹ exp(D A D⁻¹ t) D). ω is a
        # power of 2, as in LAPACK's balancing, so that scaling by D rounds nothing.
        omega = 2 ** ca.floor(ca.log(ca.sqrt(k_att[2 * g] / inertia) + 1) / math.log(2) + 0.5)
        d4 = ca.vertcat(1, 1 / omega, 1, 1 / omega)
        d6 = ca.vertcat(d4, 1, 1)
        # [y; ∫θ; ∫∫θ]: the integrals of θ ride along as two more states
        aug = ca.vertcat(ca.horzcat(a, ca.MX(4, 2)), ca.horzcat(1, ca.MX(1, 5)),
                         ca.horzcat(ca.MX(1, 4), 1, 0))
        a_b = ca.diag(d4) @ a @ ca.diag(1 / d4)
        aug_b = ca.diag(d6) @ aug @ ca.diag(1 / d6)
        # The mesh's edges by squaring: dyadic[m] = exp(aug h 2⁻ᵐ), m = 0 … L (balanced)
        dyadic = [exp6(aug_b * (h / 2**L))]
        for _ in range(L):
            dyadic.append(dyadic[-1] @ dyadic[-1])
        dyadic = dyadic[::-1]
        # Each Gauss node's offset, the same way: gauss[i][m − 1] = exp(a c_i h 2⁻ᵐ)
        gauss = []
        for ci in gauss_unit(q)[0]:
            e = [exp4(a_b * (float(ci) * h / 2**L))]
            for _ in range(L - 1):
                e.append(e[-1] @ e[-1])
            gauss.append(e[::-1])
        node_rows = []
        for m, i in where:
            g_row = gauss[i][L - 1 if m == 0 else m - 1][0, :]
            node_rows.append(g_row if m == 0 else g_row @ dyadic[m][:4, :4])
        # back from the balanced coordinates: θ's row (d₀ = 1) by D on the right
        node_rows = ca.vertcat(*node_rows) @ ca.diag(d4)
        end = ca.diag(1 / d6[[0, 1, 4, 5]]) @ dyadic[0][[0, 1, 4, 5], :4] @ ca.diag(d4)
        t = h * ca.DM(nodes)
        w = h * ca.DM(weights)
        correction = ca.vertcat(end[2, :] - w.T @ node_rows,
                                end[3, :] - (w * (h - t)).T @ node_rows)
        rows_of.append(ca.vertcat(ca.vec(node_rows.T), ca.vec(end[:2, :].T),
                                  ca.vec(correction.T)))
    return ca.Function("attitude_transition", [k_att, h], [ca.vertcat(h, *rows_of)],
                       ["k_att", "h"], ["phi"])


def exact_attitude_step(dim: int, vehicle: Vehicle, plant: Plant,
                        transition: ca.Function) -> ca.Function:
    """(x, setpoint, phi) → the state one period on: the angles and rates from exp(A h),
    the velocity and position by the quadrature plus the control variate."""
    nodes, weights, _ = graded_nodes(plant.gauss_nodes, graded_levels(dim, plant))
    n = len(nodes)
    systems = _systems(dim, vehicle)
    size = 4 * (n + 4)
    fields = state_fields(dim)
    pos, vel = position_velocity_indices(dim)
    x, sp = ca.SX.sym("x", len(fields)), ca.SX.sym("setpoint", len(setpoint_fields(dim)))
    phi = ca.SX.sym("phi", transition.size1_out(0))
    hp = phi[0]
    sf = setpoint_fields(dim)
    angle_at, ends, corr = [], [], []
    for name, g, i in attitude_axes(dim):
        k = systems.index((g, vehicle.inertia_kg_m2[i]))
        block = phi[1 + k * size:1 + (k + 1) * size]
        node_rows = ca.reshape(block[:4 * n], 4, n).T
        end = ca.reshape(block[4 * n:4 * n + 8], 4, 2).T
        cor = ca.reshape(block[4 * n + 8:], 4, 2).T
        y0 = ca.vertcat(x[fields.index(name)], x[fields.index(f"{name}_dot")],
                        sp[sf.index(f"{name}_d")], sp[sf.index(f"{name}_dot_d")])
        angle_at.append(node_rows @ y0)
        ends.append(end @ y0)
        corr.append(cor @ y0)
    angle_names = [a for a, _, _ in attitude_axes(dim)]
    x0_angles = ca.vertcat(*(x[fields.index(a)] for a in angle_names))
    thrust = sp[sf.index("thrust")]
    acc0 = attitude_acceleration(dim, thrust, x0_angles, vehicle)
    jac = ca.jacobian(acc0, x0_angles)
    t = hp * ca.DM(nodes)
    w = hp * ca.DM(weights)
    dv = jac @ ca.vertcat(*(c[0] for c in corr))
    dp = jac @ ca.vertcat(*(c[1] for c in corr))
    for j in range(n):
        a_j = attitude_acceleration(dim, thrust, ca.vertcat(*(an[j] for an in angle_at)),
                                    vehicle)
        dv += w[j] * a_j
        dp += w[j] * (hp - t[j]) * a_j
    x_next = ca.SX(x)
    for ax in range(dim):
        x_next[pos[ax]] = x[pos[ax]] + x[vel[ax]] * hp + dp[ax]
        x_next[vel[ax]] = x[vel[ax]] + dv[ax]
    for a, e in zip(angle_names, ends):
        x_next[fields.index(a)] = e[0]
        x_next[fields.index(f"{a}_dot")] = e[1]
    return ca.Function("exact_attitude_step", [x, sp, phi], [x_next],
                       ["x", "setpoint", "phi"], ["x_next"])


def attitude_acceleration(dim: int, thrust, angles, vehicle: Vehicle):
    """Eqs. 1–3 at the given attitude: [ẍ, z̈] (2D, angles = [θ]) or [ẍ, ÿ, z̈] (3D)."""
    if dim == 2:
        acc = translational_acceleration(thrust, 0, angles[0], 0, vehicle)
        return ca.vertcat(acc[0], acc[2])
    return translational_acceleration(thrust, angles[0], angles[1], angles[2], vehicle)
