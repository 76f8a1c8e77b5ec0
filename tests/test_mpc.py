"""MPC-DC / MPC-CBF: the generated solvers, their agreement with IPOPT, status, fallback."""

import json
from dataclasses import replace
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

from codegen.mpc import (SAFETY_KINDS, Problem, linear_rows, prediction_step,
                         riccati_fixed_point, shifted_constraints, stage_weight, terminal_weight)
from codegen.params import DEFAULT
from harness import agreement, metrics, scenario
from harness.cli import main
from harness.controllers import (CALL_FAILED, NMPC, NonFiniteInputError, ellipse_edges,
                                 hover_input, overlapping_groups)
from harness.generated import CompiledFunction, load_manifest
from harness.profile import recorded_inputs
from harness.simulate import simulate

MANIFEST = load_manifest()
MPC = MANIFEST["parameters"]["mpc"]
HOVER = hover_input(MANIFEST)
CONTROLLERS = [f"mpc-{k.replace('_', '-')}" for k in SAFETY_KINDS]


def ablated(ctrl, **fields):
    """`ctrl` flying a copy of its model constant with `fields` changed, as
    codegen/params.py would generate it (e.g. detour_margin_m = −1: no wall detour)."""
    ctrl._ablated = ctrl.ffi.new("quadcbf_mpc_model*", ctrl.model[0])
    for k, v in fields.items():
        setattr(ctrl._ablated, k, v)
    ctrl.state.model = ctrl._ablated
    return ctrl


def failing_call(ctrl):
    """A solver for `ctrl`'s step that always fails (returns non-zero, as the generated
    SQP does when its QP step gives up); kept on ctrl while it is used."""
    ctrl._failing = ctrl.ffi.callback("quadcbf_generated_fn", lambda *args: 1)
    return ctrl._failing


def problems(n, seed=11):
    rng = np.random.default_rng(seed)
    return [agreement.random_problem(rng, MPC, HOVER) for _ in range(n)]


def reference_sqp(kind: str):
    """A plain Gauss–Newton SQP on the same Problem in CasADi, with CasADi's DAQP interface
    (dense, cold-started QPs) and the same choice of Hessian (MPC.sqp_fixed_hessian): the
    same iterates as the generated solver, by another path."""
    pb = Problem(DEFAULT.mpc, DEFAULT.vehicle, kind)
    Jr, Jg = ca.jacobian(pb.residual, pb.w), ca.jacobian(pb.g, pb.w)
    lin = ca.Function("lin", [pb.w, pb.P], [2 * Jr.T @ Jr, 2 * Jr.T @ pb.residual, Jg,
                                             pb.lbg - pb.g, pb.ubg - pb.g, pb.lbw - pb.w,
                                             pb.ubw - pb.w]).expand()
    qp = ca.conic("qp", "daqp", {"h": ca.Sparsity.dense(pb.layout.n_w, pb.layout.n_w),
                                 "a": Jg.sparsity()})
    c = np.r_[np.zeros(pb.layout.n_u), MPC["slack_l1"] * np.ones(MPC["obstacle_slots"]),
              MPC["limit_slack_l1"] * np.ones(pb.layout.n_s - MPC["obstacle_slots"])]
    viol = pb.violation()

    def solve(a):
        P = np.concatenate([a[k] for k in ("x0", "u_prev", "ref", "obs", "p")])
        w = np.asarray(pb.shifted(ca.DM(a["w_prev"]))).ravel()
        for it in range(1, MPC["sqp_max_iter"] + 1):
            H_it, g, A, lba, uba, lbx, ubx = lin(w, P)
            if it == 1 or not MPC["sqp_fixed_hessian"]:
                H = H_it  # the solve's fixed Hessian, the first iteration's, or each's
            dw = np.asarray(qp(h=H, g=g + c, a=A, lba=lba, uba=uba, lbx=lbx,
                               ubx=ubx)["x"]).ravel()
            w = w + dw
            if max(abs(dw)) <= MPC["sqp_tol"] and float(viol(w, P)) <= MPC["sqp_tol"]:
                break
        return w, it
    return solve


@pytest.mark.parametrize("kind", SAFETY_KINDS)
def test_generated_sqp_equals_a_plain_sqp(kind):
    """The compiled SQP computes the iterates of a plain Gauss–Newton SQP on the same NLP.
    Its QPs run on generated/qp_daqp.c, which takes another path through DAQP (warm-started
    working set, rows set aside) to the same solution, so the two agree to rounding
    amplified by the QP, not bit for bit. Or, on a few problems, both stop in the same
    iterations on points apart by less than the SQP's tolerance: rows within DAQP's
    tolerance of their bound were taken as active on one path and not on the other, and
    the fixed Hessian's linear convergence carries the difference to the end (MPC-CBF
    continuous, problems 2 and 38: 1.5e-7 and 3.7e-7 apart, each as feasible)."""
    fn, ref = CompiledFunction(f"quadcbf_mpc_{kind}"), reference_sqp(kind)
    stalled = apart = 0
    for a in problems(50):
        got = fn.evaluate(**a, max_iter=[MPC["sqp_max_iter"]])
        w, iterations = ref(a)
        if got["status"][0] == 0 and iterations == MPC["sqp_max_iter"]:
            stalled += 1  # the plain SQP stalls where the warm-started one converges
            continue
        assert got["iterations"][0] == iterations
        if not np.allclose(got["w"], w, rtol=1e-8, atol=1e-10):
            assert iterations < MPC["sqp_max_iter"]  # both stopped on the tolerance test
            np.testing.assert_allclose(got["w"], w, rtol=0, atol=MPC["sqp_tol"])
            apart += 1
    assert stalled + apart <= 2


@pytest.mark.parametrize("kind", ["dc", "cbf"])
def test_generated_ipopt_equals_python_ipopt(kind):
    c = NMPC(f"mpc-{kind}", 2, solver="ipopt-c").fn
    py = NMPC(f"mpc-{kind}", 2, solver="ipopt").fn
    for a in problems(10):
        for f in (c, py):
            for k, v in a.items():
                f.inputs[k][:] = v
            f.call()
        np.testing.assert_allclose(c.outputs["u"], py.outputs["u"], rtol=1e-8, atol=1e-10)


