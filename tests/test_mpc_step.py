"""The MPCs' onboard step (codegen/flight/quadcbf_mpc_step.c) against its specification
(quadcbf_mpc_step.h, docs/onboard.md): refusals, parameter rules, the fallback chain,
the cold restart, the escape and the counters. The solver is the generated SQP, or a
scripted one (a cffi callback in its place) where a test needs given solve outcomes."""

from __future__ import annotations

import math

import numpy as np
import pytest

from harness.controllers import NMPC, NonFiniteInputError
from harness.generated import load_manifest

MPC = load_manifest()["parameters"]["mpc"]
N, TS, STALE = MPC["horizon"], MPC["ts_s"], MPC["stale_plan_steps"]
OK, REFUSED_STATE, REFUSED_REFERENCE, REFUSED_OBSTACLES = 0, 1, 2, 3
NONE, PREVIOUS_PLAN, LEAST_VIOLATION, ESCAPE = 0, 1, 2, 3
X0 = np.array([0.0, 0.0, -2.0, 0.0, 0.0, 0.0])


def level(t):
    """A reference holding x = 0, z = −2 m."""
    return np.c_[np.zeros(len(t)), np.full(len(t), -2.0), np.zeros((len(t), 4))]


def ablated(ctrl, **fields):
    """`ctrl` flying a copy of its model constant with `fields` changed."""
    ctrl._ablated = ctrl.ffi.new("quadcbf_mpc_model*", ctrl.model[0])
    for k, v in fields.items():
        setattr(ctrl._ablated, k, v)
    ctrl.state.model = ctrl._ablated
    return ctrl


class Scripted:
    """A solver for ctrl's step whose outcomes are given, one per call: None fails the
    call (returns 1); else a dict of status, cost, and optionally w (default: hover with
    a mark in u_1), slack and active. Records each call's w_prev and active_prev."""

    def __init__(self, ctrl, outcomes):
        self.ctrl, self.outcomes, self.calls = ctrl, list(outcomes), []
        m, ffi = ctrl.model, ctrl.ffi
        self.n_w, self.n_act = m.n_w, m.n_active

        def solve(arg, res, iw, w, mem):
            view = lambda p, n: np.frombuffer(ffi.buffer(p, 8 * n), dtype=float)  # noqa: E731
            self.calls.append({"w_prev": view(arg[5], self.n_w).copy(),
                               "active_prev": view(arg[7], self.n_act).copy(),
                               "max_iter": arg[6][0]})
            r = self.outcomes[len(self.calls) - 1]
            if r is None:
                return 1
            plan = np.asarray(r.get("w", self.plan(len(self.calls))), dtype=float)
            view(res[0], self.n_w)[:] = plan
            view(res[1], 2)[:] = plan[:2]
            res[2][0], res[3][0] = r["status"], 3
            res[4][0] = res[5][0] = 0.0
            res[6][0], res[7][0], res[8][0] = r.get("slack", 0.0), 0.0, r["cost"]
            view(res[9], self.n_act)[:] = r.get("active", 0.0)
            return 0
        self.callback = ffi.callback("quadcbf_generated_fn", solve)
        ctrl.state.call = self.callback
        ctrl._scripted = self  # the callback lives as long as the step may call it

    def plan(self, k: int) -> np.ndarray:
        """The k-th call's default plan: hover inputs, each step's torque marked."""
        w = np.zeros(self.n_w)
        w[0:2 * N:2] = 0.001 * k + 1e-5 * np.arange(N)
        w[1:2 * N:2] = 2.943
        return w


def fly(ctrl, steps: int, x=X0) -> list[int]:
    kinds = []
    for k in range(steps):
        ctrl.step(k * TS, x, level)
        kinds.append(int(ctrl.outputs["fallback_kind"][0]))
    return kinds


def raw_step(ctrl) -> int:
    """The C step on the shell's input as it stands (no Python in between)."""
    return ctrl.lib.quadcbf_mpc_step(ctrl._in, ctrl._out, ctrl.state)


def state_without_counters(ctrl) -> bytes:
    ffi = ctrl.ffi
    raw = bytes(ffi.buffer(ctrl.state))
    at = ffi.offsetof("quadcbf_mpc_state", "counters")
    return raw[:at] + raw[at + ffi.sizeof("quadcbf_mpc_counters"):]


