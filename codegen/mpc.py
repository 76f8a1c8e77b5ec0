"""NMPC of paper §III-B (eqs. 19–23): the parametric NLP and its embedded SQP solver.

Single shooting: the decision vector is w = [u_0 … u_{N−1}, s, σ], the planned inputs,
one slack per obstacle slot that softens that obstacle's safety constraints, and one slack
per state-limit kind (speed, pitch, pitch rate) that softens that kind's limits over the
whole horizon, both under L1 + quadratic penalties. The predicted end state x_N is weighted
by the LQR cost-to-go about hover (terminal_weight; MPC.terminal_cost "none" is the
paper's eq. 21, which weights it as every step). The L1 weight makes a penalty exact
only while it exceeds the constraints' multipliers (for one slack shared by a kind's
rows, their sum): true on the problems tested (tests/test_mpc.py), not proved. The
inputs and their rates stay hard; they are met by holding the previous input, so every
QP is feasible by construction. An unmeetable safety constraint is reported (status
INFEASIBLE); a relaxed state limit is reported in the output limit_slack. The same NLP is
solved by IPOPT (the reference, the paper's solver) and by the generated Gauss–Newton SQP
(the embedded solver), so their answers can be compared one to one.
"""

from __future__ import annotations

import itertools
import shutil
import subprocess
import tempfile
from dataclasses import dataclass
from pathlib import Path

import casadi as ca
import numpy as np

from codegen import fixed_order as fo
from codegen.layout import Signal, input_fields, obstacle_fields, obstacle_slot_fields, state_fields
from codegen.models import planar_dynamics, rk4_step
from codegen.params import MPC, Vehicle

SAFETY_KINDS = ("dc", "cbf", "cbf_cont")  # eq. 22; eq. 23 discrete (default); continuous
STATUS = {0: "converged", 1: "iteration_limit", 2: "infeasible", 3: "numerical_failure"}
_FEAS_TOL = 1e-6  # slack [m²] above which the plan is declared infeasible
# The softened state limits: (name, indices in x, MPC attribute of the limit). One slack σ
# per kind, relative to its limit (|x_i| ≤ (1 + σ) limit), so one penalty fits all kinds.
LIMIT_KINDS = (("speed", (1, 3), "v_max_m_s"), ("theta", (4,), "theta_max_rad"),
               ("theta_dot", (5,), "theta_dot_max_rad_s"))
TRACKED = [0, 2, 4]  # the states eq. 21 tracks: x, z, θ
TERMINAL_COSTS = ("none", "lqr")
# The runtime parameters p: δ [m], μ [s], γ, α [1/s], and the vehicle's radius [m], which
# only the hard floor reads (the soft keep-out δ is measured from the obstacle's radius)
RUNTIME_PARAMETERS = ("delta", "mu", "gamma", "alpha", "r_vehicle")


def euler_step(f, x, u, ts):
    """Eq. 20: x_{k+1} = x_k + T f(x_k, u_k)."""
    return x + ts * f(x, u)


def prediction_step(mpc: MPC, vehicle: Vehicle, x, u):
    """One step of the prediction model (eq. 19 discretised): Euler as published, or RK4."""
    f = lambda x_, u_: planar_dynamics(x_, u_, vehicle)  # noqa: E731
    step = euler_step if mpc.prediction == "euler" else rk4_step
    return step(f, x, u, mpc.ts_s)


def hover_input(vehicle: Vehicle) -> list[float]:
    """u_hover = [0, m g]: no pitch torque, thrust equal to weight [N·m, N]."""
    return [0.0, vehicle.mass_kg * vehicle.gravity_m_s2]


def stage_weight(mpc: MPC) -> np.ndarray:
    """Q of eq. 21 on the whole state: q_w·diag(x_w, 0, z_w, 0, θ_w, 0) (x, z, θ tracked)."""
    Q = np.zeros((6, 6))
    Q[TRACKED, TRACKED] = mpc.q_w * np.array([mpc.x_w, mpc.z_w, mpc.theta_w])
    return Q


def riccati_fixed_point(A, B, Q, R, rtol: float = 1e-12, max_iter: int = 10_000) -> np.ndarray:
    """P of the infinite-horizon discrete LQR, the fixed point of the Riccati recursion

        P = Q + Aᵀ P A − Aᵀ P B (R + Bᵀ P B)⁻¹ Bᵀ P A,

    iterated from P = Q in Joseph's form P ← (A − BK)ᵀ P (A − BK) + Kᵀ R K + Q (the same
    map in exact arithmetic; it keeps P symmetric positive semidefinite in rounding, where
    the first form drifted off for the RK4 model), until no entry changes by more than
    rtol of P's largest. P is baked into generated/, so it is computed in codegen.
    fixed_order's arithmetic, the same on every machine, not by numpy's BLAS. Raises
    unless the recursion converges to a positive definite P whose gain stabilises A − BK."""
    A, B, Q, R = (fo.matrix(m) for m in (A, B, Q, R))
    P = Q
    for _ in range(max_iter):
        K = lqr_gain(A, B, R, P)
        A_cl = fo.sub(A, fo.matmul(B, K))
        P_next = fo.symmetrised(fo.add(fo.matmul(fo.transpose(A_cl), P, A_cl),
                                       fo.matmul(fo.transpose(K), R, K), Q))
        converged = fo.max_abs(fo.sub(P_next, P)) <= rtol * fo.max_abs(P_next)
        P = P_next
        if converged:
            break
    else:
        raise ValueError(f"the Riccati recursion did not converge in {max_iter} iterations")
    # a guard only: nothing below reaches generated/
    A_cl = np.asarray(A) - np.asarray(B) @ np.asarray(lqr_gain(A, B, R, P))
    radius = np.abs(np.linalg.eigvals(A_cl)).max()
    if radius >= 1 or np.linalg.eigvalsh(np.asarray(P)).min() <= 0:
        raise ValueError(f"the Riccati fixed point is not a stabilising positive definite "
                         f"P (spectral radius of A − BK {radius:.4g})")
    return np.asarray(P)


def lqr_gain(A, B, R, P) -> fo.Matrix:
    """K = (R + Bᵀ P B)⁻¹ Bᵀ P A, in codegen.fixed_order's arithmetic."""
    A, B, R, P = (fo.matrix(m) for m in (A, B, R, P))
    BtP = fo.matmul(fo.transpose(B), P)
    return fo.solve_spd(fo.add(R, fo.matmul(BtP, B)), fo.matmul(BtP, A))


