"""Closed-form CBF controller (paper §II-A eq. 5, §III-A eqs. 10–15) and its cascade.

Obstacles are handled in relative coordinates d = O − P, ḋ = Ȯ − Ṗ (vehicle minus
obstacle; the paper writes eqs. 11–13 for a static one): for a static obstacle this is
exactly eqs. 11–13, and for a moving one the filter acts on the relative acceleration
d̈ = Ö − P̈. Each obstacle has its own constant M_i, the paper's M with the boundary
inflated by the obstacle's and the vehicle's radii; in D⊥ a recovery and a tangential
escape term are added to eq. 13, and the least change of that command that keeps the
eq.-18 bound of each of the dim active barriers of least h1 is flown (docs/deviations.md,
"Closed-form fixes"), within the airframe's thrust, and never at the cost of a hard floor
at contact + a margin ("A hard floor under δ").
"""

from __future__ import annotations

import functools
import itertools
from typing import NamedTuple

import casadi as ca

from codegen.attitude import gain_fields, plant_input, setpoint_fields
from codegen.layout import (Signal, boundary_axis_fields, cbf_param_fields, input_fields,
                            obstacle_fields, obstacle_slot_fields, position_velocity_indices,
                            reference_fields, state_fields)
from codegen.models import translational_acceleration
from codegen.params import ClosedFormCBF, Vehicle

H1_NONE = 1e30  # h1 reported when no obstacle slot is active (the filter is then off)
_TINY = 1e-300  # guards the divisions at d = 0 and T = 0, points that are collisions already
_DEGENERATE = 1e-12  # rows this close to dependent give no candidate of all_barriers
_FEASIBLE = 1e-9  # m/s², a row met to this is met (rounding of the equality solves)


def _root(x):
    """√x for x > 0, else 0, with derivative 0 there (the θ̇d sweep differentiates it; √ at
    0 would give NaN)."""
    return ca.if_else(x > 0, ca.sqrt(x), 0)


def _norm(v):
    """‖v‖, with derivative 0 at v = 0 (`_root`)."""
    return _root(ca.dot(v, v))


def boundary_axes(P, dim: int):
    """The semi-axes of eq. 10's M from the runtime parameters: (a, c) in 2D, (a, b, c)."""
    return ca.vertcat(*(P[k] for k in boundary_axis_fields(dim)))


def boundary_matrix(axes):
    """Eq. 10: M = diag(1/a², 1/c²) (3D: diag(1/a², 1/b², 1/c²)), axes in metres."""
    return ca.diag(1 / axes**2)


def floor_matrix(contact, delta, dim: int):
    """Not in the paper: the M of an obstacle's hard floor, (δ/R²) I, whose rest boundary
    dᵀM d = δ is the sphere ‖d‖ = R, R [m] the contact distance (both radii) + the floor's
    margin. At the level δ, so that eqs. 11–15 and the recovery read it as any barrier."""
    return (delta / contact**2) * ca.SX.eye(dim)


def stopping_speed(gap, lag, decel):
    """Not in the paper: the largest closing speed [m/s] from which the vehicle stops within
    `gap` [m], braking at `decel` [m/s²] after `lag` [s]: v·lag + v²/(2 decel) = gap.

    The root as 2·gap/(√(lag² + 2 gap/decel) + lag): no ∞ − ∞ for an infinite lag (no
    attitude stiffness, k_θp = 0; v = 0) and no 0/0 at zero gap, lag or decel."""
    gap = ca.fmax(gap, 0)
    return 2 * gap / ca.fmax(ca.sqrt(lag**2 + 2 * gap / ca.fmax(decel, _TINY)) + lag, _TINY)


def limit_closing(vel_sp, towards, obstacle_vel, v_stop):
    """Not in the paper: the velocity setpoint's closing speed on an obstacle, the part of
    v_sp − Ȯᵢ along the unit vector `towards` it, capped at v_stop (PX4's collision
    prevention limits its velocity setpoint the same way)."""
    closing = ca.dot(vel_sp - obstacle_vel, towards)
    return vel_sp - ca.fmax(closing - v_stop, 0) * towards


def pd_law(pos, vel, pos_d, vel_d, acc_d, k_pos, k_vel):
    """Eq. 5, per axis: u* = Ö_d + k_d (Ȯ_d − Ȯ) + k_p (O_d − O)."""
    return acc_d + k_vel * (vel_d - vel) + k_pos * (pos_d - pos)