@pytest.mark.parametrize("case", ["state", "reference", "look-ahead", "obstacle", "radius",
                                  "count"])
def test_a_refusal_flies_the_safe_command_and_changes_nothing_else(case):
    """Each refusal has its status, flies the model's safe command (hover, within the
    bounds), reports no solve, and leaves the state as it was but for the counters."""
    ctrl = NMPC("mpc-cbf", 2)
    ctrl.set_obstacles([[3.0, -2.0]], [[0.0, 0.0]], [[0.0, 0.0]], [0.3])
    ctrl.step(0.0, X0, level)  # a plan, an active set, a passed input
    ctrl._x[:] = X0
    ctrl._path[:3 * N] = level(np.arange(1, 3 * N + 1) * TS)[:, :2]
    want = {"state": REFUSED_STATE, "reference": REFUSED_REFERENCE,
            "look-ahead": REFUSED_REFERENCE}.get(case, REFUSED_OBSTACLES)
    if case == "state":
        ctrl._x[4] = np.inf
    elif case == "reference":
        ctrl._path[N - 1, 0] = np.nan
    elif case == "look-ahead":  # t + 2N·T, read by the wall detour only
        ctrl._path[2 * N, 1] = np.nan
    elif case == "obstacle":
        ctrl._obstacles[0, 3] = np.nan
    elif case == "radius":
        ctrl._obstacles[0, 9] = -0.1
    else:
        ctrl._in.n_obstacles = ctrl.obstacles_max + 1
    before, counters = state_without_counters(ctrl), ctrl.counters
    assert raw_step(ctrl) == want
    out = ctrl._out
    assert out.status == want and out.solver_status == -2  # QUADCBF_MPC_NOT_SOLVED
    assert list(out.u) == list(ctrl.model.u_safe) == [0.0, 2.943]  # hover, within bounds
    assert math.isnan(out.cost) and list(out.slot_of)[:ctrl.slots] == [-1] * ctrl.slots
    assert state_without_counters(ctrl) == before
    after = ctrl.counters
    assert after["steps"] == counters["steps"] + 1
    assert after["refused"] == counters["refused"] + 1
    assert after["solves"] == counters["solves"]


def test_the_look_ahead_is_read_only_by_the_wall_detour():
    """Without the detour the step reads the horizon's N positions alone: a NaN beyond
    them is not refused; the shell refuses a NaN within them, naming it."""
    ctrl = ablated(NMPC("mpc-dc", 2), detour_margin_m=-1.0)
    ctrl._x[:] = X0
    ctrl._path[:3 * N] = level(np.arange(1, 3 * N + 1) * TS)[:, :2]
    ctrl._path[N:] = np.nan
    assert raw_step(ctrl) == OK
    with pytest.raises(NonFiniteInputError, match=r"reference is not finite in r3\.x, r3\.z$"):
        ctrl.step(0.0, X0, lambda t: np.where(np.isclose(t, 3 * TS)[:, None], np.nan,
                                              level(t)))


def test_parameters_are_checked_one_by_one_and_across_all_at_once():
    ctrl = NMPC("mpc-dc", 2)
    lib, s = ctrl.lib, ctrl.state
    i = {n: k for k, n in enumerate(ctrl.param_names)}
    assert lib.quadcbf_mpc_set_param(s, 99, 1.0) == 1  # unknown
    assert lib.quadcbf_mpc_set_param(s, i["mu"], math.nan) == 2  # not finite
    assert lib.quadcbf_mpc_set_param(s, i["delta"], 2.5) == 3  # beyond its range
    # δ under r_vehicle + the floor margin (0.15 + 0.05 m): its own status, refused at −1
    at = ctrl.ffi.new("int*", 7)
    idx, val = ctrl.ffi.new("int[]", [i["delta"]]), ctrl.ffi.new("double[]", [0.19])
    assert lib.quadcbf_mpc_set_params(s, 1, idx, val, at) == 5 and at[0] == -1
    assert ctrl.params["delta"] == 0.4 and ctrl.counters["params_refused"] == 4
    # one at a time the small vehicle's δ is refused; set together, both are taken
    with pytest.raises(ValueError, match=r"delta \(0.08 m\) must be at least r_vehicle"):
        ctrl.set_params({"delta": 0.08})
    small = 0.08 - MPC["floor_margin_m"]
    ctrl.set_params({"delta": 0.08, "r_vehicle": small})
    assert (ctrl.params["delta"], ctrl.params["r_vehicle"]) == (0.08, small)
    # all or nothing: a good δ with a bad μ changes neither, and names μ
    with pytest.raises(ValueError, match=r"parameter mu must be in \[0.01, 3\], got 5"):
        ctrl.set_params({"delta": 0.5, "mu": 5.0})
    assert ctrl.params["delta"] == 0.08
    assert ctrl.fn.inputs["p"][i["delta"]] == 0.08  # the solver's p is the step's own