def terminal_weight(mpc: MPC, vehicle: Vehicle) -> np.ndarray:
    """P of the terminal cost ‖x_N − x_r‖²_P: riccati_fixed_point of the prediction step
    (Euler or RK4, as mpc.prediction) linearised at hover (x = 0, u = u_hover), with the
    stage weights Q (stage_weight) and R = R1. The cost of tracking from x_N on under the
    LQR law of the linearised model, in place of the steps beyond the horizon. R2's Δu
    term is left out (the LQR has no memory of the last input)."""
    x, u = ca.SX.sym("x", 6), ca.SX.sym("u", 2)
    x_next = prediction_step(mpc, vehicle, x, u)
    jac = ca.Function("linearised", [x, u], [ca.jacobian(x_next, x), ca.jacobian(x_next, u)])
    A, B = (np.asarray(m) for m in jac(np.zeros(6), hover_input(vehicle)))
    return riccati_fixed_point(A, B, stage_weight(mpc), mpc.r1w * np.diag(mpc.input_split))


def hold_gain(mpc: MPC, vehicle: Vehicle) -> np.ndarray:
    """Discrete LQR gain K (2 × 6; u = u_hover − K (x − x_rest)) of the planar vehicle
    linearised at hover and held for one control period mpc.ts_s: the escape, the MPCs'
    last-resort fallback (codegen/flight/quadcbf_mpc_step.c), baked into its model
    constant. Weights by Bryson's rule, Q = diag(1/hold_state_scale²) and
    R = diag(1/hold_input_scale²).

    The hover linearisation is a chain of integrators (A⁴ = 0), so one RK4 step of the
    period (codegen.models) is its exact zero-order-hold discretisation, whatever the
    MPC's prediction model. P and K in codegen.fixed_order's arithmetic (riccati_fixed_point,
    lqr_gain): the same bits on every machine, not numpy's BLAS."""
    x, u = ca.SX.sym("x", 6), ca.SX.sym("u", 2)
    step = rk4_step(lambda x_, u_: planar_dynamics(x_, u_, vehicle), x, u, mpc.ts_s)
    jac = ca.Function("hold_jac", [x, u], [ca.jacobian(step, x), ca.jacobian(step, u)])
    A, B = (np.asarray(m) for m in jac(np.zeros(6), hover_input(vehicle)))
    Q = np.diag(1 / np.square(mpc.hold_state_scale))
    R = np.diag(1 / np.square(mpc.hold_input_scale))
    P = riccati_fixed_point(A, B, Q, R)
    return np.asarray(lqr_gain(A, B, R, P))


def terminal_reference(r_end, r_before, ts):
    """x_r = [x, ẋ, z, ż, θ, θ̇] at the horizon's end: the reference's last point r_N
    (x, z, θ) with its rate (r_N − r_{N−1})/T."""
    rate = (r_end - r_before) / ts
    return ca.vertcat(*(c for i in range(3) for c in (r_end[i], rate[i])))


def obstacle_at(slot, t):
    """Centre, velocity and radius of one obstacle slot predicted t seconds ahead."""
    p, v, a = slot[0:2], slot[2:4], slot[4:6]
    return p + v * t + 0.5 * a * t**2, v + a * t, slot[6]


def distance_constraint(pos, obs_pos, radius, delta):
    """Eq. 22 in smooth form, with the obstacle radius r: ‖p − p_obs‖² − (δ + r)² ≥ 0 [m²]."""
    d = pos - obs_pos
    return ca.dot(d, d) - (delta + radius) ** 2


def floor_constraint(pos, slot, p, t, margin):
    """Not in the paper: eq. 22 at the hard floor, ‖p − o(t)‖² − (r + r_vehicle + margin)²
    ≥ 0 [m²], against one obstacle slot predicted t s ahead (p: the runtime parameters)."""
    o, _, r = obstacle_at(slot, t)
    return distance_constraint(pos, o, r + p[4], margin)


def slack_room(delta, radius, r_vehicle, margin):
    """Not in the paper: how far MPC-DC's soft row ‖d‖² − (δ + r)² + s ≥ 0 may be
    loosened before it reaches the hard floor ‖d‖ ≥ r + r_vehicle + margin [m²]: the
    bound s ≤ (δ + r)² − (r + r_vehicle + margin)² (0 when δ's keep-out is inside the
    floor: the soft row is then hard)."""
    return ca.fmax(0, (delta + radius) ** 2 - (radius + r_vehicle + margin) ** 2)


def cbf_barrier(pos, vel, obs_pos, obs_vel, radius, delta, mu, shape):
    """Velocity-aware barrier of the MPC-CBF: h = dᵀMd + μ dᵀMḋ − 1.

    M = diag(1/ρ²), ρ = (δ + r)·shape: at rest, h ≥ 0 is MPC-DC's clearance stretched to
    the EB's aspect ratio (δ in metres, as in MPC-DC; docs/deviations.md).
    """
    d, d_dot = pos - obs_pos, vel - obs_vel
    M = ca.diag(1 / ((delta + radius) * ca.DM(shape)) ** 2)
    return ca.dot(d, M @ d) + mu * ca.dot(d, M @ d_dot) - 1


def discrete_cbf_constraint(h_next, h_now, gamma):
    """Eq. 23 corrected (the discrete-time CBF of the paper's ref. [2]):
    h_{k+1} − (1 − γ) h_k ≥ 0."""
    return h_next - (1 - gamma) * h_now


def continuous_cbf_constraint(h, h_dot, alpha):
    """The continuous variant of eq. 23: ḣ + α h ≥ 0 at a predicted state."""
    return h_dot + alpha * h