def limit_speed(u_star, vel_sp, k_vel, v_max):
    """Not in the paper: eq. 5 read as a flight stack's cascade, u* = Ö_d + k_d (v_sp − Ȯ)
    with v_sp = Ȯ_d + (k_p/k_d)(O_d − O), and v_sp capped at v_max [m/s] (PX4's
    MPC_XY_VEL_MAX). Far behind the reference, eq. 5 alone commands k_p times the error
    and the vehicle catches up at several m/s, faster than the 30° tilt limit can brake
    within the boundary. Within the cap u* is eq. 5 exactly."""
    speed = ca.norm_2(vel_sp)
    over = (1 - v_max / ca.fmax(speed, _TINY)) * vel_sp
    return ca.if_else(speed > v_max, u_star - k_vel * over, u_star)


def barrier_h1(d, d_dot, M, mu):
    """Eq. 11: h1 = dᵀ M d + μ dᵀ M ḋ, evaluated as dᵀ M (d + μ ḋ)."""
    return ca.dot(d, M @ (d + mu * d_dot))


def barrier_h1_dot(d, d_dot, d_ddot, M, mu):
    """Eq. 12: ḣ1 = 2 dᵀ M ḋ + μ ḋᵀ M ḋ + μ dᵀ M d̈."""
    return 2 * ca.dot(d, M @ d_dot) + mu * ca.dot(d_dot, M @ d_dot) + mu * ca.dot(d, M @ d_ddot)


def outward_normal(d, M):
    """Eqs. 14–15 in one vector: Π_M = M d (dᵀ M² d)⁻¹ dᵀ M = n nᵀ with n = M d/‖M d‖, so
    Π_M v = n (nᵀv) and Π_M⊥ v = v − n (nᵀv); n = 0 at d = 0 (a collision already)."""
    Md = M @ d
    return Md / ca.fmax(ca.norm_2(Md), _TINY)


def projection_filter(n, d_dot, d_ddot_nominal, mu):
    """Eq. 13, D⊥ branch: d̈ = −(2/μ) Π_M ḋ + Π_M⊥ d̈*, which makes ḣ1 = μ ḋᵀMḋ (eq. 18);
    with Π_M = n nᵀ (`outward_normal`) it is d̈* + (−(2/μ) nᵀḋ − nᵀd̈*) n."""
    return d_ddot_nominal + (-(2 / mu) * ca.dot(n, d_dot) - ca.dot(n, d_ddot_nominal)) * n


def inflated_axes(axes, rho, delta):
    """Not in the paper: semi-axes of an obstacle's own M_i (eq. 10's form) such that its rest
    boundary dᵀM_i d = δ has semi-axes a√δ + ρ (ρ [m], the obstacle's and the vehicle's
    radii), so that a point obstacle's ellipse is kept from the obstacle's surface."""
    return axes + rho / ca.sqrt(delta)


def recovery(n, h1, delta, kappa):
    """Not in the paper: κ (δ − h1)₊ n along n = M d/‖M d‖, added to eq. 13 in D⊥.

    dᵀM n = ‖M d‖, so ḣ1 = μ ḋᵀMḋ + μ κ (δ − h1)₊ ‖M d‖ > 0 below δ: eq. 18 alone only
    keeps h1 from falling, this drives it back to δ. κ in m/s².
    """
    return kappa * ca.fmax(delta - h1, 0) * n


def passing_side(n):
    """A fixed turn of the outward normal n into the boundary's tangent space: about the
    plane's normal y in 2D (−n_z, n_x), about the vertical in 3D (n × z = (n_y, −n_x, 0)).

    Flying north at an obstacle, this is up (2D) or east, a turn to the right (3D). Two
    vehicles meeting head-on with the same rule see opposite normals and so pass each other
    on opposite sides, as ships do under the rule of turning to starboard.
    """
    if n.shape[0] == 2:
        return ca.vertcat(-n[1], n[0])
    return ca.vertcat(n[1], -n[0], 0)