@pytest.mark.parametrize("kind", SAFETY_KINDS)
def test_converged_sqp_reaches_the_ipopt_solution(kind):
    """≥ 50 seeded problems: first input within 1e-4 of converged IPOPT on ≥ 90 % of the
    feasible ones. Every other case is either a distinct local optimum of the nonconvex NLP
    (both feasible, costs differ) or a solve the SQP does not claim to have converged
    (docs/mpc.md lists them)."""
    s = agreement.summarise(agreement.study(kind, 50))
    assert s["feasible"] >= 40
    assert s["agree"] >= 0.9 * s["feasible"]
    for r in s["disagreements"]:
        costs_differ = abs(r["sqp_cost"] - r["ipopt_cost"]) > 1e-6 * (1 + abs(r["ipopt_cost"]))
        distinct_optimum = (r["sqp_violation"] <= 1e-6 and r["ipopt_violation"] <= 1e-6
                            and costs_differ)
        assert distinct_optimum or r["sqp_status"] != "converged", r


def test_rti_does_one_iteration_and_says_so():
    fn = CompiledFunction("quadcbf_mpc_cbf")
    out = fn.evaluate(**problems(1)[0], max_iter=[1])
    assert out["iterations"][0] == 1
    assert MANIFEST["functions"]["quadcbf_mpc_cbf"]["baked"]["status"][str(int(out["status"][0]))] \
        == "iteration_limit"


def test_unmeetable_constraint_is_reported_and_falls_back():
    """An obstacle whose keep-out δ + r holds the vehicle, its floor not (centre 0.6 m
    away; floor 0.3 + 0.15 + 0.05 m, keep-out 0.7 m): the plan needs slack → infeasible →
    the controller flies the next input of its previous plan and counts a fallback."""
    ctrl = NMPC("mpc-dc", 2)
    sc = scenario.load("static-2d")
    x = sc.initial_state(ctrl.fn.fields["x0"])
    none = np.zeros((0, 2))
    ctrl.set_obstacles(none, none, none, np.zeros(0))
    ctrl.step(0.0, x, sc.reference_at)
    assert ctrl.outputs["fallback"][0] == 0
    expected = ctrl.plan[2:4].copy()  # the previous plan's next input
    ctrl.set_obstacles(np.array([[0.6, -2.0]]), np.zeros((1, 2)), np.zeros((1, 2)), [0.3])
    u = ctrl.step(0.1, x, sc.reference_at)
    assert ctrl.outputs["status"][0] == 2
    assert ctrl.outputs["fallback"][0] == 1
    np.testing.assert_array_equal(u, expected)


HARD_LIMITS_INFEASIBLE = Path(__file__).parent / "data" / "hard_limits_infeasible_step.json"


def _hard_limits(problem):
    """Upper bounds on w that pin the state-limit slacks to 0: the paper's hard limits."""
    ubw = np.asarray(problem.ubw).ravel().copy()
    ubw[2 * MPC["horizon"] + MPC["obstacle_slots"]:] = 0
    return ubw


def test_a_step_infeasible_under_hard_limits_now_solves():
    """A recorded campaign step (1.47 m/s while catching up; its hard-limit QP made DAQP
    give up: call_failed): IPOPT finds the hard-limit NLP infeasible, and the generated
    SQP, in both modes, solves the softened one, relaxing the speed limit a little."""
    from codegen.mpc import Problem, ipopt_nlpsol
    rec = json.loads(HARD_LIMITS_INFEASIBLE.read_text())
    fn = CompiledFunction("quadcbf_mpc_dc")
    a = {k: np.array(rec[k]) for k in ("x0", "u_prev", "ref", "obs", "p")}
    n_w = len(fn.fields["w_prev"])
    a["w_prev"] = np.concatenate([rec["w_prev"], np.zeros(n_w - len(rec["w_prev"]))])
    problem = Problem(DEFAULT.mpc, DEFAULT.vehicle, "dc")
    ipopt = ipopt_nlpsol(problem, max_iter=500, tol=1e-10)
    P = np.concatenate([a[k] for k in ("x0", "u_prev", "ref", "obs", "p")])
    ipopt(x0=a["w_prev"], p=P, lbx=problem.lbw, ubx=_hard_limits(problem), lbg=problem.lbg,
          ubg=problem.ubg)
    assert ipopt.stats()["return_status"] == "Infeasible_Problem_Detected"
    for max_iter, status in ((MPC["sqp_max_iter"], "converged"), (1, "iteration_limit")):
        out = fn.evaluate(**a, max_iter=[max_iter])  # raises if the call fails
        assert fn.meta["baked"]["status"][str(int(out["status"][0]))] == status
        assert out["slack"][0] == 0 and 1e-4 < out["limit_slack"][0] < 0.01
        speed = fn.fields["w"].index("sigma.speed")
        assert out["w"][speed] == out["limit_slack"][0]  # the speed limit, not the others


@pytest.mark.parametrize("kind", ["dc", "cbf"])
def test_softened_limits_are_exact(kind):
    """Where the paper's hard limits can be met, the softened NLP has the same solution:
    no state-limit slack, and the first input of IPOPT with the slacks pinned to 0."""
    from codegen.mpc import Problem, ipopt_nlpsol
    problem = Problem(DEFAULT.mpc, DEFAULT.vehicle, kind)
    ipopt = ipopt_nlpsol(problem, max_iter=500, tol=1e-10)
    fn = CompiledFunction(f"quadcbf_mpc_{kind}")
    hard = _hard_limits(problem)
    compared = 0
    for a in problems(10):
        out = fn.evaluate(**a, max_iter=[MPC["sqp_max_iter"]])
        assert out["limit_slack"][0] == 0
        P = np.concatenate([a[k] for k in ("x0", "u_prev", "ref", "obs", "p")])
        sol = ipopt(x0=a["w_prev"], p=P, lbx=problem.lbw, ubx=hard, lbg=problem.lbg,
                    ubg=problem.ubg)
        if ipopt.stats()["return_status"] == "Solve_Succeeded" and out["status"][0] == 0:
            np.testing.assert_allclose(out["u"], np.asarray(sol["x"]).ravel()[:2], atol=1e-6)
            compared += 1
    assert compared >= 5  # the comparison ran, not only the slack check (cbf: 6 of 10)


def test_nan_state_is_refused():
    ctrl = NMPC("mpc-cbf", 2)
    with pytest.raises(NonFiniteInputError, match="theta"):
        ctrl.step(0.0, np.array([0, 0, -2, 0, np.nan, 0.0]), lambda t: np.zeros((len(t), 6)))


@pytest.mark.parametrize("kind", ["dc", "cbf"])
@pytest.mark.parametrize("field", ["obs", "p", "u_prev", "w_prev"])
def test_a_non_finite_input_is_never_reported_as_a_solution(kind, field):
    """Called directly (the harness refuses these before the call), the generated solver
    reports a NaN obstacle radius, δ, last input or warm start as numerical_failure, or
    its call fails (the harness's call_failed), never converged: a NaN row bound is
    neither met nor ever activated by the QP."""
    fn = CompiledFunction(f"quadcbf_mpc_{kind}")
    a = {k: np.array(v, dtype=float) for k, v in next(iter(problems(1))).items()}
    if field == "obs":  # slot 0: [p, v, a, r, active]
        a["obs"][6], a["obs"][7] = np.nan, 1.0
    else:
        a[field][0] = np.nan
    try:
        out = fn.evaluate(**a, max_iter=[MPC["sqp_max_iter"]])
    except RuntimeError as e:
        assert "returned a non-zero status" in str(e)
        return
    assert fn.meta["baked"]["status"][str(int(out["status"][0]))] == "numerical_failure"