@dataclass(frozen=True)
class Layout:
    """Sizes and named runtime inputs shared by the IPOPT and SQP functions."""

    mpc: MPC

    @property
    def n_u(self) -> int:
        return 2 * self.mpc.horizon

    @property
    def n_s(self) -> int:
        """Slacks: one per obstacle slot, then one per state-limit kind."""
        return self.mpc.obstacle_slots + len(LIMIT_KINDS)

    @property
    def n_w(self) -> int:
        return self.n_u + self.n_s

    def signals(self) -> tuple[Signal, ...]:
        N, slots = self.mpc.horizon, self.mpc.obstacle_slots
        return (Signal("x0", state_fields(2)),
                Signal("u_prev", input_fields(2)),
                Signal("ref", tuple(f"r{k}.{a}" for k in range(1, N + 1)
                                    for a in ("x", "z", "theta"))),
                Signal("obs", obstacle_fields(2, slots)),
                Signal("p", RUNTIME_PARAMETERS))

    def w_signal(self, name: str) -> Signal:
        N = self.mpc.horizon
        return Signal(name, tuple(f"u{k}.{f}" for k in range(N) for f in input_fields(2))
                      + tuple(f"s{j}" for j in range(self.mpc.obstacle_slots))
                      + tuple(f"sigma.{kind}" for kind, _, _ in LIMIT_KINDS))