def tangential_escape(n, d_ddot_nominal, k_escape, bias):
    """Not in the paper: a way out of eq. 13's dead-lock, in the tangent space only.

    Eq. 13 removes b = (−nᵀ d̈*)₊, the part of the nominal command that points into the
    obstacle, and keeps its tangent part Π_M⊥ d̈*; where the nominal points straight in,
    nothing is left and the vehicle stops. This tops the tangent part up to k_escape·b,
    along v = Π_M⊥ d̈* + bias·b·passing_side(n): the command's own way round if it has one,
    else the fixed side. A command already k_escape·b or more along the boundary is left
    as eq. 13 makes it. dᵀM v = 0, so eq. 18's ḣ1 is unchanged.
    """
    into = ca.dot(n, d_ddot_nominal)
    blocked = ca.fmax(-into, 0)
    along = d_ddot_nominal - into * n  # Π_M⊥ d̈*
    v = along + bias * blocked * passing_side(n)
    top_up = ca.fmax(k_escape * blocked - _norm(along), 0)
    return top_up * v / ca.fmax(_norm(v), _TINY)


def safe_acceleration(n, d_dot, d_ddot_nominal, h1, P):
    """The filter flown in D⊥: eq. 13 + recovery + tangential escape (both not in the paper)."""
    return (projection_filter(n, d_dot, d_ddot_nominal, P["mu"])
            + recovery(n, h1, P["delta"], P["kappa"])
            + tangential_escape(n, d_ddot_nominal, P["k_escape"], P["escape_bias"]))


def most_relevant(keys, slots, k: int):
    """Issue 10: the k obstacle slots of least key (`relevance`: h1 of each active slot, a
    floor's depth first, H1_NONE for the others), in that order, as onboard code keeps a
    fixed budget of barriers.

    Branch-free: each slot's rank among the others (a tie goes to the lower slot, so the
    ranks are a permutation), then output j is Σᵢ [rankᵢ = j] slotᵢ, a product rather than
    an if_else because it is cheaper in the C and exact (1·s, 0·s and sums with 0 are) for
    the finite slots the harness and the vehicle hand over. Returns (chosen, first): the k
    slot vectors and the slot number of the first.
    """
    n = len(keys)
    rank = [sum(keys[j] <= keys[i] if j < i else keys[j] < keys[i] for j in range(n) if j != i)
            for i in range(n)]
    chosen = [sum((r == j) * s for r, s in zip(rank, slots)) for j in range(k)]
    return chosen, sum((r == 0) * i for i, r in enumerate(rank))


def in_filter_region(h1, breaks_row, P):
    """Eq. 13's D⊥, which the paper does not define: h1 < δ, and (keep_outward = 1) the
    nominal command breaks the barrier's row (ḣ1 would fall short of eq. 18's μ ḋᵀMḋ +
    the recovery). Read literally (keep_outward = 0, D⊥ = {h1 < δ}), eq. 13 also replaces
    a command that leaves the obstacle: the normal velocity is damped at 2/μ, the recovery
    brings h1 towards δ only asymptotically, and the vehicle stays on the boundary with
    the reference pointing away from the obstacle. Where the nominal breaks the row, eq. 13
    is the least change that meets it, so it is the CBF-QP of one barrier."""
    return ca.logic_and(h1 < P["delta"], ca.logic_or(P["keep_outward"] < 0.5, breaks_row))


def barrier_row(n, d_dot, h1, P):
    """Not in the paper: what eq. 13 + recovery set along n = M d/‖M d‖, as the bound β of
    one barrier's row: nᵀd̈ = β = −(2/μ) nᵀḋ + κ (δ − h1)₊ (Π_M ḋ = n nᵀḋ, eq. 15).

    nᵀd̈ ≥ β is ḣ1 ≥ μ ḋᵀMḋ + μ κ (δ − h1)₊ ‖M d‖ (eq. 18 with the recovery, as a bound):
    the condition `all_barriers` keeps for every active barrier at once.
    """
    return -(2 / P["mu"]) * ca.dot(n, d_dot) + P["kappa"] * ca.fmax(P["delta"] - h1, 0)