def test_the_fallback_chain_previous_plan_then_escape():
    """A solve that cannot be flown: the next input of the last flown plan (shifted),
    for stale_plan_steps steps, then the escape; a flyable solve ends it. The warm start
    is the last flown plan with its active set; after a failed step, no active set."""
    ctrl = NMPC("mpc-dc", 2)
    good = {"status": 0, "cost": 1.0, "active": 3.0}
    solver = Scripted(ctrl, [good, None, None, None, None, good])
    kinds = fly(ctrl, 6)
    assert kinds == [NONE] + [PREVIOUS_PLAN] * STALE + [ESCAPE] * 2 + [NONE]
    first = solver.plan(1)
    assert solver.calls[1]["w_prev"].tolist() == first.tolist()
    assert (solver.calls[1]["active_prev"] == 3.0).all()
    assert not solver.calls[2]["active_prev"].any()
    assert [int(ctrl.outputs["status"][0])] == [0]
    c = ctrl.counters
    assert (c["fallback_previous_plan"], c["fallback_escape"], c["call_failures"],
            c["solves"]) == (STALE, 2, 4, 6)


def test_previous_plan_inputs_are_the_flown_plan_shifted():
    ctrl = NMPC("mpc-dc", 2)
    solver = Scripted(ctrl, [{"status": 0, "cost": 1.0}, None, None])
    us = []
    for k in range(3):
        us.append(ctrl.step(k * TS, X0, level).copy())
    plan = solver.plan(1)
    np.testing.assert_array_equal(us[1], plan[2:4])
    np.testing.assert_array_equal(us[2], plan[4:6])
    np.testing.assert_array_equal(ctrl.plan[:2 * N - 4], plan[4:2 * N])
    np.testing.assert_array_equal(ctrl.plan[2 * N - 4:2 * N], np.tile(plan[2 * N - 2:2 * N], 2))
    assert not ctrl.plan[2 * N:].any()  # slacks 0


@pytest.mark.parametrize("status, last", [(2, LEAST_VIOLATION), (3, ESCAPE)])
def test_after_the_plan_a_slack_only_solve_is_flown_else_the_escape(status, last):
    """Once the plan is used up, a solve that only needed safety slack (infeasible, its
    plan finite) is flown as it is, the least-violation plan; a numerical failure is not.
    The least-violation plan does not renew the previous plan's steps."""
    ctrl = NMPC("mpc-dc", 2)
    bad = {"status": status, "cost": 5.0, "slack": 0.1}
    solver = Scripted(ctrl, [{"status": 0, "cost": 1.0}] + [bad] * (STALE + 2))
    kinds = fly(ctrl, STALE + 3)
    assert kinds == [NONE] + [PREVIOUS_PLAN] * STALE + [last] * 2
    if last == LEAST_VIOLATION:
        np.testing.assert_array_equal(ctrl.outputs["u"], solver.plan(STALE + 3)[:2])
        np.testing.assert_array_equal(ctrl.plan, solver.plan(STALE + 3))
        assert ctrl.rest_at is None
    else:
        assert ctrl.rest_at is not None