@pytest.mark.parametrize("kind", SAFETY_KINDS)
def test_the_shift_gives_each_constraint_its_successors_place(kind):
    """shifted_constraints: a bound or row of step k takes the active-set state of the same
    one at step k + 1: the same bounds, its input columns two later (one step), the same
    slack; the last step's take none, and no constraint's state is taken twice."""
    pb = Problem(DEFAULT.mpc, DEFAULT.vehicle, kind)
    n_w, n_u, N = pb.layout.n_w, pb.layout.n_u, MPC["horizon"]
    pattern = np.array(ca.DM(ca.jacobian(pb.g, pb.w).sparsity(), 1)) != 0
    lo = np.r_[pb.lbw.full().ravel(), pb.lbg.full().ravel()]
    hi = np.r_[pb.ubw.full().ravel(), pb.ubg.full().ravel()]
    shift = shifted_constraints(pb)
    assert len(shift) == n_w + pb.g.shape[0]
    for k, f in enumerate(shift):
        if f < 0:
            continue
        assert lo[f] == lo[k] and hi[f] == hi[k]
        if k < n_w:
            assert f == (k + 2 if k < n_u else k)
            continue
        row, succ = pattern[k - n_w], pattern[f - n_w]
        assert np.all(succ[2:n_u] >= row[:n_u - 2]) and np.array_equal(succ[n_u:], row[n_u:])
    taken = [f for f in shift if f >= 0]
    assert len(set(taken)) == len(taken)
    per_step = (pb.g.shape[0] - MPC["obstacle_slots"] * N) // N  # state limits and Δu
    assert shift.count(-1) == 2 + per_step + MPC["obstacle_slots"]


@pytest.mark.parametrize("kind", ["dc", "cbf"])
def test_an_active_set_input_that_is_no_mask_starts_cold(kind):
    """active_prev words that are not masks (NaN, ±∞, negative, fractional, ≥ 2^52), or
    masks naming more rows than the QP step holds, are ignored: the solve is the cold
    one, bit for bit."""
    fn = CompiledFunction(f"quadcbf_mpc_{kind}")
    a, n_act = problems(1)[0], fn.inputs["active_prev"].size
    for max_iter in (1, MPC["sqp_max_iter"]):
        cold = fn.evaluate(**a, max_iter=[max_iter], active_prev=np.zeros(n_act))
        for bad in (np.nan, np.inf, -np.inf, -1.0, 0.5, 2.0 ** 52, 1e300, 2.0 ** 52 - 1):
            got = fn.evaluate(**a, max_iter=[max_iter], active_prev=np.full(n_act, bad))
            for k in ("w", "status", "iterations"):
                np.testing.assert_array_equal(got[k], cold[k], err_msg=f"{bad}: {k}")


@pytest.mark.parametrize("controller", ["mpc-dc", "mpc-cbf"])
def test_the_carried_active_set_saves_qp_iterations_not_accuracy(controller):
    """The closed loop carries each solve's final active set into the next (NMPC, as the
    plan): the RTI steps of a recorded run, each started from it, give the first inputs of
    the cold-started steps to rounding, with the same statuses, in fewer DAQP iterations."""
    rows = recorded_inputs("moving-2d", controller, solver="rti")
    fn = NMPC(controller, 2, solver="rti").fn
    assert not rows["active_prev"][0].any() and rows["active_prev"][1:].any(axis=1).mean() > 0.9
    counts = fn.ffi.new("size_t[7]")
    iterations, u = {}, {}
    for mode in ("cold", "warm"):
        fn.lib.quadcbf_qp_counts(counts)
        before, u[mode] = counts[4], []
        for s in range(len(rows["x0"])):
            act = rows["active_prev"][s] if mode == "warm" else 0 * rows["active_prev"][s]
            out = fn.evaluate(**{k: v[s] for k, v in rows.items() if k != "active_prev"},
                              active_prev=act)
            u[mode].append((out["u"].copy(), out["status"][0]))
            if mode == "warm" and s + 1 < len(rows["x0"]) and out["status"][0] in (0, 1):
                # the harness handed this solve's set to the next one
                np.testing.assert_array_equal(rows["active_prev"][s + 1], out["active"])
        fn.lib.quadcbf_qp_counts(counts)
        iterations[mode] = counts[4] - before
    for (uc, sc), (uw, sw) in zip(u["cold"], u["warm"]):
        assert sc == sw and np.abs(uc - uw).max() <= 1e-9
    assert iterations["warm"] < 0.8 * iterations["cold"]


def test_linear_rows_are_the_input_rate_and_pitch_rows():
    """The rows of g whose gradient does not depend on w: every input-rate row, every pitch
    and pitch-rate limit, not the speed limits (through sin θ) nor the safety rows after
    step 1 (whose position does not depend on the inputs: its row is the slack's alone)
    (codegen.mpc.linear_rows)."""
    problem = Problem(DEFAULT.mpc, DEFAULT.vehicle, "dc")
    linear = linear_rows(ca.jacobian(problem.g, problem.w), problem)
    N, per_step = DEFAULT.mpc.horizon, 8  # state-limit rows of a step: speed 4, θ 2, θ̇ 2
    limits, rates = N * per_step, 2 * N
    assert all(linear[k * per_step + i] for k in range(N) for i in range(4, 8))
    assert all(linear[limits:limits + rates])
    assert not all(linear[k * per_step] for k in range(N))
    safety = linear[limits + rates:]
    assert all(safety[j * N] for j in range(DEFAULT.mpc.obstacle_slots))
    assert not any(safety[j * N + k] for j in range(DEFAULT.mpc.obstacle_slots)
                   for k in range(1, N))


@pytest.mark.parametrize("controller", ["mpc-dc", "mpc-cbf"])
def test_converged_solves_keep_the_factors_of_unchanged_rows(controller):
    """After a converged solve's first QP, the working set's leading bounds and linear rows
    are activated on the previous QP's LDLᵀ factors (generated/qp_daqp.c: activate_warm),
    which an RTI step, one QP per solve, never has."""
    rows = recorded_inputs("moving-2d", controller, solver="sqp")
    kept = {}
    for solver in ("rti", "sqp"):
        fn = NMPC(controller, 2, solver=solver).fn
        counts = fn.ffi.new("size_t[7]")
        fn.lib.quadcbf_qp_counts(counts)
        before = counts[6]
        for s in range(len(rows["x0"])):
            fn.evaluate(**{k: v[s] for k, v in rows.items() if k != "max_iter"},
                        max_iter=[1 if solver == "rti" else MPC["sqp_max_iter"]])
        fn.lib.quadcbf_qp_counts(counts)
        kept[solver] = counts[6] - before
    assert kept["rti"] == 0 and kept["sqp"] > len(rows["x0"])