def _equality_candidate(a0, rows):
    """min ‖a − a0‖ subject to nᵢᵀa = bᵢ for the given rows (one, two or, in 3D, three):
    (a, solvable). Two rows by their 2×2 Gram matrix; three in 3D fix a alone (Cramer)."""
    if len(rows) == 1:
        (n, b), = rows
        return a0 + (b - ca.dot(n, a0)) * n, ca.SX(1)
    if len(rows) == 2:
        (n1, b1), (n2, b2) = rows
        c = ca.dot(n1, n2)
        det = 1 - c**2
        r1, r2 = b1 - ca.dot(n1, a0), b2 - ca.dot(n2, a0)
        safe = ca.fmax(det, _DEGENERATE)
        return a0 + ((r1 - c * r2) * n1 + (r2 - c * r1) * n2) / safe, det > _DEGENERATE
    (n1, b1), (n2, b2), (n3, b3) = rows
    c23, c31, c12 = ca.cross(n2, n3), ca.cross(n3, n1), ca.cross(n1, n2)
    det = ca.dot(n1, c23)
    safe = ca.if_else(det < 0, ca.fmin(det, -_DEGENERATE), ca.fmax(det, _DEGENERATE))
    return (b1 * c23 + b2 * c31 + b3 * c12) / safe, ca.fabs(det) > _DEGENERATE


def _least_change(centre, start, rows, active, score):
    """The candidate of least `score` (the candidate as the airframe takes it, its
    violation, its distance; the violation compared within _FEASIBLE) among `start` and
    the solutions nearest `centre` of every set of ≤ dim of the active rows taken as
    equalities (_equality_candidate): the best, as score takes it."""
    dim = centre.shape[0]
    best, best_v, best_dist = score(start)
    for k in range(1, dim + 1):
        for subset in itertools.combinations(range(len(rows)), k):
            a, ok = _equality_candidate(centre, [rows[i] for i in subset])
            ok = functools.reduce(ca.logic_and, (active[i] for i in subset), ok)
            a, v, dist = score(a)
            take = ca.logic_and(ok, ca.logic_or(
                v < best_v - _FEASIBLE, ca.logic_and(v <= best_v + _FEASIBLE, dist < best_dist)))
            best = ca.if_else(take, a, best)
            best_v, best_dist = ca.if_else(take, v, best_v), ca.if_else(take, dist, best_dist)
    return best


def violation(a, rows, active):
    """The worst amount by which `a` breaks an active row nᵢᵀa ≥ bᵢ (0 if it meets all)."""
    return ca.mmax(ca.vertcat(0, *(ca.if_else(on, b - ca.dot(n, a), 0)
                                   for (n, b), on in zip(rows, active))))


def all_barriers(a0, rows, active, floor_rows, floor_on, reach, flown):
    """Not in the paper: the least change of a0 that keeps every active barrier's row,
    min ‖a − a0‖² subject to nᵢᵀa ≥ bᵢ for each active i (a QP, solved exactly), among
    the accelerations the airframe can fly, and never at the cost of an active floor row
    (`floor_matrix`).

    Its solution lies on at most dim of the rows, so it is the nearest to a0 among the
    solutions of every set of ≤ dim rows taken as equalities that meet all the others: a
    fixed enumeration, branch-free, no iteration (`_least_change`). Each candidate is
    taken as `reach` leaves it (the airframe's thrust, `limit_thrust`): two nearly opposed
    rows that both push out (a vehicle squeezed between two boundaries) meet only far out
    along their bisector, ‖a‖ ~ 1/sin of the angle between them, and the airframe flies
    that as far as its thrust goes. a0 itself (no row binding) is the first candidate and
    is kept whenever it meets every row, so one active barrier gives eq. 13 (+ recovery,
    escape) exactly. Rows that cannot all be met leave the candidate of least worst
    violation.

    That command is kept if what the vehicle flies of it (`flown`: the tilt limit, which
    may clip a command into a floor) meets every active floor row. Else δ and the
    reference give way: the floor rows are met by the least change of hover (a = 0), by
    the same enumeration, the candidate nearest δ's command among those that meet them
    (far from hover, the reference's pull would be clipped by the tilt limit into the
    floor it was to keep off).
    """
    def score(a, rows, on, near, judged=lambda a: a):
        a = reach(a)
        return a, violation(judged(a), rows, on), ca.sumsqr(a - near)

    safe = _least_change(a0, a0, rows, active, lambda a: score(a, rows, active, a0))
    return _least_change(ca.DM.zeros(a0.shape), safe, floor_rows, floor_on,
                         lambda a: score(a, floor_rows, floor_on, safe, flown))