@pytest.mark.parametrize("first, second, kept, status", [
    ({"status": 2, "cost": 1.0}, {"status": 0, "cost": 50.0}, 2, 0),  # flyable beats cost
    ({"status": 2, "cost": 10.0}, {"status": 2, "cost": 5.0}, 2, 2),  # lower cost, a class
    ({"status": 2, "cost": 5.0}, {"status": 2, "cost": 10.0}, 1, 2),
    (None, {"status": 1, "cost": 3.0}, 2, 1),  # a failed call has no plan
    ({"status": 3, "cost": 3.0}, None, 1, 3),  # both unusable: the first kept
    ({"status": 2, "cost": 1.0}, {"status": 3, "cost": 0.5}, 1, 2),  # slack beats unusable
])
def test_the_cold_restart_keeps_the_better_solve(first, second, kept, status):
    """With cold_restart, a solve that cannot be flown is solved again from the cold plan
    (the input flown last held over the horizon, slacks 0, no active set); the better
    of the two is kept (flyable, then slack only, then neither; then the lower cost),
    its outputs those of the kept solve bit for bit."""
    ctrl = ablated(NMPC("mpc-cbf", 2), cold_restart=1)
    solver = Scripted(ctrl, [{"status": 0, "cost": 1.0}, first, second])
    fly(ctrl, 1)
    u_last = ctrl.u_prev.copy()
    fly(ctrl, 1)
    assert int(ctrl.outputs["restart"][0]) == kept and int(ctrl.outputs["status"][0]) == status
    cold = solver.calls[2]
    np.testing.assert_array_equal(cold["w_prev"][:2 * N], np.tile(u_last, N))
    assert not cold["w_prev"][2 * N:].any() and not cold["active_prev"].any()
    kept_call = 1 if kept == 1 else 2
    if solver.outcomes[kept_call] is not None:
        np.testing.assert_array_equal(ctrl.fn.outputs["w"], solver.plan(kept_call + 1))
        assert ctrl.outputs["cost"][0] == solver.outcomes[kept_call]["cost"]
    c = ctrl.counters
    assert (c["restarts"], c["restarts_kept"], c["solves"]) == (1, int(kept == 2), 3)


def test_no_restart_for_a_flyable_solve_nor_without_the_switch():
    ctrl = ablated(NMPC("mpc-cbf", 2), cold_restart=1)
    Scripted(ctrl, [{"status": 0, "cost": 1.0}, {"status": 1, "cost": 1.0}])
    fly(ctrl, 2)
    assert ctrl.counters["restarts"] == 0 and ctrl.counters["solves"] == 2
    ctrl = NMPC("mpc-cbf", 2)  # the default: off
    Scripted(ctrl, [{"status": 2, "cost": 1.0}])
    fly(ctrl, 1)
    assert int(ctrl.outputs["restart"][0]) == 0 and ctrl.counters["solves"] == 1


@pytest.mark.parametrize("offset", [(0.3, 0.0), (0.0, 0.45), (-0.2, -0.2), (0.1, -0.05)])
def test_the_escape_rests_on_the_keep_out_it_starts_in(offset):
    """The vehicle inside an obstacle's keep-out δ + r by less than escape_step_m: the
    escape's point of rest is pushed straight out from the centre onto the keep-out's
    edge, and stays there; its command is within the input bounds."""
    ctrl = NMPC("mpc-dc", 2)
    centre, r = np.array([5.0, -2.0]), 0.2
    ctrl.set_obstacles(centre[None], np.zeros((1, 2)), np.zeros((1, 2)), [r])
    Scripted(ctrl, [None] * 3)
    x = X0.copy()
    x[[0, 2]] = centre + offset
    for k in range(3):
        u = ctrl.step(k * TS, x, level)
        assert ctrl.outputs["fallback_kind"][0] == ESCAPE
        assert (ctrl.model.u_low[0] <= u[0] <= ctrl.model.u_high[0]
                and ctrl.model.u_low[1] <= u[1] <= ctrl.model.u_high[1])
        rest = ctrl.rest_at
        assert np.linalg.norm(rest - centre) == pytest.approx(0.4 + r, abs=1e-12)
        away = (rest - centre) / np.linalg.norm(rest - centre)
        np.testing.assert_allclose(away, np.asarray(offset) / np.linalg.norm(offset), atol=1e-12)


