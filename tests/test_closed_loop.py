"""Closed loop on every shipped scenario: safety, barrier invariance, integrator convergence."""

import itertools
from pathlib import Path

import numpy as np
import pytest

import harness.simulate
from harness import metrics, scenario
from harness.controllers import ClosedFormCBF, NonFiniteInputError, with_vehicle_radius
from harness.simulate import Airframe, SimulationError, _ClosedLoop, replay, simulate

CASES = [(p.stem, c) for p in scenario.shipped()
         for c in (("cbf-eb", "cbf-cb") if scenario.load(p).dim == 2 else ("cbf-eb",))]

# The filter keeps every active barrier's h_i ≥ δ for the acceleration it commands, in
# continuous time. Flown at 1 kHz it loses O(Tc) (measured ≤ 1.4e-3, cluttered-3d; halves
# with Tc, tested below). Where two boundaries overlap, the single-barrier filter of the
# closest (smallest h1 wins) used to chatter between them and let both drift down: 2.2e-2
# on moving-2d with CB. The filter over all active barriers holds the same tolerance there.
SAMPLED_H1_TOL = 5e-3
# Flown through the thrust/attitude cascade, the realised acceleration lags the command
# (attitude time constant k_att_d/k_att_p: 57 ms in 2D, 0.3 s in 3D; the tilt limit
# clips it), so h1 dips below δ. Measured worst: 21 % of δ in 2D, 48 % in 3D.
CASCADE_H1_FLOOR = 0.5  # × δ
# Position change when the plant step is halved, closed loop and open loop (the closed
# form's exact attitude plant, measured ≤ 2.6e-13 m, static-2d EB, and ≤ 2.3e-11 m, moving-2d
# CB; the MPC's RK4 plant open loop ≤ 2.2e-9 m): a hundredfold loss of accuracy fails.
INTEGRATION_TOL_M = 2e-12
OPEN_LOOP_TOL_M = {"cbf": 3e-10, "mpc": 3e-8}


@pytest.fixture(scope="module")
def runs():
    return {(s, c): simulate(scenario.load(s), c) for s, c in CASES}


def point_mass(sc, name: str, dt: float | None = None, overrides=None):
    """Fly the generated controller on an ideal double integrator (acc_safe realised
    exactly, zero-order hold, exact integration) every dt seconds: positions and h1 per
    step, and δ."""
    ctrl = ClosedFormCBF(name, sc.dim, with_vehicle_radius(name, sc.vehicle_radius_m,
                                                           overrides))
    fields = ctrl.fn.fields["x"]
    axes = ("x", "z") if sc.dim == 2 else ("x", "y", "z")
    pi, vi = [fields.index(a) for a in axes], [fields.index(f"v{a}") for a in axes]
    x = sc.initial_state(fields)
    dt = dt or ctrl.period_s
    h1, pos = [], []
    for i in range(int(round(sc.duration_s / dt))):
        ctrl.set_obstacles(*sc.obstacles_at(i * dt), sc.obstacle_radii)
        ctrl.step_ref(x, sc.reference_at(i * dt))
        a = ctrl.outputs["acc_safe"]
        x[pi] += x[vi] * dt + 0.5 * a * dt**2
        x[vi] += a * dt
        h1.append(ctrl.outputs["h1"][0])
        pos.append(x[pi].copy())
    return np.array(pos), np.array(h1), ctrl.params["delta"]


def point_mass_h1(sc, name: str, dt: float | None = None) -> tuple[np.ndarray, float]:
    _, h1, delta = point_mass(sc, name, dt)
    return h1, delta


@pytest.mark.parametrize("scenario_name,controller", CASES)
def test_no_collisions(runs, scenario_name, controller):
    assert metrics.collisions(runs[scenario_name, controller]) == 0


@pytest.mark.parametrize("scenario_name,controller", CASES)
def test_filter_keeps_h1_at_delta_when_command_is_realised(scenario_name, controller):
    h1, delta = point_mass_h1(scenario.load(scenario_name), controller)
    assert h1.min() >= delta - SAMPLED_H1_TOL