def limit_thrust(acc, thrust_max, vehicle: Vehicle):
    """Not in the paper: `acc` (NED) as the airframe can fly it, thrust at most thrust_max
    [N]: the specific force's vertical part g − a_z kept within ±thrust_max/m first, then
    its horizontal part scaled into what is left (a flight stack's thrust limit keeps the
    vertical first, as PX4's does). acc itself where it is within the limit."""
    g, f_max = vehicle.gravity_m_s2, thrust_max / vehicle.mass_kg
    up = g - acc[-1]
    vertical = ca.fmin(ca.fmax(up, -f_max), f_max)
    horizontal = acc[:-1]
    room, hh = ca.fmax(f_max**2 - vertical**2, 0), ca.sumsqr(horizontal)  # squared
    scale = ca.if_else(hh > room, _root(room / hh), 1)  # one root; exactly 1 if unlimited
    # a_z moved by the vertical's change, not g − vertical: exactly a_z where unlimited
    return ca.vertcat(horizontal * scale, acc[-1] + (up - vertical))


def limit_torque(u, dim: int, torque_max):
    """Not in the paper: u (layout.input_fields) with each torque within ±torque_max
    [N·m]; the thrust is the setpoint's, already within the airframe's."""
    lo, hi = -torque_max, torque_max
    if dim == 2:
        return ca.vertcat(ca.fmin(ca.fmax(u[0], lo), hi), u[1])
    return ca.vertcat(u[0], ca.fmin(ca.fmax(u[1:], lo), hi))


class AirframeLimits(NamedTuple):
    """The most the closed-form cascade commands, baked into its generated C."""

    thrust_max_n: float
    torque_max_n_m: float


def airframe_limits(cbf: ClosedFormCBF, vehicle: Vehicle) -> AirframeLimits:
    """codegen.params.ClosedFormCBF's limits in newtons; refused if the vehicle could not
    hover on that thrust or the torque bound is not positive."""
    if not cbf.thrust_max_to_weight > 1:
        raise ValueError(f"thrust_max_to_weight must be > 1 (the vehicle must hover), got "
                         f"{cbf.thrust_max_to_weight!r}")
    if not cbf.torque_max_n_m > 0:
        raise ValueError(f"torque_max_n_m must be > 0, got {cbf.torque_max_n_m!r}")
    return AirframeLimits(cbf.thrust_max_to_weight * vehicle.mass_kg * vehicle.gravity_m_s2,
                          cbf.torque_max_n_m)


def limit_tilt(acc, tilt_max, up_min, vehicle: Vehicle):
    """Keep the thrust vector inside a cone of half-angle tilt_max [rad] about "up".

    The vertical part g − a_z is floored at up_min [m/s²] (never invert, and keep away
    from the point T = 0 where the attitude is undefined) and the horizontal part is
    scaled to at most (g − a_z)·tan(tilt_max). tilt_max ≥ π/2 disables both, the paper's
    literal cascade. Not in the paper: a flight stack's tilt limit and minimum thrust (PX4
    MPC_TILTMAX_AIR, MPC_THR_MIN), see docs/deviations.md.
    """
    g = vehicle.gravity_m_s2
    horizontal, vertical = acc[:-1], ca.fmax(g - acc[-1], up_min)
    norm = ca.norm_2(horizontal)
    cap = vertical * ca.tan(ca.fmin(tilt_max, 1.5))
    scale = ca.if_else(norm > cap, cap / ca.fmax(norm, _TINY), 1)
    limited = ca.vertcat(scale * horizontal, g - vertical)
    return ca.if_else(tilt_max < ca.pi / 2, limited, acc)


def thrust_and_attitude(acc, vehicle: Vehicle):
    """Thrust and attitude (not given in the paper) that realise acceleration `acc` (NED), yaw 0.

    T = m ‖(aₓ, a_y, g − a_z)‖, θd = atan2(−aₓ, g − a_z), φd = asin(a_y m / T);
    in 2D acc = (aₓ, a_z) and only θd is returned.
    """
    m, g = vehicle.mass_kg, vehicle.gravity_m_s2
    ax, az = acc[0], acc[-1]
    ay = acc[1] if acc.shape[0] == 3 else 0
    thrust = m * ca.sqrt(ax**2 + ay**2 + (g - az) ** 2)
    theta_d = ca.atan2(-ax, g - az)
    if acc.shape[0] == 2:
        return thrust, theta_d
    phi_d = ca.asin(ca.fmin(1, ca.fmax(-1, ay * m / ca.fmax(thrust, _TINY))))
    return thrust, ca.vertcat(phi_d, theta_d, 0)