def test_unknown_solver_and_parameter():
    with pytest.raises(ValueError, match="solver must be one of"):
        NMPC("mpc-dc", 2, solver="qpoases")
    with pytest.raises(ValueError, match="unknown parameter 'kp'"):
        NMPC("mpc-dc", 2, {"kp": 1.0})
    with pytest.raises(ValueError, match=r"gamma must be in \(0, 1\]"):
        NMPC("mpc-cbf", 2, {"gamma": 1.5})
    with pytest.raises(ValueError, match="no IPOPT C solver"):
        NMPC("mpc-cbf-cont", 2, solver="ipopt-c")


def test_qp_solver_runs_on_its_static_workspace():
    """Every QP of the SQP fits the static workspace of generated/qp_daqp.c (none refused)."""
    fn = CompiledFunction("quadcbf_mpc_cbf")
    size, before, after = (fn.ffi.new("size_t*") for _ in range(3))
    fn.lib.quadcbf_qp_stats(size, before)  # the count is the process's, other tests' too
    for a in problems(20):
        fn.evaluate(**a, max_iter=[MPC["sqp_max_iter"]])
    fn.lib.quadcbf_qp_stats(size, after)
    assert after[0] == before[0] and size[0] > 0


def test_qp_rows_set_aside_are_checked():
    """The QP step enters fewer rows than the QPs have, and checks those set aside at least
    once per QP that set any aside (counts of generated/qp_daqp.c)."""
    fn = CompiledFunction("quadcbf_mpc_dc")
    before = fn.ffi.new("size_t[7]")
    fn.lib.quadcbf_qp_counts(before)
    for a in problems(10):
        fn.evaluate(**a, max_iter=[1])
    after = fn.ffi.new("size_t[7]")
    fn.lib.quadcbf_qp_counts(after)
    qps, rows, entered, rounds, iterations = (a - b for a, b in zip(after[0:5], before[0:5]))
    assert qps == 10 and rows == 10 * MANIFEST["functions"]["quadcbf_mpc_dc"]["baked"]["qp"]["m"]
    assert 0 < entered < rows / 2 and rounds >= qps and iterations >= qps
    assert 0 < after[5] <= MANIFEST["functions"]["quadcbf_mpc_dc"]["baked"]["qp"]["rows"]


def test_a_full_qp_workspace_makes_room():
    """The tests' random problems' cold QPs break more rows than the workspace holds: rows
    that are inactive and met leave to make room (generated/qp_daqp.c: evict), and no QP is
    refused."""
    fn = CompiledFunction("quadcbf_mpc_dc")
    refused_before = fn.ffi.new("size_t*")
    fn.lib.quadcbf_qp_stats(fn.ffi.new("size_t*"), refused_before)
    for a in problems(50):
        for max_iter in (1, MPC["sqp_max_iter"]):
            fn.evaluate(**a, max_iter=[max_iter])
    counts, refused = fn.ffi.new("size_t[7]"), fn.ffi.new("size_t*")
    fn.lib.quadcbf_qp_counts(counts)
    fn.lib.quadcbf_qp_stats(fn.ffi.new("size_t*"), refused)
    assert counts[5] == MANIFEST["functions"]["quadcbf_mpc_dc"]["baked"]["qp"]["rows"]
    assert refused[0] == refused_before[0]


@pytest.mark.parametrize("scenario_name", ["static-2d", "moving-2d"])
@pytest.mark.parametrize("controller", ["mpc-dc", "mpc-cbf"])
def test_closed_loop_without_collisions(scenario_name, controller):
    res = simulate(scenario.load(scenario_name), controller)
    m = metrics.summary(res)
    assert metrics.collisions(res) == 0
    assert m["fallbacks"] == sum(m["solver_status"].get(k, 0)
                                 for k in ("infeasible", "numerical_failure", "call_failed"))
    assert m["mae"] < 0.5


def test_cli_simulate_mpc_json(tmp_path):
    js = tmp_path / "run.json"
    assert main(["simulate", "--scenario", "static-2d", "--controller", "mpc-cbf",
                 "--solver", "rti", "--out", str(tmp_path), "--json", str(js)]) == 0
    run = json.loads(js.read_text())
    assert run["solver"] == "rti"
    assert set(run["metrics"]["solver_status"]) <= {"converged", "iteration_limit",
                                                     "infeasible", "numerical_failure",
                                                     "call_failed"}
    status = run["metrics"]["solver_status"]
    assert run["metrics"]["fallbacks"] == sum(status.get(k, 0) for k in (
        "infeasible", "numerical_failure", "call_failed"))
    assert sum(status.values()) == 240  # one solve per 0.1 s control period of the 24 s run


def test_closest_approach_ranks_by_what_the_horizon_sees():
    """The step's ranking (quadcbf_rank_obstacles over the horizon N·T = 1.5 s): a
    vehicle at 1 m/s along x, obstacles ahead (closest approach 1.3 m), beside (0.8 m),
    far ahead (8.3 m) and far ahead but coming at 6 m/s (−0.2 m: it meets the vehicle
    within the horizon); three slots take the coming, the beside and the ahead ones, in
    their given order."""
    ctrl = NMPC("mpc-dc", 2)
    pos = np.array([[3.0, 0.0], [0.0, 1.0], [10.0, 0.0], [10.0, 0.0]])
    vel = np.zeros_like(pos)
    vel[3, 0] = -6.0
    ctrl.set_obstacles(pos, vel, np.zeros_like(pos), np.full(4, 0.2))
    x = np.array([0.0, 1.0, 0.0, 0.0, 0.0, 0.0])
    ctrl.step(0.0, x, lambda t: np.c_[t, np.zeros((len(t), 5))])
    assert ctrl.slot_of == [0, 1, 3]
    assert ctrl.counters["ranked"] == 1
    slots = ctrl.fn.inputs["obs"].reshape(MPC["obstacle_slots"], -1)
    np.testing.assert_array_equal(slots[:, 2], [0.0, 0.0, -6.0])  # vx of each slot