class Problem:
    """The NLP min f(w; P) s.t. lbg ≤ g(w; P) ≤ ubg, lbw ≤ w ≤ ubw.

    f = ‖r(w; P)‖² + ρ₁ Σ s + ρ₁ᴸ Σ σ, with r the least-squares residual of eq. 21 mapped
    as in docs/deviations.md (u − u_hover, R1, R2; the terminal cost at step N) and the
    slacks' quadratic penalties, so a Gauss–Newton Hessian 2 JᵣᵀJᵣ is exact up to
    curvature. Built in MX over two small SX functions (prediction step, safety row) so
    that derivatives are calls, not expanded expressions: the generated C stays small.
    """

    def __init__(self, mpc: MPC, vehicle: Vehicle, safety: str):
        if safety not in SAFETY_KINDS:
            raise ValueError(f"safety must be one of {SAFETY_KINDS}, got {safety!r}")
        if mpc.terminal_cost not in TERMINAL_COSTS:
            raise ValueError(f"terminal_cost must be one of {TERMINAL_COSTS}, "
                             f"got {mpc.terminal_cost!r}")
        if mpc.terminal_cost == "lqr" and mpc.horizon < 2:
            raise ValueError("the LQR terminal cost needs a horizon of 2 steps or more")
        self.mpc, self.vehicle, self.safety = mpc, vehicle, safety
        # L with LᵀL = P (upper triangular): the terminal cost as 6 residual rows
        self.terminal_root = (np.asarray(fo.transpose(fo.cholesky(fo.matrix(
            terminal_weight(mpc, vehicle))))) if mpc.terminal_cost == "lqr" else None)
        self.layout = Layout(mpc)
        N, slots = mpc.horizon, mpc.obstacle_slots
        sizes = [sig.size for sig in self.layout.signals()]
        self.P = ca.MX.sym("P", sum(sizes))  # x0, u_prev, ref, obs, p stacked
        x0, u_prev, ref, obs, p = ca.vertsplit(self.P, [0, *itertools.accumulate(sizes)])
        u1, (u2_lo, u2_hi) = mpc.u1_max_n_m, mpc.u2_range_n
        u_lo, u_hi = ca.DM([-u1, u2_lo]), ca.DM([u1, u2_hi])
        # Δu₀ is taken against the last input clipped into the bounds, so u_k = u_prev meets
        # the hard input and Δu rows whatever input the vehicle applied last.
        u_prev = ca.fmin(ca.fmax(u_prev, u_lo), u_hi)
        self.w = ca.MX.sym("w", self.layout.n_w)
        U = ca.reshape(self.w[:2 * N], 2, N)
        s, sigma = self.w[2 * N:2 * N + slots], self.w[2 * N + slots:]

        xs, us = ca.SX.sym("x", 6), ca.SX.sym("u", 2)
        predict = ca.Function("predict", [xs, us], [prediction_step(mpc, vehicle, xs, us)])
        X = [x0]
        for k in range(N):
            X.append(predict(X[-1], U[:, k]))

        r = self.tracking_residual(X, U, u_prev, ref)
        self.residual = ca.vertcat(r, ca.sqrt(mpc.slack_l2) * s,
                                   ca.sqrt(mpc.limit_slack_l2) * sigma)
        self.f = (ca.sumsqr(self.residual) + mpc.slack_l1 * ca.sum1(s)
                  + mpc.limit_slack_l1 * ca.sum1(sigma))

        g, lbg, ubg = [], [], []
        # Rows of g that repeat the row before them with the last entry of their gradient
        # negated: each state limit's upper row, x_i + l σ (sparse_rows stores it once).
        self.mirrored_rows = []
        for k in range(1, N + 1):  # state limits on the predicted states (x_0 is measured)
            c, lo, hi = self.state_limit_rows(X[k], sigma)
            self.mirrored_rows += range(len(lbg) + 1, len(lbg) + c.shape[0], 2)
            g.append(c)
            lbg += lo
            ubg += hi
        for k in range(N):  # Δu limits, Δu₀ against the input applied last step
            g.append(U[:, k] - (u_prev if k == 0 else U[:, k - 1]))
            lbg += [-mpc.du_max] * 2
            ubg += [mpc.du_max] * 2
        n_slot = len(obstacle_slot_fields(2))
        for j in range(slots):
            slot = obs[j * n_slot:(j + 1) * n_slot]
            for c in self.safety_rows(X, U, slot, p):
                g.append(slot[7] * c + s[j])  # inactive slot (active = 0): always met
                lbg.append(0)
                ubg.append(ca.inf)
        if mpc.hard_floor:  # after the soft rows, so that their indices are unchanged
            for j in range(slots):
                slot = obs[j * n_slot:(j + 1) * n_slot]
                for c in self.floor_rows(X, s[j], slot, p):
                    # an inactive slot's row is 1: met, so the QP step sets it aside
                    # (a row identically 0 sits on its bound and would be entered)
                    g.append(slot[7] * c + (1 - slot[7]))
                    lbg.append(0)
                    ubg.append(ca.inf)
        self.g = ca.vertcat(*g)
        self.lbg, self.ubg = ca.DM(lbg), ca.DM(ubg)
        n_s = self.layout.n_s
        self.lbw = ca.vertcat(ca.repmat(u_lo, N, 1), ca.DM.zeros(n_s))
        self.ubw = ca.vertcat(ca.repmat(u_hi, N, 1), ca.inf * ca.DM.ones(n_s))

    def state_limit_rows(self, x, sigma):
        """The paper's state limits on one predicted state, softened: |x_i| ≤ (1 + σ) l_i
        as the one-sided rows x_i − l_i σ ≤ l_i and x_i + l_i σ ≥ −l_i (one row cannot
        carry a slack in both directions). Returns (rows, lower bounds, upper bounds)."""
        rows, lo, hi = [], [], []
        for (_, idx, limit), sig in zip(LIMIT_KINDS, ca.vertsplit(sigma)):
            lim = getattr(self.mpc, limit)
            for i in idx:
                rows += [x[i] - lim * sig, x[i] + lim * sig]
                lo += [-ca.inf, -lim]
                hi += [lim, ca.inf]
        return ca.vertcat(*rows), lo, hi

    def tracking_residual(self, X, U, u_prev, ref):
        """Eq. 21 as residuals: √Q (r_i − x_i) on (x, z, θ), i = 1…N − 1, then step N's
        (terminal_residual); √R1 (u − u_hover); √R2 Δu (R1 = r1w·split,
        R2 = (1 − q_w − r1w)·split)."""
        m, N = self.mpc, self.mpc.horizon
        r1 = ca.sqrt(m.r1w * ca.DM(m.input_split))
        r2 = ca.sqrt((1 - m.q_w - m.r1w) * ca.DM(m.input_split))
        u_hover = ca.DM(hover_input(self.vehicle))
        r = [ref[3 * k:3 * (k + 1)] for k in range(N)]  # r_1 … r_N
        res = [self.stage_residual(X[k], r[k - 1]) for k in range(1, N)]
        res.append(self.terminal_residual(X[N], r[N - 1], r[N - 2] if N > 1 else None))
        for k in range(N):
            res.append(r1 * (U[:, k] - u_hover))
            res.append(r2 * (U[:, k] - (u_prev if k == 0 else U[:, k - 1])))
        return ca.vertcat(*res)

    def stage_residual(self, x, r):
        """√Q (r − x) on (x, z, θ): one step's tracking residual."""
        q = np.sqrt(np.diag(stage_weight(self.mpc))[TRACKED])
        return ca.DM(q) * (r - x[TRACKED])

    def terminal_residual(self, x, r, r_before):
        """Step N's tracking residual: as every step's (terminal_cost "none", eq. 21), or
        L (x_r − x_N) with LᵀL = P (terminal_weight, x_r by terminal_reference):
        ‖x_N − x_r‖²_P in 6 rows, whose (x, z, θ) part holds step N's own Q."""
        if self.terminal_root is None:
            return self.stage_residual(x, r)
        return ca.DM(self.terminal_root) @ (terminal_reference(r, r_before, self.mpc.ts_s) - x)

    def barrier(self, x, slot, p, t):
        """MPC-CBF's barrier h at state x against the slot's obstacle predicted t s ahead
        (p: the runtime parameters δ, μ, γ, α)."""
        o, ov, r = obstacle_at(slot, t)
        return cbf_barrier(x[[0, 2]], x[[1, 3]], o, ov, r, p[0], p[1], self.mpc.cbf_shape)

    def safety_rows(self, X, U, slot, p) -> list:
        """The safety rows of steps 1…N against one obstacle slot (≥ 0 safe), on the
        predicted states X = [x_0 … x_N] and inputs U. MPC-CBF's rows share each state's
        barrier: h(x_k), at t_k = k Ts, is evaluated once for rows k and k + 1 (fewer
        operations in the linearisation than a row that evaluates both of its own)."""
        m, N = self.mpc, self.mpc.horizon
        if self.safety == "cbf":
            x, sl = ca.SX.sym("x", 6), ca.SX.sym("slot", slot.shape[0])
            ps, t = ca.SX.sym("p", len(RUNTIME_PARAMETERS)), ca.SX.sym("t")
            h = ca.Function("barrier", [x, sl, ps, t], [self.barrier(x, sl, ps, t)])
            hs = [h(X[k], slot, p, k * m.ts_s) for k in range(N + 1)]
            gamma = p[2]
            return [discrete_cbf_constraint(hs[k], hs[k - 1], gamma) for k in range(1, N + 1)]
        row = self.safety_row()
        return [row(X[k - 1], X[k], U[:, min(k, N - 1)], slot, p, k * m.ts_s)
                for k in range(1, N + 1)]

    def floor_rows(self, X, s, slot, p) -> list:
        """The hard floor under one slot's soft rows (≥ 0 met; never slackened): contact
        plus MPC.floor_margin_m. MPC-DC's soft rows are its distance, so one linear row
        bounds their slack by slack_room; MPC-CBF's barrier is not a distance, so each
        step 1…N gets eq. 22's row at the floor, ‖p_k − o(t_k)‖ ≥ r + r_vehicle + margin."""
        m = self.mpc
        if self.safety == "dc":
            return [slack_room(p[0], slot[6], p[4], m.floor_margin_m) - s]
        return [floor_constraint(X[k][[0, 2]], slot, p, k * m.ts_s, m.floor_margin_m)
                for k in range(1, m.horizon + 1)]

    def safety_row(self) -> ca.Function:
        """(x_{k−1}, x_k, u_k, obstacle slot, p, t_k) → the safety row of step k (≥ 0 safe),
        for a stage-wise formulation (the acados peer); `safety_rows` builds the NLP's."""
        x_prev, x, u = ca.SX.sym("x_prev", 6), ca.SX.sym("x", 6), ca.SX.sym("u", 2)
        slot = ca.SX.sym("slot", len(obstacle_slot_fields(2)))
        p, t = ca.SX.sym("p", len(RUNTIME_PARAMETERS)), ca.SX.sym("t")
        delta, _, gamma, alpha = (p[i] for i in range(4))

        def h(xi, ti):
            return self.barrier(xi, slot, p, ti)

        if self.safety == "dc":
            o, _, r = obstacle_at(slot, t)
            c = distance_constraint(x[[0, 2]], o, r, delta)
        elif self.safety == "cbf":
            c = discrete_cbf_constraint(h(x, t), h(x_prev, t - self.mpc.ts_s), gamma)
        else:  # continuous variant at x_k: ḣ by AD along the model's motion under u_k
            x_dot = planar_dynamics(x, u, self.vehicle)
            h_dot = ca.jtimes(h(x, t), ca.vertcat(x, t), ca.vertcat(x_dot, 1))
            c = continuous_cbf_constraint(h(x, t), h_dot, alpha)
        return ca.Function("safety_" + self.safety, [x_prev, x, u, slot, p, t], [c])

    def nlp(self) -> dict:
        return {"x": self.w, "p": self.P, "f": self.f, "g": self.g}

    def violation(self) -> ca.Function:
        """(w, P) → the largest violation of g's and w's bounds (0 when feasible)."""
        return ca.Function("viol", [self.w, self.P], [_violation(
            ca.vertcat(self.g, self.w), ca.vertcat(self.lbg, self.lbw),
            ca.vertcat(self.ubg, self.ubw))]).expand()

    def shifted(self, w_prev):
        """Warm start: the previous plan advanced one step, its last input repeated."""
        N = self.mpc.horizon
        u = w_prev[:2 * N]
        return ca.vertcat(u[2:], u[-2:], ca.DM.zeros(self.layout.n_s))