def motion_rates(x, ref, slots, thrust, vehicle: Vehicle, dim: int):
    """d/dt of (x, ref, slots) along the model's motion: the reference and the obstacles at
    constant acceleration, the vehicle accelerating as eqs. 1–3 give for `thrust` at its
    current attitude (its attitude and rates are held: the inner loop moves them)."""
    pos_i, vel_i = position_velocity_indices(dim)
    angles = (0, x[4], 0) if dim == 2 else (x[6], x[7], x[8])
    acc_now = translational_acceleration(thrust, *angles, vehicle)
    x_rate = ca.SX.zeros(x.shape)
    x_rate[pos_i], x_rate[vel_i] = x[vel_i], acc_now[[0, 2]] if dim == 2 else acc_now
    return ca.vertcat(x_rate, ref[dim:], ca.SX.zeros(dim),
                      *(ca.vertcat(oi[dim:3 * dim], ca.SX.zeros(dim + 2)) for oi in slots))


def attitude_rate(acc, wrt, rate, vehicle: Vehicle):
    """The attitude setpoint's rate for the inner loop: the exact rate of the
    continuous-time law, d att_d/dt = ∂att_d/∂acc · d(acc)/dt, d(acc)/dt by one
    forward-mode AD sweep with `wrt` moving at `rate`."""
    dim = acc.shape[0]
    a = ca.SX.sym("a", dim)
    d_att_d_acc = ca.substitute(ca.jacobian(thrust_and_attitude(a, vehicle)[1], a), a, acc)
    return d_att_d_acc @ ca.jtimes(acc, wrt, rate)


class Barriers(NamedTuple):
    """An obstacle slot's barrier and its hard floor at the vehicle's state (`relevance`)."""

    key: ca.SX  # the rank key of most_relevant
    level: ca.SX  # h1 if the slot is active, else H1_NONE
    d: ca.SX  # d, ḋ: vehicle minus obstacle
    d_dot: ca.SX
    M: ca.SX  # the obstacle's own M_i
    h1: ca.SX
    F: ca.SX  # its floor's M (floor_matrix) and h1, and whether that floor is active
    h_floor: ca.SX
    floor_on: ca.SX


def relevance(obstacle, pos, vel, axes, P, dim: int) -> Barriers:
    """An obstacle slot's barrier (eq. 11, with its own M_i) and its hard floor's, and the
    key by which `most_relevant` ranks it: its h1 (the barrier the filter will act on
    first) if the slot is active, else H1_NONE; but a slot within its active floor ranks
    by h_floor − δ < 0, before every slot outside its floor at h1 ≥ 0 and among such slots
    the deepest first (near contact the floors bind first, whatever the shape of M_i)."""
    own = inflated_axes(axes, P["radius_scale"] * (obstacle[3 * dim] + P["r_vehicle"]),
                        P["delta"])
    M = boundary_matrix(own)
    d, d_dot = pos - obstacle[0:dim], vel - obstacle[dim:2 * dim]
    h = barrier_h1(d, d_dot, M, P["mu"])
    F = floor_matrix(obstacle[3 * dim] + P["r_vehicle"] + P["floor_margin"], P["delta"], dim)
    hf = barrier_h1(d, d_dot, F, P["mu"])
    on = obstacle[-1] > 0.5
    floor_on = ca.logic_and(ca.logic_and(on, P["hard_floor"] > 0.5), hf < P["delta"])
    level = ca.if_else(on, h, H1_NONE)
    return Barriers(ca.if_else(floor_on, hf - P["delta"], level), level, d, d_dot, M, h, F,
                    hf, floor_on)