def test_more_obstacles_than_slots_fly_with_the_most_relevant():
    """Seven obstacles, three slots: the three of least closest approach are handed on,
    in their given order, and the flight goes on."""
    sc = scenario.load("static-2d")
    ctrl = NMPC("mpc-cbf", 2, solver="rti")
    x = sc.initial_state(ctrl.fn.fields["x0"])
    pos = np.array([[9.0, -2.0], [1.0, -1.0], [30.0, 0.0], [2.0, -2.0], [20.0, -2.0],
                    [1.5, -3.0], [8.0, -5.0]])
    zero = np.zeros_like(pos)
    ctrl.set_obstacles(pos, zero, zero, np.full(7, 0.2))
    ctrl.step(0.0, x, sc.reference_at)
    slots = ctrl.fn.inputs["obs"].reshape(MPC["obstacle_slots"], -1)
    np.testing.assert_array_equal(slots[:, :2], pos[[1, 3, 5]])
    assert (slots[:, -1] == 1).all()
    many = sc.model_copy(update={"obstacles": [
        scenario.Obstacle(position_m=[4.0 + 1.5 * i, -2.4 + 0.8 * (i % 2)], radius_m=0.2)
        for i in range(6)]})
    res = simulate(many, "mpc-cbf", solver="rti")
    assert metrics.collisions(res) == 0


STALE = DEFAULT.mpc.stale_plan_steps  # failed steps flown on the previous plan


def test_a_failing_generated_call_is_a_counted_fallback():
    """A non-zero return of the generated solver (DAQP giving up) is status call_failed:
    the plan flies on for stale_plan_steps steps, then the position hold; never raised.
    A solve that only needs slack flies its least-violation plan after the stale steps."""
    sc = scenario.load("static-2d")
    ctrl = NMPC("mpc-dc", 2)
    x = sc.initial_state(ctrl.fn.fields["x0"])
    none = np.zeros((0, 2))
    ctrl.set_obstacles(none, none, none, np.zeros(0))
    ctrl.step(0.0, x, sc.reference_at)

    ctrl.state.call = failing_call(ctrl)
    kinds = []
    for k in range(STALE + 2):
        ctrl.step(0.1 * (k + 1), x, sc.reference_at)
        assert ctrl.outputs["status"][0] == CALL_FAILED and ctrl.outputs["fallback"][0] == 1
        assert np.isfinite(ctrl.outputs["u"]).all()
        kinds.append(int(ctrl.outputs["fallback_kind"][0]))
    assert kinds == [1] * STALE + [3, 3]  # previous plan, then the escape
    assert ctrl.status_names[str(CALL_FAILED)] == "call_failed"
    ctrl.state.call = ctrl.model.call  # the generated SQP again: a keep-out holding the
    # vehicle needs slack
    ctrl.step(0.9, x, sc.reference_at)
    ctrl.set_obstacles(np.array([[0.6, -2.0]]), np.zeros((1, 2)), np.zeros((1, 2)), [0.3])
    kinds = []
    for k in range(STALE + 1):
        ctrl.step(1.0 + 0.1 * k, x, sc.reference_at)
        assert ctrl.outputs["status"][0] == 2
        kinds.append(int(ctrl.outputs["fallback_kind"][0]))
    assert kinds == [1] * STALE + [2]
    np.testing.assert_array_equal(ctrl.outputs["u"], ctrl.fn.outputs["w"][:2])


def test_an_obstacle_inside_the_floor_fails_the_call_and_the_vehicle_escapes():
    """The vehicle within contact + margin of an obstacle (0.45 m from its centre, floor
    0.5 m): no plan meets the hard floor, the QP step refuses (call_failed), and once the
    previous plan is used up the escape steers away from the obstacle (−x) and brakes."""
    ctrl = NMPC("mpc-dc", 2)
    sc = scenario.load("static-2d")
    x = sc.initial_state(ctrl.fn.fields["x0"])
    none = np.zeros((0, 2))
    ctrl.set_obstacles(none, none, none, np.zeros(0))
    ctrl.step(0.0, x, sc.reference_at)  # a plan to fall back on
    ctrl.set_obstacles(np.array([[0.45, -2.0]]), np.zeros((1, 2)), np.zeros((1, 2)), [0.3])
    kinds = []
    for k in range(1, STALE + 3):
        ctrl.step(0.1 * k, x, sc.reference_at)
        assert ctrl.outputs["status"][0] == CALL_FAILED
        kinds.append(int(ctrl.outputs["fallback_kind"][0]))
    assert kinds == [1] * STALE + [3, 3]
    np.testing.assert_allclose(ctrl.rest_at, [0.45 - 0.7, -2.0], rtol=0, atol=1e-12)


def _fly_escape(ctrl, x, seconds: float) -> tuple[np.ndarray, np.ndarray]:
    """The escape flown on the torque plant at the MPC's rate from state x: the positions
    of every physics period and the final state. Every solve fails from the first step on
    (there is no plan to fly): each step flies the escape."""
    ctrl.state.call = failing_call(ctrl)
    plant = CompiledFunction("quadcbf_plant2d")
    plant.inputs["h"][0] = plant.meta["baked"]["h_default_s"]
    baked = plant.meta["baked"]
    per_step = round(MPC["ts_s"] / (baked["h_default_s"] * baked["substeps"]))
    path = []
    for k in range(round(seconds / MPC["ts_s"])):
        plant.inputs["u"][:] = ctrl.step(k * MPC["ts_s"], x, lambda t: np.zeros((len(t), 6)))
        assert ctrl.outputs["fallback_kind"][0] == 3
        for _ in range(per_step):
            plant.inputs["x"][:] = x
            plant.call()
            x = plant.outputs["x_next"].copy()
            path.append(x[[0, 2]])
    return np.array(path), x


def test_the_escape_stops_a_drifting_vehicle():
    """The escape fallback, clear of obstacles, from a 0.4 m/s drift (the drift that
    carried the old open-loop hover into an obstacle) stops the vehicle within 0.15 m and
    holds it."""
    path, x = _fly_escape(NMPC("mpc-dc", 2), np.array([0.0, 0.4, -2.0, -0.3, 0.05, 0.0]), 8.0)
    drift = np.linalg.norm(path - [0.0, -2.0], axis=1)
    assert drift.max() < 0.15
    assert drift[-1] < 1e-3 and np.abs(x[[1, 3]]).max() < 1e-3


def _linearised_at_hover(mpc):
    """A, B of the prediction step at hover, by CasADi's AD."""
    x, u = ca.SX.sym("x", 6), ca.SX.sym("u", 2)
    jac = ca.Function("AB", [x, u], [ca.jacobian(prediction_step(mpc, DEFAULT.vehicle, x, u),
                                                 ca.vertcat(x, u))])
    AB = np.asarray(jac(np.zeros(6), HOVER))
    return AB[:, :6], AB[:, 6:]