def test_the_escape_from_a_centre_goes_up_and_steps_at_most_escape_step_m():
    ctrl = NMPC("mpc-dc", 2, {"delta": 1.5})
    centre = np.array([5.0, -2.0])
    ctrl.set_obstacles(centre[None], np.zeros((1, 2)), np.zeros((1, 2)), [0.3])
    Scripted(ctrl, [None] * 5)
    x = X0.copy()
    x[[0, 2]] = centre
    rests = []
    for k in range(5):
        ctrl.step(k * TS, x, level)
        rests.append(ctrl.rest_at)
    step = MPC["escape_step_m"]
    np.testing.assert_allclose(rests[0], centre + [0.0, -step], atol=1e-12)  # −z: up (NED)
    np.testing.assert_allclose(rests[2], centre + [0.0, -3 * step], atol=1e-12)
    np.testing.assert_allclose(rests[3], centre + [0.0, -1.8], atol=1e-12)  # δ + r: out
    np.testing.assert_allclose(rests[4], rests[3], atol=1e-12)


def test_a_flown_plan_ends_the_escape():
    ctrl = NMPC("mpc-dc", 2)
    Scripted(ctrl, [None, {"status": 0, "cost": 1.0}])
    fly(ctrl, 1)
    assert ctrl.rest_at is not None and ctrl.counters["fallback_escape"] == 1
    fly(ctrl, 1)
    assert ctrl.rest_at is None


def test_rti_and_sqp_hand_the_solver_their_iteration_limit():
    for solver, want in (("rti", 1.0), ("sqp", MPC["sqp_max_iter"])):
        ctrl = NMPC("mpc-dc", 2, solver=solver)
        scripted = Scripted(ctrl, [{"status": 0, "cost": 1.0}])
        fly(ctrl, 1)
        assert scripted.calls[0]["max_iter"] == want


def test_the_reference_solvers_go_through_the_same_chain():
    """IPOPT (generated C in its own library, and from Python) is called by the same C
    step in the generated SQP's place: an obstacle whose keep-out holds the vehicle needs
    slack, and the step falls back on the previous plan."""
    for solver in ("ipopt-c", "ipopt"):
        ctrl = NMPC("mpc-dc", 2, solver=solver)
        assert ctrl.state.call != ctrl.model.call
        ctrl.step(0.0, X0, level)
        assert ctrl.outputs["fallback"][0] == 0
        ctrl.set_obstacles([[0.6, -2.0]], [[0.0, 0.0]], [[0.0, 0.0]], [0.3])
        ctrl.step(TS, X0, level)
        assert int(ctrl.outputs["status"][0]) == 2
        assert int(ctrl.outputs["fallback_kind"][0]) == PREVIOUS_PLAN
        assert ctrl.counters["solves"] == 2 and ctrl.counters["fallback_previous_plan"] == 1


def test_init_refuses_a_model_the_build_cannot_hold():
    ctrl = NMPC("mpc-dc", 2)
    big = ctrl.ffi.new("quadcbf_mpc_model*", ctrl.model[0])
    big.sz_w = ctrl.lib.QUADCBF_MPC_SZ_W_MAX + 1
    assert ctrl.lib.quadcbf_mpc_init(ctrl.ffi.new("quadcbf_mpc_state*"), big, 0) == -1
    assert ctrl.lib.quadcbf_mpc_init(ctrl.ffi.new("quadcbf_mpc_state*"), ctrl.model, 0) == 0


def test_more_obstacles_than_slots_are_counted_and_ranked():
    ctrl = NMPC("mpc-cbf", 2, solver="rti")
    pos = np.array([[9.0, -2.0], [1.0, -1.0], [30.0, 0.0], [2.0, -2.0], [20.0, -2.0]])
    ctrl.set_obstacles(pos, np.zeros_like(pos), np.zeros_like(pos), np.full(5, 0.2))
    ctrl.step(0.0, X0, level)
    assert ctrl.slot_of == [0, 1, 3] and ctrl.counters["ranked"] == 1
    ctrl.set_obstacles(pos[:3], np.zeros((3, 2)), np.zeros((3, 2)), np.full(3, 0.2))
    ctrl.step(TS, X0, level)
    assert ctrl.slot_of == [0, 1, 2] and ctrl.counters["ranked"] == 1