def control_law(dim: int, vehicle: Vehicle, limits: AirframeLimits, relevant: int):
    """PD law + projection CBF filter over the `relevant` chosen obstacle slots + cascade,
    its thrust and torques within `limits`:
    (x, ref, chosen, p) → (setpoint, u, acc, acc_safe, acc_nominal, h1, active), chosen[0]
    the most relevant. θ̇d differentiates it along the chosen obstacles' motion: the choice
    is piecewise constant in time (differentiated through, it gives the same C after
    CSE: the chosen slot's rate is its own velocity and acceleration)."""
    sx, sref = state_fields(dim), reference_fields(dim)
    n_slot, spar = len(obstacle_slot_fields(dim)), cbf_param_fields(dim)
    x, ref = ca.SX.sym("x", len(sx)), ca.SX.sym("ref", len(sref))
    chosen = ca.SX.sym("chosen", relevant * n_slot)
    p = ca.SX.sym("p", len(spar))
    P = dict(zip(spar, ca.vertsplit(p)))

    pos_i, vel_i = position_velocity_indices(dim)
    pos, vel = x[pos_i], x[vel_i]
    k_pos = ca.vertcat(*([P["kp"]] * (dim - 1)), P["kzp"])
    k_vel = ca.vertcat(*([P["kd"]] * (dim - 1)), P["kzd"])
    axes = boundary_axes(P, dim)
    o = [chosen[i * n_slot:(i + 1) * n_slot] for i in range(relevant)]
    vel_sp = ref[dim:2 * dim] + k_pos / k_vel * (ref[0:dim] - pos)
    capped = vel_sp
    if "brake_ahead" in P:  # 3D: braking behind the attitude lag (docs/deviations.md)
        lag = P["k_att_d"] / ca.fmax(P["k_att_p"], _TINY)
        decel = vehicle.gravity_m_s2 * ca.tan(ca.fmin(P["tilt_max"], 1.5))
        for oi in o:
            gap_c = oi[0:dim] - pos
            dist = ca.norm_2(gap_c)
            towards = gap_c / ca.fmax(dist, _TINY)
            v_stop = stopping_speed(dist - oi[3 * dim] - P["r_vehicle"], lag, decel)
            on = ca.logic_and(oi[-1] > 0.5, P["brake_ahead"] > 0.5)
            capped = ca.if_else(on, limit_closing(capped, towards, oi[dim:2 * dim], v_stop),
                                capped)
    u_star = pd_law(pos, vel, ref[0:dim], ref[dim:2 * dim], ref[2 * dim:], k_pos, k_vel)
    acc_nominal = limit_speed(u_star + k_vel * (capped - vel_sp), capped, k_vel, P["v_max"])
    # Every chosen barrier's row on the vehicle's acceleration, nᵢᵀP̈ ≥ bᵢ = βᵢ + nᵢᵀÖᵢ,
    # kept while it is active; and its floor's, the same with M the floor's.
    rows, barrier_on, floor_rows, floor_on = [], [], [], []
    for oi in o:
        b, o_acc = relevance(oi, pos, vel, axes, P, dim), oi[2 * dim:3 * dim]
        ni, nf = outward_normal(b.d, b.M), outward_normal(b.d, b.F)
        rows.append((ni, barrier_row(ni, b.d_dot, b.h1, P) + ca.dot(ni, o_acc)))
        barrier_on.append(b.level < P["delta"])
        floor_rows.append((nf, barrier_row(nf, b.d_dot, b.h_floor, P) + ca.dot(nf, o_acc)))
        floor_on.append(b.floor_on)
        if oi is o[0]:  # eq. 13 is taken against the most relevant
            h1 = b.level
            filtered = safe_acceleration(ni, b.d_dot, acc_nominal - o_acc, b.h1, P) + o_acc
    active = in_filter_region(h1, ca.dot(rows[0][0], acc_nominal) < rows[0][1], P)

    def reach(a):
        return limit_thrust(a, limits.thrust_max_n, vehicle)

    def flown(a):  # the tilt limit's least upward force may lift the thrust past the limit
        return reach(limit_tilt(a, P["tilt_max"], P["up_min"], vehicle))

    acc_safe = all_barriers(ca.if_else(active, filtered, acc_nominal), rows, barrier_on,
                            floor_rows, floor_on, reach, flown)
    acc = flown(acc_safe)

    thrust, att_d = thrust_and_attitude(acc, vehicle)
    if "att_rate_ff" in P:
        rates = motion_rates(x, ref, o, thrust, vehicle, dim)
        att_rate_d = P["att_rate_ff"] * attitude_rate(acc, ca.vertcat(x, ref, chosen), rates,
                                                      vehicle)
    else:  # 2D flies the literal attitude law (codegen.layout.cbf_param_fields): θ̇d = 0
        att_rate_d = ca.SX(1, 1)
    setpoint = ca.vertcat(thrust, att_d, att_rate_d)
    gains = ca.vertcat(*(P[k] for k in gain_fields(dim)))
    u = limit_torque(plant_input(dim, x, setpoint, gains), dim, limits.torque_max_n_m)
    return ca.Function("law", [x, ref, chosen, p],
                       [setpoint, u, acc, acc_safe, acc_nominal, h1, active])