@pytest.mark.parametrize("prediction", ["euler", "rk4"])
def test_terminal_weight_is_the_riccati_fixed_point(prediction):
    """P of the LQR terminal cost solves the discrete algebraic Riccati equation of the
    prediction step linearised at hover, and the terminal rows' LᵀL is P."""
    mpc = replace(DEFAULT.mpc, prediction=prediction)
    P = terminal_weight(mpc, DEFAULT.vehicle)
    A, B = _linearised_at_hover(mpc)
    Q, R = stage_weight(mpc), mpc.r1w * np.diag(mpc.input_split)
    rhs = Q + A.T @ P @ A - A.T @ P @ B @ np.linalg.solve(R + B.T @ P @ B, B.T @ P @ A)
    np.testing.assert_allclose(P, rhs, rtol=0, atol=1e-9 * np.abs(P).max())
    L = Problem(mpc, DEFAULT.vehicle, "dc").terminal_root
    np.testing.assert_allclose(L.T @ L, P, rtol=0, atol=1e-12 * np.abs(P).max())


def test_a_terminal_cost_that_cannot_be_had_is_refused():
    with pytest.raises(ValueError, match="not a stabilising"):  # an unreachable unstable mode
        riccati_fixed_point(np.diag([1.1, 0.5]), np.array([[0.0], [1.0]]), np.zeros((2, 2)),
                            np.eye(1))
    with pytest.raises(ValueError, match="did not converge in 3 iterations"):
        riccati_fixed_point(*_linearised_at_hover(DEFAULT.mpc), stage_weight(DEFAULT.mpc),
                            np.eye(2), max_iter=3)
    with pytest.raises(ValueError, match="terminal_cost must be one of"):
        Problem(replace(DEFAULT.mpc, terminal_cost="riccati"), DEFAULT.vehicle, "dc")


def test_the_terminal_cost_adds_p_minus_q_at_step_n():
    """The NLP's cost is the paper's plus (x_N − x_r)ᵀ(P − Q)(x_N − x_r), x_r the
    reference's end with its rate, in 3 more residual rows (step N's 3 merged into 6)."""
    paper = Problem(replace(DEFAULT.mpc, terminal_cost="none"), DEFAULT.vehicle, "cbf")
    ours = Problem(DEFAULT.mpc, DEFAULT.vehicle, "cbf")
    assert ours.residual.shape[0] == paper.residual.shape[0] + 3
    N, ts = MPC["horizon"], MPC["ts_s"]
    D = terminal_weight(DEFAULT.mpc, DEFAULT.vehicle) - stage_weight(DEFAULT.mpc)
    costs = [ca.Function("f", [pb.w, pb.P], [pb.f]) for pb in (paper, ours)]
    for a in problems(5):
        P = np.concatenate([a[k] for k in ("x0", "u_prev", "ref", "obs", "p")])
        w, x = a["w_prev"] + 0.01, a["x0"]
        for k in range(N):
            x = np.asarray(prediction_step(DEFAULT.mpc, DEFAULT.vehicle, x,
                                           w[2 * k:2 * k + 2])).ravel()
        r = a["ref"].reshape(N, 3)
        x_r = np.column_stack([r[-1], (r[-1] - r[-2]) / ts]).ravel()
        f_paper, f_ours = (float(f(w, P)) for f in costs)
        assert f_ours == pytest.approx(f_paper + (x - x_r) @ D @ (x - x_r), rel=1e-12)


@pytest.mark.parametrize("solver", ["sqp", "rti"])
def test_the_mpc_settles_onto_a_held_point(solver):
    """The stop of docs/mpc.md (a 4 s cruise at 0.75 m/s, then the end held): with the
    paper's cost MPC-DC swings ±1.8 m about the held point; with the terminal cost it stays
    within 1 cm of it from 14 s on."""
    sc = scenario.Scenario.model_validate({
        "name": "stop", "dim": 2, "duration_s": 24.0, "vehicle_radius_m": 0.15,
        "initial": {"position_m": [0.0, -2.0]},
        "reference": {"kind": "line", "start_m": [0.0, -2.0], "velocity_m_s": [0.75, 0.0],
                      "hold_s": 4.0}})
    res = simulate(sc, "mpc-dc", solver=solver)
    late = res.state[res.t >= 14.0]
    assert np.abs(late[:, 0] - 3.0).max() < 0.01 and np.abs(late[:, 2] + 2.0).max() < 0.01


def test_python_ipopt_solves_the_nlp_generated_was_built_with():
    # The manifest's parameters, not codegen/params.py's: with the terminal cost switched
    # off in the parameters handed over, the reference's NLP has it off too (and its cost
    # differs from the default NLP's at the same point), so an edit of params.py that was
    # not regenerated cannot make IPOPT fly another NLP than the generated solvers.
    from harness.controllers import _IpoptFromPython
    params = load_manifest()["parameters"]
    like = CompiledFunction("quadcbf_mpc_dc")
    ours = _IpoptFromPython(like, "dc", params)
    assert ours.problem.mpc == DEFAULT.mpc
    paper = _IpoptFromPython(like, "dc", {**params, "mpc": {**params["mpc"],
                                                            "terminal_cost": "none"}})
    assert paper.problem.mpc.terminal_cost == "none"
    a = problems(1)[0]
    P = np.concatenate([a[k] for k in ("x0", "u_prev", "ref", "obs", "p")])
    w = ours.problem.shifted(a["w_prev"])
    cost = [float(ca.Function("f", [pb.w, pb.P], [pb.f])(w, P)) for pb in
            (ours.problem, paper.problem)]
    assert cost[0] != pytest.approx(cost[1], rel=1e-6)


def _two_circle_wall():
    """Two overlapping keep-outs (circles of 0.7 m, centres 0.9 m apart) across level
    flight at z = −2 m: they reach 1.0 m past it towards +z and 1.15 m towards −z."""
    centres = np.array([[5.0, -1.7], [5.5, -2.45]])
    return centres, np.full((2, 2), 0.7)


def test_overlapping_groups_chain_and_skip_apart():
    centres, axes = _two_circle_wall()
    def groups(c, a):
        return [g.tolist() for g in overlapping_groups(c, a, ellipse_edges(c, a, 64))]
    far = np.vstack([centres, [[9.0, -2.0]]])
    assert groups(far, np.vstack([axes, [[0.7, 0.7]]])) == [[0, 1]]  # the third: no group
    chain = np.array([[0.0, 0.0], [1.2, 0.0], [2.4, 0.0]])  # 0–1 and 1–2 overlap, 0–2 not
    assert groups(chain, np.full((3, 2), 0.7)) == [[0, 1, 2]]