def test_sampling_loss_of_h1_shrinks_with_control_period():
    sc = scenario.load("cluttered-3d")
    dips = []
    for dt in (1e-3, 5e-4):
        h1, delta = point_mass_h1(sc, "cbf-eb", dt)
        dips.append(delta - h1.min())
    assert dips[0] > 0 and dips[1] < 0.6 * dips[0]


@pytest.mark.parametrize("scenario_name,controller", CASES)
def test_cascade_keeps_h1_above_floor(runs, scenario_name, controller):
    res = runs[scenario_name, controller]
    delta = res.params["delta"]
    assert res.info["h1"].min() >= CASCADE_H1_FLOOR * delta
    assert res.info["active"].any(), "the scenario never engages the filter"


@pytest.mark.parametrize("scenario_name,controller", CASES)
def test_halving_plant_step_leaves_trajectory_unchanged(runs, scenario_name, controller):
    fine = simulate(scenario.load(scenario_name), controller, refine=2)
    change = np.abs(fine.position - runs[scenario_name, controller].position).max()
    assert change < INTEGRATION_TOL_M


@pytest.mark.parametrize("scenario_name,controller", CASES + [("static-2d", "mpc-dc")])
def test_plant_integration_has_converged_open_loop(scenario_name, controller):
    """The recorded commands flown again: identically at the same step, and within
    OPEN_LOOP_TOL_M with half the step."""
    res = simulate(scenario.load(scenario_name), controller)
    np.testing.assert_array_equal(replay(res, 1), res.position)
    tol = OPEN_LOOP_TOL_M[controller.split("-")[0]]
    assert np.abs(replay(res, 2) - res.position).max() < tol