def cbf_controller(dim: int, vehicle: Vehicle, limits: AirframeLimits, slots: int,
                   relevant: int, name: str):
    """One control step: the `relevant` most relevant of `slots` obstacle slots
    (`most_relevant`), then `control_law` on them.

    Inputs: x (state), ref (O_d, Ȯ_d, Ö_d), obs (`slots` obstacle slots), p (runtime
    gains, boundary axes, δ, μ, radii, recovery and escape gains, speed cap, D⊥ reading,
    tilt limit, hard floor). Outputs:
    setpoint (thrust and attitude for the inner loop), u (the torques that loop applies
    now, within ±limits.torque_max_n_m), acc (the command flown: acc_safe after the tilt
    limit, its thrust within limits.thrust_max_n), acc_safe (the filter's output),
    acc_nominal (u* of eq. 5), h1 (closest obstacle), active (1 in D⊥), closest (slot),
    dropped (active barriers beyond the `relevant` kept, which the filter ignores).
    """
    sx, sref = state_fields(dim), reference_fields(dim)
    sslot, spar = obstacle_slot_fields(dim), cbf_param_fields(dim)
    x, ref = ca.SX.sym("x", len(sx)), ca.SX.sym("ref", len(sref))
    obs = ca.SX.sym("obs", len(obstacle_fields(dim, slots)))
    p = ca.SX.sym("p", len(spar))
    P = dict(zip(spar, ca.vertsplit(p)))
    pos_i, vel_i = position_velocity_indices(dim)
    axes = boundary_axes(P, dim)
    n = len(sslot)
    o = [obs[i * n:(i + 1) * n] for i in range(slots)]
    each = [relevance(oi, x[pos_i], x[vel_i], axes, P, dim) for oi in o]
    chosen, first = most_relevant([b.key for b in each], o, relevant)
    setpoint, u, acc, acc_safe, acc_nominal, h1, active = control_law(
        dim, vehicle, limits, relevant)(
        x, ref, ca.vertcat(*chosen), p)
    closest = ca.if_else(h1 < H1_NONE, first, -1)
    dropped = ca.fmax(sum(b.level < P["delta"] for b in each) - relevant, 0)

    signals_in = (Signal("x", sx), Signal("ref", sref),
                  Signal("obs", obstacle_fields(dim, slots)), Signal("p", spar))
    axes_names = reference_fields(dim)[:dim]
    signals_out = (Signal("setpoint", setpoint_fields(dim)), Signal("u", input_fields(dim)),
                   *(Signal(k, tuple(f"a{a}" for a in axes_names))
                     for k in ("acc", "acc_safe", "acc_nominal")),
                   Signal("h1", ("h1",)), Signal("active", ("active",)),
                   Signal("closest", ("closest",)), Signal("dropped", ("dropped",)))
    # Dense outputs: θ̇d's yaw entry is a structural zero, which the C would leave out.
    fn = ca.Function(name, [x, ref, obs, p],
                     ca.cse([ca.densify(o) for o in
                             (setpoint, u, acc, acc_safe, acc_nominal, h1, active, closest,
                              dropped)]),
                     [s.name for s in signals_in], [s.name for s in signals_out])
    return fn, signals_in, signals_out, {"slots": slots, "relevant": relevant,
                                         "h1_none": H1_NONE, **limits._asdict()}


def barrier_function(dim: int, name: str):
    """h1 and ḣ1 (eqs. 11–12) as one CasADi function, for checks of eq. 18."""
    d, v, a = (ca.SX.sym(s, dim) for s in ("d", "d_dot", "d_ddot"))
    axes, mu = ca.SX.sym("axes", dim), ca.SX.sym("mu")
    M = boundary_matrix(axes)
    return ca.Function(name, [d, v, a, axes, mu],
                       [barrier_h1(d, v, M, mu), barrier_h1_dot(d, v, a, M, mu)],
                       ["d", "d_dot", "d_ddot", "axes", "mu"], ["h1", "h1_dot"])