def _all_below(v, limit):
    """1 if |v| < limit for every entry (a NaN fails the comparison), else 0."""
    return ca.mmin(ca.fabs(v) < limit)


def _violation(values, lower, upper):
    """Largest amount by which lower ≤ values ≤ upper is broken (0 when met), one fmax per
    finite bound: an infinite bound is never broken (∞ − ∞ is NaN, which fmax drops, as it
    drops any NaN), and the 0 covers a met one. Half of g's bounds are infinite."""
    lo, hi = ([i for i in range(b.numel()) if np.isfinite(float(b[i]))] for b in (lower, upper))
    return ca.mmax(ca.vertcat(lower[lo] - values[lo], values[hi] - upper[hi], 0))


QP_FUNCTION = "quadcbf_qp"  # the QP step in C: codegen/flight/qp_daqp.c
MASK_BITS = 52  # bits of an integer mask held exactly in one double


def active_set_size(n_constraints: int) -> int:
    """Doubles of a QP's active set as masks: which constraints are in the working set,
    then which of those at their lower bound, MASK_BITS constraints per double."""
    return 2 * -(-n_constraints // MASK_BITS)


def sparse_rows(J, mirrored=()) -> tuple[list[int], list[int], ca.MX]:
    """The rows of sparse J in the form the QP step takes them: each row's count of
    structural nonzeros, their columns row by row, and their values row by row (the
    compressed columns of Jᵀ). Counts and columns are constants of the generated code, a
    byte each (the QP step walks a row's columns from a list, not from a bit mask). A row in
    `mirrored` equals the row before it but for its last entry, negated: it is stored as
    the negated count of that row, with no columns nor values of its own."""
    if J.shape[1] > 127:
        raise ValueError(f"a row's columns are bytes below 128, J has {J.shape[1]}")
    JT = J.T
    cols, start = JT.sparsity().row(), JT.sparsity().colind()
    counts = [start[k + 1] - start[k] for k in range(J.shape[0])]
    row_cols = [cols[start[k]:start[k + 1]] for k in range(J.shape[0])]
    for k in mirrored:
        if row_cols[k] != row_cols[k - 1] or k - 1 in mirrored or not counts[k]:
            raise ValueError(f"row {k} does not mirror row {k - 1}")
        counts[k] = -counts[k - 1]
    skip = set(mirrored)
    kept = [p for k in range(J.shape[0]) if k not in skip for p in range(start[k], start[k + 1])]
    return counts, [cols[p] for p in kept], JT.nz[kept]


# quadcbf_qp's arguments, in order (codegen/flight/qp_daqp.c), and those of them that are
# constants of the NLP: the glue of qp_step passes these from flash. Then its arguments of
# bytes, the Jacobians' patterns (sparse_rows), also from flash.
QP_ARGUMENTS = ("dims", "jr", "res", "cost", "jg", "w", "lbw", "ubw", "g", "lbg", "ubg",
                "active", "hessian", "active_to", "shift")
QP_CONSTANTS = ("dims", "cost", "lbw", "ubw", "lbg", "ubg", "active_to")
QP_PATTERN = (("jr_count", "signed char"), ("jr_cols", "unsigned char"),
              ("jg_count", "signed char"), ("jg_cols", "unsigned char"),
              ("jg_linear", "unsigned char"))


def shifted_constraints(problem: Problem) -> list[int]:
    """For each bound and row of the QP (bounds, then g's rows in Problem's order), the one
    of the previous control step's QP whose place in the active set it takes when the plan
    is shifted (Problem.shifted): step k's from step k + 1's; the slacks' bounds their own;
    −1 (inactive) for the last step, which has no successor."""
    N, slots, n_u = problem.mpc.horizon, problem.mpc.obstacle_slots, problem.layout.n_u
    n_w = problem.layout.n_w
    per_step = 2 * sum(len(idx) for _, idx, _ in LIMIT_KINDS)  # state-limit rows of a step

    def blocks(start: int, count: int, size: int) -> list[int]:
        """`count` blocks of `size` constraints from `start`, one per step: the next's."""
        return [start + i + size if i < (count - 1) * size else -1 for i in range(count * size)]

    rows = [*blocks(n_w, N, per_step), *blocks(n_w + N * per_step, N, 2)]
    for j in range(slots):
        rows += blocks(n_w + N * (per_step + 2) + j * N, N, 1)
    if problem.mpc.hard_floor:  # MPC-DC's one row per slot is its own; the CBF's a step's
        start = n_w + N * (per_step + 2 + slots)
        for j in range(slots):
            rows += ([start + j] if problem.safety == "dc"
                     else blocks(start + j * N, N, 1))
    if len(rows) != problem.g.shape[0]:
        raise ValueError(f"the shift map covers {len(rows)} rows, g has {problem.g.shape[0]}")
    return [*blocks(0, N, 2), *range(n_u, n_w), *rows]


def _c_array(name: str, values, ctype: str = "casadi_real") -> str:
    """A static constant array of C doubles, each value exact (Python's repr round-trips and
    the compiler rounds a literal correctly), ±∞ as CasADi's casadi_inf; or of integers of
    `ctype`."""
    def literal(v: float) -> str:
        if ctype != "casadi_real":
            return str(int(v))
        return ("-" if v < 0 else "") + "casadi_inf" if np.isinf(v) else repr(float(v))
    items = [literal(v) for v in np.asarray(values, dtype=float).ravel()]
    per_line = 6 if ctype == "casadi_real" else 16
    lines = [", ".join(items[i:i + per_line]) for i in range(0, len(items), per_line)]
    return f"static const {ctype} {name}[{len(items)}] = {{\n  " + ",\n  ".join(lines) \
        + "};"


def qp_step(name: str, constants: dict[str, ca.DM], pattern: dict[str, list[int]],
            sizes: dict[str, int], rows_held: int) -> tuple[ca.Function, str]:
    """The Gauss–Newton QP of one SQP iteration as a call to the C function QP_FUNCTION:

        min ½ dwᵀ (2JᵣᵀJᵣ) dw + (2Jᵣᵀr + c)ᵀ dw
        s.t.  lbg − g ≤ J_g dw ≤ ubg − g,  lbw − w ≤ dw ≤ ubw − w,

    Jᵣ and J_g as sparse_rows (√2 Jᵣ and √2 r given; their patterns `pattern`, keyed as
    QP_PATTERN), the previous iteration's active set
    (active_set_size doubles; zeros: none) as the initial working set, or with `shift` 1
    the previous control step's final one, each constraint's state going to the one
    `active_to` names (shifted_constraints, inverted; a word that is no mask counts as
    none). `hessian` 0 keeps the Hessian of the QP step's previous call (its factors; the
    solve's fixed Hessian), 1 builds it from this Jᵣ. Returns the step, its active set,
    and the step's largest violation of the QP's bounds and rows, each row relative to its
    norm.

    The generated code calls `<name>_qp` with the arguments that change (QP_ARGUMENTS less
    QP_CONSTANTS, `sizes` doubles each); that function, the C glue returned here and
    appended to the generated source, adds the `constants` and `pattern` from flash and calls
    QP_FUNCTION. As MX constants they cost RAM: CasADi reserves work for each, though its C
    reads them in place. CasADi takes the call's signature from a stub library compiled
    here, which declares it and nothing else but its work: room for `rows_held` rows of
    DAQP's M in the caller's work array, where it shares the room of the functions called
    before it (the linearisation)."""
    n_w, n_rows = sizes["w"], sizes["g"]
    if n_rows * n_w >= 1 << 16:  # as qp_daqp.c asserts when it is compiled, said here first
        raise ValueError(f"{n_rows} rows × {n_w} columns overflow the QP step's 16-bit "
                         f"workspace indices")
    varying = [a for a in QP_ARGUMENTS if a not in QP_CONSTANTS]
    sizes_in = [sizes[a] for a in varying]
    sizes_out = (n_w, sizes["active"], 1)
    cc = shutil.which("cc")
    if cc is None:
        raise RuntimeError("generating the MPCs needs a C compiler (cc) for the QP stub")
    ext = f"{name}_qp"

    def table(sizes):
        return ", ".join(f"s{n}" for n in sizes)

    # the stub is loaded by CasADi itself: its integers are CasADi's (64-bit) casadi_int
    stub = "\n".join(
        ["typedef long long ci;",
         *(f"static const ci s{n}[] = {{{n}, 1, 0, {n}, {', '.join(map(str, range(n)))}}};"
           for n in sorted({*sizes_in, *sizes_out})),
         f"static const ci* in[] = {{{table(sizes_in)}}};",
         f"static const ci* out[] = {{{table(sizes_out)}}};",
         f"ci {ext}_n_in(void) {{ return {len(sizes_in)}; }}",
         f"ci {ext}_n_out(void) {{ return {len(sizes_out)}; }}",
         f"const ci* {ext}_sparsity_in(ci i) {{ return in[i]; }}",
         f"const ci* {ext}_sparsity_out(ci i) {{ return out[i]; }}",
         f"int {ext}_work(ci* a, ci* r, ci* iw, ci* w) {{",
         f"  *a = {len(sizes_in)}; *r = {len(sizes_out)}; *iw = 0; *w = {rows_held * n_w};",
         "  return 0; }",
         f"int {ext}(const double** a, double** r, ci* iw, double* w, int m) "
         "{ return 1; }", ""])
    arg = iter(range(len(varying)))
    pointers = ", ".join(f"qp_{a}" if a in QP_CONSTANTS else f"arg[{next(arg)}]"
                         for a in QP_ARGUMENTS)
    signature = "(const casadi_real** arg, casadi_real** res, casadi_int* iw, casadi_real* w, " \
                "int mem)"
    qp_signature = ", ".join(["(const casadi_real** arg", "casadi_real** res",
                              *(f"const {t}* {a}" for a, t in QP_PATTERN), "casadi_real* w)"])
    glue = "\n".join(
        ["", f"/* {ext}: {QP_FUNCTION} (qp_daqp.c) with its constant arguments from",
         " * flash (codegen/mpc.py: qp_step). */",
         f"int {QP_FUNCTION}{qp_signature};",
         *(_c_array(f"qp_{a}", constants[a]) for a in QP_CONSTANTS),
         *(_c_array(f"qp_{a}", pattern[a], t) for a, t in QP_PATTERN),
         f"int {ext}{signature} {{",
         f"  const casadi_real* all[{len(QP_ARGUMENTS)}] = {{{pointers}}};",
         "  (void)iw, (void)mem;",
         f"  return {QP_FUNCTION}(all, res, {', '.join(f'qp_{a}' for a, _ in QP_PATTERN)}, w);",
         "}", ""])
    with tempfile.TemporaryDirectory() as tmp:
        src, lib = Path(tmp) / "stub.c", Path(tmp) / "stub.so"
        src.write_text(stub)
        subprocess.run([cc, "-shared", "-fPIC", str(src), "-o", str(lib)], check=True)
        return ca.external(ext, str(lib)), glue


def _inverse(index_map: list[int]) -> list[int]:
    """The inverse of an injective map of indices (−1: none), −1 where nothing maps."""
    inverse = [-1] * len(index_map)
    for k, f in enumerate(index_map):
        if f >= 0:
            inverse[f] = k
    return inverse


def linear_rows(Jg, problem: Problem) -> list[int]:
    """1 for each row of g whose gradient does not depend on w (the rows of a linear
    constraint: the input rates, the pitch and pitch-rate limits, the first steps' speed
    limits, step 1's safety rows), else 0. Within a solve
    such a row, and with the fixed Hessian its row of DAQP's M, is the same at every
    iterate: the QP step keeps its factors from one QP to the next."""
    J = ca.Function("J", [problem.w, problem.P], [Jg]).expand()
    w, P = ca.SX.sym("w", problem.w.shape[0]), ca.SX.sym("P", problem.P.shape[0])
    Jw = J(w, P)
    return [0 if ca.depends_on(Jw[k, :], w) else 1 for k in range(Jw.shape[0])]


def _check_mirrored(Jg, problem: Problem) -> None:
    """The mirrored rows are what sparse_rows assumes, at a random point (a guard on
    Problem's construction: their gradients are the same by construction)."""
    J = ca.Function("J", [problem.w, problem.P], [Jg]).expand()
    rng = np.random.default_rng(0)
    A = np.asarray(J(rng.normal(size=problem.w.shape[0]), rng.normal(size=problem.P.shape[0])))
    for k in problem.mirrored_rows:
        want = A[k - 1].copy()
        want[np.flatnonzero(want)[-1]] *= -1
        if not np.array_equal(A[k], want):
            raise ValueError(f"row {k} of g does not mirror row {k - 1}")


def sqp_solver(problem: Problem, name: str):
    """Generated Gauss–Newton SQP on `problem`, QP by DAQP, warm-started from the shift.

    Runtime input max_iter chooses the mode: 1 is real-time iteration (one QP per control
    step), more is SQP to tolerance (full steps, stop when the step and the constraint
    violation are both ≤ sqp_tol). Iterations after convergence are skipped by a
    short-circuit branch, so a converged solve costs what its iterations cost. The status
    is computed here, never taken from the QP solver: converged, iteration_limit,
    infeasible (a safety slack is needed) or numerical_failure (non-finite iterate, or a
    QP step that breaks its own linearised constraints).
    """
    m, lay = problem.mpc, problem.layout
    w, P = problem.w, problem.P
    n_rows = problem.g.shape[0]
    # The derivatives expanded to SX (less work array and time than as MX: the work sizes
    # are in generated/manifest.json, the times in `quadcbf profile`'s results/profile.md),
    # handed to the QP step as their sparse rows: the step builds
    # H = 2JᵣᵀJᵣ and the LDP's rows from them on its own static workspace and the room for
    # M it declares in the work array (docs/mpc.md).
    jr_count, jr_cols, jr = sparse_rows(ca.sqrt(2) * ca.jacobian(problem.residual, w))
    Jg = ca.jacobian(problem.g, w)
    jg_count, jg_cols, jg = sparse_rows(Jg, problem.mirrored_rows)
    _check_mirrored(Jg, problem)
    # CasADi's common-subexpression elimination on the expanded SX: the Jacobians' rows
    # repeat the same sensitivities (fewer operations; MPC-CBF's registers stay
    # within the room that DAQP's M needs after it).
    lin = ca.Function("lin", [w, P], [jr, ca.sqrt(2) * problem.residual, jg,
                                       problem.g]).expand("lin", {"cse": True})
    viol = problem.violation()
    n_res = problem.residual.shape[0]
    rows_held = min(m.qp_rows_entered, n_rows)
    n_act = active_set_size(lay.n_w + n_rows)
    c = ca.vertcat(ca.DM.zeros(lay.n_u), m.slack_l1 * ca.DM.ones(m.obstacle_slots),
                   m.limit_slack_l1 * ca.DM.ones(len(LIMIT_KINDS)))
    qp, qp_glue = qp_step(
        name, {"dims": ca.DM([lay.n_w, n_rows, n_res, rows_held]), "cost": c,
               "lbw": problem.lbw, "ubw": problem.ubw, "lbg": problem.lbg, "ubg": problem.ubg,
               "active_to": ca.DM(_inverse(shifted_constraints(problem)))},
        {"jr_count": jr_count, "jr_cols": jr_cols, "jg_count": jg_count, "jg_cols": jg_cols,
         "jg_linear": linear_rows(Jg, problem)},
        {"jr": jr.shape[0], "res": n_res, "jg": jg.shape[0], "w": lay.n_w, "g": n_rows,
         "active": n_act, "hessian": 1, "shift": 1}, rows_held)

    # One SQP iteration on z = [w, done, iterations, step, bad, violation, active set], unrolled
    # sqp_max_iter times as calls of one function: each call's z is dead once the next has
    # read it, so the work array holds two z, and P and max_iter, which do not change, are
    # arguments rather than part of z (CasADi's fold keeps every step's result). Each level
    # of functions called reserves work for its arguments, so the iteration is one function
    # and a switch. The last QP's active set starts the next QP (as masks, not
    # multipliers: z is kept small); the first QP starts from the previous control step's
    # final active set, shifted like the plan (an input, as w_prev is). The violation of
    # the last iterate, which the convergence test computed, is carried for the status:
    # evaluating g again at the same point would add to the RTI step's host time
    # (`quadcbf profile`).
    nz, nP = lay.n_w + 5 + n_act, P.shape[0]
    z, zP, max_iter_z = ca.MX.sym("z", nz), ca.MX.sym("P", nP), ca.MX.sym("max_iter")
    wk, iters, act_k = z[:lay.n_w], z[lay.n_w + 1], z[lay.n_w + 5:]
    jrk, rk, jgk, gk = lin(wk, zP)
    hessian = iters == 0 if m.sqp_fixed_hessian else 1  # the first iteration's, or each's
    dw, act_new, r_new = qp(jrk, rk, jgk, wk, gk, act_k, hessian, iters == 0)
    w_new, s_new = wk + dw, ca.norm_inf(dw)
    bad_new = ca.logic_not(r_new <= 1e-6 * (1 + ca.norm_inf(w_new)))  # NaN counts as bad
    v_new = viol(w_new, zP)
    conv_new = ca.logic_and(s_new <= m.sqp_tol, v_new <= m.sqp_tol)
    stop = ca.logic_or(ca.logic_or(conv_new, bad_new), iters + 1 >= max_iter_z)
    advance = ca.Function("sqp_advance", [z, zP, max_iter_z],
                          [ca.vertcat(w_new, stop, iters + 1, s_new, bad_new, v_new, act_new)])
    # done = 0: advance; otherwise the iterate stays, and the QP is skipped
    iteration = ca.Function.conditional(
        "sqp_iteration", [advance], ca.Function("sqp_done", [z, zP, max_iter_z], [z]))

    inputs = [ca.MX.sym(s.name, s.size) for s in lay.signals()]
    w_prev, max_iter = ca.MX.sym("w_prev", lay.n_w), ca.MX.sym("max_iter")
    active_prev = ca.MX.sym("active_prev", n_act)
    Pm = ca.vertcat(*inputs)
    # the first iteration always runs (done = 0), so the violation's inf is overwritten
    zf = ca.vertcat(problem.shifted(w_prev), 0, 0, ca.inf, 0, ca.inf, active_prev)
    for _ in range(m.sqp_max_iter):
        zf = iteration(zf[lay.n_w], zf, Pm, max_iter)
    wk, iters, step_norm, bad = zf[:lay.n_w], zf[lay.n_w + 1], zf[lay.n_w + 2], zf[lay.n_w + 3]
    fn, sin, sout, baked = _solver_function(problem, name, inputs, w_prev, max_iter,
                                            active_prev, wk, iters, step_norm, bad,
                                            zf[lay.n_w + 4], zf[lay.n_w + 5:],
                                            converged_tol=m.sqp_tol)
    # The QP's size (variables; bounds and rows; rows given to DAQP at most), for the static
    # workspace that serves it.
    qp_size = {"n": lay.n_w, "m": lay.n_w + n_rows, "rows": rows_held}
    return fn, sin, sout, {**baked, "links": ["daqp"], "qp": qp_size}, qp_glue


def _solver_function(problem: Problem, name, inputs, w_prev, max_iter, active_prev, wk, iters,
                     step_norm, bad, violation, active, converged_tol):
    """The generated solver's signature and computed status, shared by SQP and IPOPT.
    `violation` is `problem.violation()` at wk. The final QP's active set (`active`,
    active_set_size doubles) is an output, and the caller's next input `active_prev`, as
    the plan w is for w_prev."""
    lay, Pm = problem.layout, ca.vertcat(*inputs)
    cost = ca.Function("cost", [problem.w, problem.P], [problem.f]).expand()
    slack = ca.mmax(wk[lay.n_u:lay.n_u + lay.mpc.obstacle_slots])
    limit_slack = ca.mmax(wk[lay.n_u + lay.mpc.obstacle_slots:])
    # Comparisons, not mmax: CasADi's fmax (and so mmax) drops a NaN. A non-finite input
    # (obstacle, δ, u_prev) can leave the iterate finite and "converged" (a NaN row bound
    # is never met nor activated), so it is a numerical failure as a non-finite iterate is.
    finite = ca.logic_and(_all_below(wk, 1e300),
                          _all_below(ca.vertcat(Pm, w_prev, max_iter), ca.inf))
    converged = ca.logic_and(step_norm <= converged_tol, violation <= converged_tol)
    status = ca.if_else(ca.logic_or(bad, ca.logic_not(finite)), 3,
                        ca.if_else(slack > _FEAS_TOL, 2, ca.if_else(converged, 0, 1)))
    words = active_prev.shape[0] // 2

    def active_signal(name):
        return Signal(name, tuple(f"{half}{i}" for half in ("held", "lower")
                                  for i in range(words)))

    signals_in = (*lay.signals(), lay.w_signal("w_prev"), Signal("max_iter", ("max_iter",)),
                  active_signal("active_prev"))
    signals_out = (lay.w_signal("w"), Signal("u", input_fields(2)),
                   *(Signal(k, (k,)) for k in ("status", "iterations", "step_norm",
                                                "violation", "slack", "limit_slack",
                                                "cost")),
                   active_signal("active"))
    fn = ca.Function(name, [*inputs, w_prev, max_iter, active_prev],
                     [wk, wk[:2], status, iters, step_norm, violation, slack, limit_slack,
                      cost(wk, Pm), active],
                     [s.name for s in signals_in], [s.name for s in signals_out])
    m = problem.mpc
    return fn, signals_in, signals_out, {"status": STATUS, "ts_s": m.ts_s,
                                         "horizon": m.horizon, "slots": m.obstacle_slots,
                                         "safety": problem.safety,
                                         "terminal_cost": m.terminal_cost}


def ipopt_nlpsol(problem: Problem, max_iter: int | None = None, tol: float | None = None):
    """The reference: IPOPT on the same NLP with the paper's settings (≤ 20 iterations,
    tol 1e-8) unless told otherwise, as a CasADi Function to call from Python."""
    m = problem.mpc
    opts = {"ipopt.max_iter": max_iter or m.ipopt_max_iter, "ipopt.tol": tol or m.ipopt_tol,
            "ipopt.print_level": 0, "ipopt.sb": "yes", "print_time": False, "expand": True}
    return ca.nlpsol("ipopt_reference", "ipopt", problem.nlp(), opts)


def ipopt_solver(problem: Problem, name: str):
    """IPOPT as generated C (it links the libipopt of the casadi wheel), with the SQP
    solver's signature. Generated IPOPT exposes no return status: converged here means
    the final iterate meets the constraints to IPOPT's tolerance; max_iter is ignored
    (IPOPT's own limit applies) and iterations is reported as −1."""
    lay = problem.layout
    inputs = [ca.MX.sym(s.name, s.size) for s in lay.signals()]
    w_prev, max_iter = ca.MX.sym("w_prev", lay.n_w), ca.MX.sym("max_iter")
    n_act = active_set_size(lay.n_w + problem.g.shape[0])
    active_prev = ca.MX.sym("active_prev", n_act)  # the SQP's signature: ignored, no QP
    sol = ipopt_nlpsol(problem)(x0=problem.shifted(w_prev), p=ca.vertcat(*inputs),
                                lbx=problem.lbw, ubx=problem.ubw, lbg=problem.lbg,
                                ubg=problem.ubg)
    violation = problem.violation()(sol["x"], ca.vertcat(*inputs))
    fn, sin, sout, baked = _solver_function(problem, name, inputs, w_prev, max_iter,
                                            active_prev, sol["x"], ca.MX(-1), ca.MX(0),
                                            ca.MX(0), violation, ca.MX.zeros(n_act),
                                            converged_tol=problem.mpc.ipopt_tol ** 0.5)
    return fn, sin, sout, {**baked, "links": ["ipopt"]}