TS, N = MPC["ts_s"], MPC["horizon"]
# two r = 0.3 m obstacles 1.2 m apart across level flight at z = −2 m (a campaign's wall)
WALL = np.array([[19.6, -2.6], [19.6, -1.4]])


def _walled_controller(obstacle_velocity=0.0):
    """MPC-DC with the wall ahead and three lone obstacles nearer the vehicle (at rest at
    x = 18 m), which take the three slots."""
    ctrl = NMPC("mpc-dc", 2)
    lone = np.array([[18.0, -3.2], [18.0, -0.8], [16.6, -2.0]])
    pos = np.vstack([lone, WALL])
    vel = np.zeros_like(pos)
    vel[3:, 1] = obstacle_velocity
    ctrl.set_obstacles(pos, vel, np.zeros_like(pos), np.full(len(pos), 0.3))
    x = np.array([18.0, 0.0, -2.0, 0.0, 0.0, 0.0])
    return ctrl, x


def _detoured(ctrl, x) -> tuple[np.ndarray, np.ndarray]:
    """One step of `ctrl` at t = 23 s on a line at z = −2 m, 0.75 m/s from x = 1 m (its
    horizon at x 18.3–19.4 m, into the wall's pair): the horizon's reference positions
    given, and those the NLP was handed."""
    def reference_at(t):
        return np.c_[np.minimum(0.75 * t, 40.0) + 1.0, np.full(len(t), -2.0),
                     np.zeros((len(t), 4))]
    ctrl.step(23.0, x, reference_at)
    given = reference_at(23.0 + TS * np.arange(1, N + 1))[:, :2]
    return given, ctrl.nlp_ref[:, :2].copy()


def test_wall_detour_judges_groups_on_every_obstacle_not_the_slots():
    """The MPC's three slots hold the lone obstacles, none of the wall's pair; the detour
    still takes the reference round the pair (before, it judged the slots: no group)."""
    ctrl, x = _walled_controller()
    given, flown = _detoured(ctrl, x)
    assert ctrl.slot_of == [0, 1, 2]  # the lone ones, not the wall's 3 and 4
    assert np.abs(flown - given).max() > 0.3
    assert ctrl.detour_moved > 0 and ctrl.counters["detour_moves"] == 1


@pytest.mark.parametrize("drift_m, moved", [(1e-9, True), (0.5 * MPC["detour_margin_m"], True),
                                            (2 * MPC["detour_margin_m"], False)])
def test_wall_detour_static_is_moving_less_than_the_margin_over_the_horizon(drift_m, moved):
    """The wall's pair drifting drift_m over the horizon: an estimated drift of 1e-9 m
    (before: velocity exactly 0 only) or half the margin is static, a wall; twice the
    margin is moving, left out."""
    speed = drift_m / (N * TS)
    ctrl, x = _walled_controller(speed)
    given, flown = _detoured(ctrl, x)
    assert (np.abs(flown - given).max() > 0.3) == moved


def test_mpc_delta_is_bounded_as_on_the_vehicle():
    """δ above RANGE_FACTOR × its default (2 m), the SITL vehicle's bound too, or below
    its floor (default / RANGE_FACTOR; 0 is a keep-out of the bare radius) is refused with
    the range named; the bounds themselves are accepted."""
    from codegen.params import RANGE_FACTOR
    from firmware_sim import vehicle
    from harness.controllers import runtime_ranges
    assert vehicle.runtime_ranges is runtime_ranges
    top, floor = RANGE_FACTOR * MPC["delta_m"], MPC["delta_m"] / RANGE_FACTOR
    for name in ("mpc-dc", "mpc-cbf"):
        for bad in (0.0, 1e-45, 20.0, 1e9):
            with pytest.raises(ValueError, match=rf"delta must be in \[{floor:g}, {top:g}\]"):
                NMPC(name, 2, {"delta": bad})
        # the floor, with a vehicle small enough for the hard floor under it (below: refused)
        small = {"r_vehicle": floor - MPC["floor_margin_m"]}
        assert NMPC(name, 2, {"delta": floor, **small}).params["delta"] == floor
        with pytest.raises(ValueError, match="must be at least r_vehicle"):
            NMPC(name, 2, {"delta": floor})
        ctrl = NMPC(name, 2, {"delta": top})
        with pytest.raises(ValueError, match="must be in"):
            ctrl.set_params({"delta": top * 1.01})
        assert ctrl.params["delta"] == top  # a refused change leaves it


WALLED_STEP = Path(__file__).parent / "data" / "walled_step_cold_restart.json"