def test_tracks_reference_without_obstacles():
    sc = scenario.load("static-2d").model_copy(update={"obstacles": []})
    res = simulate(sc, "cbf-eb")
    assert metrics.tracking_error(res)[len(res.t) // 2:].max() < 0.05


# Campaign seed 0's static-2d-s0-0017: the line holds its end from 24 s on, 1.97 m from an
# obstacle of radius 0.35 m, inside the closed form's rest keep-out (CB: 2.73 m about the
# centre).
HELD = Path(__file__).parent / "data" / "held-static-2d-s0-0017.toml"


def constant(ref: np.ndarray):
    """reference_at of a reference that stays `ref`: at a time, or at an array of them."""
    return lambda t: np.tile(ref, (np.size(t), 1)) if np.ndim(t) else ref


def ablate(monkeypatch, field: str) -> None:
    """Every closed form built from now on has its model's `field` (hold_margin_m or
    detour_margin_m) < 0: a held reference flown as given, or no wall detour, as
    codegen.params.ClosedFormCBF(hold_outside=False, wall_detour=False) generates it."""
    init = ClosedFormCBF.__init__

    def ablated(self, *args, **kwargs):
        init(self, *args, **kwargs)
        self._ablated = self.ffi.new("quadcbf_cbf_model*", self.model[0])
        setattr(self._ablated, field, -1.0)
        self.state.model = self._ablated

    monkeypatch.setattr(ClosedFormCBF, "__init__", ablated)


def test_a_held_end_inside_the_keep_out_is_flown_to_the_nearest_point_outside(monkeypatch):
    """The vehicle rests hold_margin_m beyond the nearest point its keep-out allows
    (campaign.end_allowed_m, 0.77 m from the end); left at the end, the filter holds it on
    the boundary where eq. 5's pull (k_p = 12 k_zp) has no tangential part, 1.43 m away."""
    from harness.campaign import end_allowed_m
    sc = scenario.load(HELD)
    end, allowed = sc.reference_at(sc.duration_s)[:2], end_allowed_m(sc, "cbf-cb")
    res = simulate(sc, "cbf-cb")
    assert metrics.collisions(res) == 0
    rest = np.linalg.norm(res.position[-1] - end)
    assert abs(rest - (allowed + ClosedFormCBF("cbf-cb", 2).model.hold_margin_m)) < 5e-3
    ablate(monkeypatch, "hold_margin_m")
    assert np.linalg.norm(simulate(sc, "cbf-cb").position[-1] - end) > allowed + 0.5


# Campaign seed 0's cluttered-2d-s0-0001: pairs of obstacles across the path at x ≈ 5, 13
# and 19.5 m whose closed-form keep-outs overlap, walls.
WALLED = Path(__file__).parent / "data" / "walled-cluttered-2d-s0-0001.toml"


@pytest.mark.parametrize("controller", ["cbf-eb", "cbf-cb"])
def test_a_wall_of_keep_outs_is_passed_by_the_detour(monkeypatch, controller):
    """The wall detour takes the reference round the groups of overlapping keep-outs, and
    the vehicle follows it to the end, clear of every obstacle; flown as given, EB's eq. 5
    pulls the vehicle into the notch of the last pair, 19.2 and 19.9 m, where it rests."""
    sc = scenario.load(WALLED)
    res = simulate(sc, controller)
    assert metrics.collisions(res) == 0
    assert metrics.tracking_error(res)[-1] < 0.05
    if controller == "cbf-eb":
        ablate(monkeypatch, "detour_margin_m")
        stays = simulate(sc, controller)
        assert metrics.tracking_error(stays)[-1] > 5.0 and stays.position[-1, 0] < 18.0


def test_a_held_point_is_moved_once_on_the_vehicles_side_and_only_for_static_obstacles():
    ctrl = ClosedFormCBF("cbf-eb", 2, {"r_vehicle": 0.15})
    end = np.array([6.0, -2.0, 0, 0, 0, 0])  # held 1 m in front of the obstacle
    above, below = (np.array([6.5, 0, z, 0, 0, 0]) for z in (-4.0, -0.5))  # NED: up is −z

    def held(x, velocity=0.0, ref=end, fresh=False):
        """The reference the step flies at its second step at rest at `ref` (fresh: a new
        hold) from state x, the obstacle at (7, −2) moving at `velocity` along x."""
        ctrl.set_obstacles([[7.0, -2.0]], [[velocity, 0.0]], [[0.0, 0.0]], [0.3])
        if fresh:
            ctrl.step_ref(x, ref)  # the step before: the reference is where it was then
        ctrl.step(0.0, x, constant(ref))
        return ctrl.ref_flown.copy(), ctrl.ref_kind

    moved, kind = held(above, fresh=True)
    assert kind == "held_moved"
    # On the rest boundary grown by the margin (semi-axes a√δ + r + r_vehicle + margin,
    # 2.71 m along x, 1.81 m along z), on the vehicle's side, nearer than straight ahead.
    axes = (np.array([5.0, 3.0]) * ctrl.params["delta"] ** 0.5 + 0.45
            + ctrl.model.hold_margin_m)
    assert abs((((moved[:2] - [7.0, -2.0]) / axes) ** 2).sum() - 1.0) < 1e-9
    assert np.linalg.norm(moved[:2] - end[:2]) < axes[0] - 1.0 - 0.1
    assert moved[1] < end[1]  # above, as the vehicle is
    np.testing.assert_array_equal(moved[2:], end[2:])
    # Decided once: a vehicle that has since moved below does not move it ...
    np.testing.assert_array_equal(held(below)[0], moved)
    # ... a fresh hold decides from where the vehicle is: the mirror image, below.
    mirror = held(below, fresh=True)[0]
    assert mirror[1] > end[1] and abs(mirror[0] - moved[0]) < 0.02
    # A wider keep-out (δ set in flight) is decided again, farther out.
    ctrl.set_params({"delta": 0.3})
    wider = held(below)[0]
    assert np.linalg.norm(wider[:2] - end[:2]) > np.linalg.norm(mirror[:2] - end[:2]) + 0.1
    ctrl.set_params({"delta": 0.2})
    flown, kind = held(above, velocity=1e-3, fresh=True)
    assert kind == "held" and (flown == end).all()
    outside = end + [-3.0, 0, 0, 0, 0, 0]
    flown, kind = held(above, ref=outside, fresh=True)
    assert kind == "held" and (flown == outside).all()


def test_step_moves_a_reference_only_from_its_second_step_at_rest():
    """A reference at rest for one step (a quintic waypoint) is flown as given; held, from
    the second step on, it is moved."""
    ctrl = ClosedFormCBF("cbf-eb", 2, {"r_vehicle": 0.15})
    ctrl.set_obstacles(np.array([[7.0, -2.0]]), np.zeros((1, 2)), np.zeros((1, 2)), [0.3])
    x = np.array([6.5, 0, -4.0, 0, 0, 0])
    end = np.array([6.0, -2.0, 0, 0, 0, 0])
    for t, ref, flown_as_given in ((0.0, end + [-5e-4, 0, 0.5, 0, 0, 0], True),
                                   (0.001, end, True), (0.002, end, False)):
        ctrl.step(t, x, constant(ref))
        assert (ctrl.fn.inputs["ref"] == ref).all() == flown_as_given, t


# The fast paths against the step path: the generated closed loop (closed form, static and
# moving obstacles, 2D and 3D, a held reference moved out of a keep-out) and the plant over
# a whole control period (MPC).
FAST_CASES = [("static-2d", "cbf-eb"), ("moving-2d", "cbf-cb"), ("cluttered-3d", "cbf-eb"),
              (HELD.stem, "cbf-cb"), (WALLED.stem, "cbf-eb"), ("static-2d", "mpc-dc")]


@pytest.mark.parametrize("scenario_name,controller", FAST_CASES)
def test_fast_path_equals_step_path_bit_for_bit(runs, scenario_name, controller):
    data = {HELD.stem: HELD, WALLED.stem: WALLED}
    sc = scenario.load(data.get(scenario_name, scenario_name))
    fast = runs.get((scenario_name, controller)) or simulate(sc, controller)
    step = simulate(sc, controller, fast=False)
    if controller.startswith("cbf"):
        assert _ClosedLoop.applies(Airframe(controller, sc.dim), sc)
    for what in ("t", "state", "ref", "obstacles", "control_index", "u"):
        np.testing.assert_array_equal(getattr(fast, what), getattr(step, what), err_msg=what)
    assert fast.info.keys() == step.info.keys()
    assert fast.plant_inputs.keys() == step.plant_inputs.keys()
    for k in step.info:
        np.testing.assert_array_equal(fast.info[k], step.info[k], err_msg=k)
    for k in step.plant_inputs:
        np.testing.assert_array_equal(fast.plant_inputs[k], step.plant_inputs[k], err_msg=k)


def test_divergence_is_reported_alike_on_both_paths(monkeypatch):
    """Without the tilt limit and the speed cap, a reference running away at 1e5 m/s
    drives the state past the divergence bound; both paths stop at the same period, with
    one message. The bound is lowered to 1 km: within the airframe's thrust no flight of
    a test's length reaches 1e6."""
    monkeypatch.setattr(harness.simulate, "DIVERGED", 1e3)
    sc = scenario.load("static-2d")
    ref = sc.reference.model_copy(update={"velocity_m_s": [1e5, 0.0]})
    sc = sc.model_copy(update={"reference": ref, "obstacles": []})
    messages = []
    for fast in (True, False):
        with pytest.raises(SimulationError, match=r"^static-2d/cbf-eb: diverged at t = "
                           r"\d+\.\d{3} s \(plant state non-finite or beyond 1000\)$") as err:
            simulate(sc, "cbf-eb", overrides={"tilt_max": 2.0, "v_max": 1e9}, fast=fast)
        messages.append(str(err.value))
    assert messages[0] == messages[1]


def test_non_finite_reference_is_refused_alike_on_both_paths():
    """Finite numbers whose acceleration overflows (amplitude · rate² = inf, times
    sin 0 = NaN): both paths refuse the reference, naming the same fields."""
    sc = scenario.load("static-2d")
    ref = sc.reference.model_copy(update={"amplitude_m": [1e300, 0.0],
                                          "angular_rate_rad_s": [1e10, 0.0]})
    sc = sc.model_copy(update={"reference": ref, "obstacles": []})
    messages = []
    for fast in (True, False):
        with (pytest.raises(NonFiniteInputError, match="reference is not finite in ") as err,
              np.errstate(over="ignore", invalid="ignore")):
            simulate(sc, "cbf-eb", fast=fast)
        messages.append(str(err.value))
    assert messages[0] == messages[1]


@pytest.mark.parametrize("profile", ["line", "quintic", "linear"])
def test_reference_at_many_times_equals_one_at_a_time(profile):
    """The fast path evaluates the reference and the obstacles at every period at once:
    the same floats as the step path's one call per period, across segment ends and the
    hold at the last point."""
    sc = scenario.load("moving-2d")
    if profile != "line":
        sc = sc.model_copy(update={"reference": scenario.WaypointReference(
            kind="waypoints", points_m=[[0.0, -2.0], [3.0, -2.5], [6.0, -1.0]],
            segment_duration_s=[4.0, 7.5], profile=profile)})
    t = np.arange(int(sc.duration_s * 1000) + 1) * 1000 * 1e-6
    np.testing.assert_array_equal(sc.reference_at(t), [sc.reference_at(s) for s in t])
    np.testing.assert_array_equal(sc.obstacles_at(t)[0], [sc.obstacles_at(s)[0] for s in t])


def head_on(dim: int) -> scenario.Scenario:
    """A level line at 0.75 m/s through a static obstacle exactly on it: the nominal command
    points straight at the obstacle, eq. 13's dead-lock."""
    start = [0.0, -2.0] if dim == 2 else [0.0, 0.0, -2.0]
    obstacle = [6.0, -2.0] if dim == 2 else [6.0, 0.0, -2.0]
    return scenario.Scenario.model_validate({
        "name": f"head-on-{dim}d", "dim": dim, "duration_s": 24.0,
        "vehicle_radius_m": 0.15 if dim == 2 else 0.1, "initial": {"position_m": start},
        "reference": {"kind": "line", "start_m": start,
                      "velocity_m_s": [0.75] + [0.0] * (dim - 1)},
        "obstacles": [{"position_m": obstacle, "radius_m": 0.3}]})


@pytest.mark.parametrize("dim", [2, 3])
def test_head_on_static_obstacle_dead_locks_eq_13_and_the_escape_passes_it(dim):
    """On an ideal double integrator the nominal command points exactly at the obstacle:
    eq. 13 alone stops the vehicle in front of it for good; the escape takes it round on
    the fixed side (over in 2D, to the right, east, in 3D) to the reference's end."""
    sc = head_on(dim)
    end = sc.reference_at(sc.duration_s)[:dim]
    pos, _, _ = point_mass(sc, "cbf-eb", overrides={"k_escape": 0.0})
    assert pos[-1, 0] < 6.0 and np.linalg.norm(pos[-1] - end) > 10
    pos, _, _ = point_mass(sc, "cbf-eb")
    assert np.linalg.norm(pos[-1] - end) < 0.05
    lateral = pos[np.argmin(np.abs(pos[:, 0] - 6.0)), -1 if dim == 2 else 1]
    assert (lateral < -2.3) if dim == 2 else (lateral > 0.3)  # NED: up is −z


@pytest.mark.parametrize("dim", [2, 3])
def test_head_on_static_obstacle_is_passed_in_the_cascade(dim):
    """Through the attitude cascade (gravity, lag) the same flight reaches the end clear
    of the obstacle, which the paper's point-obstacle barrier does not in 3D."""
    res = simulate(head_on(dim), "cbf-eb")
    assert metrics.collisions(res) == 0
    assert metrics.tracking_error(res)[-1] < 0.05


def test_start_inside_the_boundary_is_pushed_out(monkeypatch):
    """Hovering with an obstacle inside the boundary at t = 0 (h1 ≈ 0.3 δ): the cascade
    flies the recovery term out, h1 rising towards δ, clear of the obstacle."""
    sc = scenario.Scenario.model_validate({
        "name": "inside", "dim": 2, "duration_s": 10.0, "vehicle_radius_m": 0.15,
        "initial": {"position_m": [0.0, -2.0]},
        "reference": {"kind": "line", "start_m": [0.0, -2.0], "velocity_m_s": [0.0, 0.0]},
        "obstacles": [{"position_m": [1.5, -2.0], "radius_m": 0.3}]})
    res = simulate(sc, "cbf-eb")
    h1, delta = res.info["h1"], res.params["delta"]
    assert h1[0] < 0.5 * delta
    assert metrics.collisions(res) == 0
    assert delta - h1[-1] < 0.5 * (delta - h1[0])
    # Without the recovery (and the held reference, which would fly the vehicle out of the
    # keep-out itself) it stays in.
    ablate(monkeypatch, "hold_margin_m")
    stays = simulate(sc, "cbf-eb", overrides={"kappa": 0.0, "k_escape": 0.0})
    assert stays.info["h1"][-1] < h1[0] + 0.1 * (delta - h1[0])


def ring(dim: int, count: int, gap_m: float, offset_rad: float, radius_m: float,
         plane: str = "xz") -> scenario.Scenario:
    """A vehicle hovering (its reference held where it starts) at the centre of a ring of
    `count` static obstacles of radius radius_m, each gap_m clear of it surface to
    surface, the first offset_rad from +x, in the x–z plane (3D: or the x–y plane)."""
    vehicle_r = 0.15 if dim == 2 else 0.1
    start = np.array([0.0, -2.0] if dim == 2 else [0.0, 0.0, -2.0])
    axes = [0, dim - 1] if plane == "xz" else [0, 1]
    centres = []
    for k in range(count):
        angle = offset_rad + 2 * np.pi * k / count
        c = start.copy()
        c[axes] += (radius_m + vehicle_r + gap_m) * np.array([np.cos(angle), np.sin(angle)])
        centres.append({"position_m": c.tolist(), "radius_m": radius_m})
    return scenario.Scenario.model_validate({
        "name": f"ring-{count}", "dim": dim, "duration_s": 6.0, "vehicle_radius_m": vehicle_r,
        "initial": {"position_m": start.tolist()},
        "reference": {"kind": "line", "start_m": start.tolist(), "velocity_m_s": [0.0] * dim},
        "obstacles": centres})


@pytest.mark.parametrize("controller,dim,plane", [("cbf-eb", 2, "xz"), ("cbf-cb", 2, "xz"),
                                                  ("cbf-eb", 3, "xy"), ("cbf-eb", 3, "xz")])
def test_a_start_among_obstacles_is_flown_out_within_the_airframe(controller, dim, plane):
    """A hovering vehicle in a ring of 2–4 obstacles, at contact (1 mm) or 5 cm–1 m clear
    of each, of two radii, at two offsets, its held reference inside their keep-outs:
    every command stays within the airframe (thrust ≤ the baked thrust_max_n, each torque
    within ±torque_max_n_m) and the flight within a few metres of its start. The rows of
    two keep-outs that both push the vehicle out are met only far out along their
    bisector: before the airframe's limits in the filter, two obstacles 1 mm clear
    commanded 7.2e5 N at the second step (hover: 2.9 N), and the vehicle was 4.7 km away
    after 2 s. From a start outside the hard floor no obstacle is touched wherever at most
    dim + 1 of them are about the vehicle (with more, the barriers beyond the dim kept are
    dropped)."""
    ctrl = ClosedFormCBF(controller, dim)
    thrust_max, torque_max = (ctrl.fn.meta["baked"][k] for k in ("thrust_max_n",
                                                                 "torque_max_n_m"))
    torques = slice(0, 1) if dim == 2 else slice(1, 4)
    margin = ctrl.params["floor_margin"]
    for count, gap, offset, radius in itertools.product((2, 3, 4), (1e-3, 0.05, 0.3, 1.0),
                                                        (0.0, 0.3), (0.15, 0.35)):
        sc = ring(dim, count, gap, offset, radius, plane)
        res = simulate(sc, controller)  # raises if it diverged
        case = f"{count} obstacles of {radius} m, {gap} m clear, offset {offset}"
        assert res.info["setpoint"][:, 0].max() <= thrust_max, case
        assert np.abs(res.u[:, torques]).max() <= torque_max, case
        assert np.linalg.norm(res.position - res.position[0], axis=1).max() < 6.0, case
        if gap >= margin and count <= dim + 1:
            assert metrics.collisions(res) == 0, case