def _recorded_step(ctrl, rec):
    """Set `ctrl` to the recorded step's state: previous plan, input, active set and
    obstacles; returns (x0, reference_at) for NMPC.step at t = 0."""
    ctrl.plan[:] = rec["w_prev"]
    ctrl.u_prev[:] = rec["u_prev"]
    # recorded before the floor rows were appended to the constraints: their bits, the
    # last of each half of the masks (held, then lower), are 0
    held, lower = np.split(np.asarray(rec["active_prev"]), 2)
    ctrl.active[:] = np.concatenate([np.resize(np.r_[h, np.zeros(len(ctrl.active) // 2)],
                                               len(ctrl.active) // 2) for h in (held, lower)])
    rows = np.reshape(rec["obs"], (MPC["obstacle_slots"], -1))
    rows = rows[rows[:, -1] == 1]
    ctrl.set_obstacles(rows[:, 0:2], rows[:, 2:4], rows[:, 4:6], rows[:, 6])
    ref = np.reshape(rec["ref"], (-1, 3))
    return (np.array(rec["x0"]),
            lambda t: np.c_[ref[np.rint(t / MPC["ts_s"]).astype(int) - 1, :2],
                            np.zeros((len(t), 4))])


def test_cold_restart_recovers_a_solve_the_shifted_plan_did_not():
    """A recorded step in front of a wall (before the detour): from the shifted plan the
    full-step SQP runs to its iteration limit on an iterate that needs slack (status
    infeasible, not flown); solved again from the last input held it converges, with no
    slack, to converged IPOPT's objective, and that solve is flown."""
    rec = json.loads(WALLED_STEP.read_text())
    ctrl = ablated(NMPC("mpc-cbf", 2), detour_margin_m=-1.0, cold_restart=0)  # the restart alone
    x0, reference_at = _recorded_step(ctrl, rec)
    ctrl.step(0.0, x0, reference_at)
    assert ctrl.outputs["status"][0] == 2 and ctrl.outputs["fallback"][0] == 1
    assert ctrl.outputs["restart"][0] == 0
    assert ctrl.fn.outputs["iterations"][0] == MPC["sqp_max_iter"]
    shifted_cost = float(ctrl.outputs["cost"][0])
    ctrl = ablated(NMPC("mpc-cbf", 2), detour_margin_m=-1.0, cold_restart=1)
    x0, reference_at = _recorded_step(ctrl, rec)
    ctrl.step(0.0, x0, reference_at)
    assert ctrl.outputs["restart"][0] == 2  # the restart's solve kept
    assert ctrl.outputs["status"][0] == 0 and ctrl.outputs["fallback"][0] == 0
    assert ctrl.outputs["slack"][0] == pytest.approx(0, abs=1e-15)  # none but rounding's
    from codegen.mpc import ipopt_nlpsol
    problem = Problem(DEFAULT.mpc, DEFAULT.vehicle, "cbf")
    P = np.concatenate([rec[k] for k in ("x0", "u_prev", "ref", "obs", "p")])
    sol = ipopt_nlpsol(problem, max_iter=500, tol=1e-10)(
        x0=rec["w_prev"], p=P, lbx=problem.lbw, ubx=problem.ubw, lbg=problem.lbg,
        ubg=problem.ubg)
    assert ctrl.outputs["cost"][0] == pytest.approx(float(sol["f"]), rel=1e-4)
    assert ctrl.outputs["cost"][0] < shifted_cost / 5


WALLED = {name: Path(__file__).parent / "data" / f"walled-static-2d-s0-{name}.toml"
          for name in ("0064", "0225")}


@pytest.mark.parametrize("name, spec", [("0064", "mpc-cbf"), ("0064", "mpc-cbf:rti"),
                                        ("0225", "mpc-dc")])
def test_a_walled_campaign_scenario_goes_round(name, spec, monkeypatch):
    """Campaign scenarios whose reference runs into two static obstacles with overlapping
    keep-outs: before the wall detour each MPC stopped in front of them for the rest of
    the flight; now it goes round to the end, safely."""
    from harness import campaign
    text = WALLED[name].read_text()
    rec = campaign.run_one(text, spec)
    assert not rec["aborted"] and not rec["collision"] and not rec["stuck"]
    assert rec["end_error_m"] < 0.05
    assert rec["msm_m"] >= rec["delta"] - (0.01 if "cbf" in spec else 0.1)
    init = NMPC.__init__

    def without_detour(self, *args, **kwargs):  # the model as wall_detour = False makes it
        init(self, *args, **kwargs)
        ablated(self, detour_margin_m=-1.0)
    monkeypatch.setattr(NMPC, "__init__", without_detour)
    assert campaign.run_one(text, spec)["stuck"]  # it is a wall: without the detour, a stop


MIXED = Path(__file__).parent / "data" / "mixed-2d-example.toml"


@pytest.mark.parametrize("spec", ["mpc-cbf", "mpc-cbf:rti", "mpc-dc"])
def test_a_gap_narrower_than_two_delta_is_passed_above_the_floor(spec):
    """Static clutter with crossing movers, where δ cannot be kept: MPC-CBF's slack, one
    per slot for the whole horizon, let its least-violation plan cut 0.056 m into a static
    disc (SQP and RTI alike). With the hard floor it gives up δ, never contact: the
    closest surface-to-surface approach stays above 0 and the flight is not aborted."""
    from harness import campaign
    rec = campaign.run_one(MIXED.read_text(), spec)
    assert not rec["aborted"], rec["error"]
    assert not rec["collision"] and rec["min_clearance_m"] > 0
    assert rec["at_floor"] is (spec != "mpc-dc")  # MPC-DC keeps 0.2 m here: δ, not the floor


def test_the_floor_bounds_mpc_dc_slack_and_holds_mpc_cbf_at_every_step():
    """The floor's rows: MPC-DC's slack bound is (δ + r)² − (r + r_vehicle + margin)², so
    every soft row implies the floor; MPC-CBF's floor rows are eq. 22 at the floor, one a
    step, and each kind's rows are never slackened (no slack in their gradient)."""
    p = [0.4, 0.6, 0.3, 3.0, 0.15]
    slot = [1.0, -2.0, 0.0, 0.0, 0.0, 0.0, 0.3, 1.0]
    for kind in ("dc", "cbf"):
        pb = Problem(DEFAULT.mpc, DEFAULT.vehicle, kind)
        n_floor = 1 if kind == "dc" else MPC["horizon"]
        floor = pb.g[-MPC["obstacle_slots"] * n_floor:]
        slacks = slice(pb.layout.n_u, pb.layout.n_u + MPC["obstacle_slots"])
        grad = ca.Function("J", [pb.w, pb.P], [ca.jacobian(floor, pb.w)[:, slacks]])
        w = np.r_[np.tile(HOVER, MPC["horizon"]), np.zeros(pb.layout.n_s)]
        P = np.r_[[0.0, 0.0, -2.0, 0.0, 0.0, 0.0], HOVER, np.zeros(3 * MPC["horizon"]),
                  slot, np.zeros(16), p]
        J = np.asarray(grad(w, P))
        if kind == "dc":
            # s_0 ≤ room: the bound itself; the inactive slots' rows are the constant 1
            np.testing.assert_array_equal(J, -np.diag([1.0, 0.0, 0.0]))
            room = float(ca.Function("g", [pb.w, pb.P], [floor[0]])(w, P))
            assert room == pytest.approx((0.4 + 0.3) ** 2 - (0.3 + 0.15 + 0.05) ** 2)
        else:
            assert not J.any()
            values = np.asarray(ca.Function("g", [pb.w, pb.P], [floor])(w, P)).ravel()
            # at hover on the spot, 1 m from the centre: 1 − 0.5², then the inactive slots' 1
            np.testing.assert_allclose(values[:MPC["horizon"]], 1.0 - 0.5 ** 2, rtol=1e-12)
            np.testing.assert_array_equal(values[MPC["horizon"]:], 1.0)


def test_the_escape_brakes_and_steers_out_of_a_keep_out():
    """The last resort: a vehicle drifting at 0.4 m/s towards an obstacle 0.55 m ahead
    (centre; r = 0.2 m, inside δ + r = 0.6 m) brakes without contact and comes to rest
    outside the keep-out, on its own side. A hold in place would rest inside it."""
    ctrl = NMPC("mpc-dc", 2)
    centre = np.array([0.55, -2.0])
    ctrl.set_obstacles(centre[None], np.zeros((1, 2)), np.zeros((1, 2)), [0.2])
    path, x = _fly_escape(ctrl, np.array([0.0, 0.4, -2.0, 0.0, 0.0, 0.0]), 10.0)
    gaps = np.linalg.norm(path - centre, axis=1)
    assert gaps.min() > 0.2 + 0.15  # no contact (vehicle radius 0.15 m)
    assert gaps[-1] >= 0.6 - 0.01 and x[0] < centre[0]
    assert np.abs(x[[1, 3]]).max() < 0.01  # at rest
