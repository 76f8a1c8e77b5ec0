"""The projection filter's defining property (eq. 18), on the generated C."""

import itertools

import numpy as np
import pytest

from codegen.cbf import barrier_function
from codegen.layout import boundary_axis_fields
from harness.controllers import ClosedFormCBF
from harness.generated import load_manifest


AXES = {2: ("x", "z"), 3: ("x", "y", "z")}


def own_axes(params, dim, radius):
    """Semi-axes of an obstacle's M_i: the rest boundary h1 = δ inflated by s (r + r_v)."""
    axes = np.array([params[a] for a in boundary_axis_fields(dim)])
    rho = params["radius_scale"] * (radius + params["r_vehicle"])
    return axes + rho / np.sqrt(params["delta"])


def floor_h1(params, d, d_dot, radius):
    """h1 (eq. 11) of an obstacle's hard floor: M = (δ/R²) I, R = both radii + the margin."""
    R = radius + params["r_vehicle"] + params["floor_margin"]
    return params["delta"] * (d @ d + params["mu"] * d @ d_dot) / R**2


def specific_force_limit(ctrl):
    """The airframe's largest specific force [m/s²], baked into the controller."""
    return ctrl.fn.meta["baked"]["thrust_max_n"] / load_manifest()["parameters"]["vehicle"][
        "mass_kg"]


def specific_force(acc):
    """‖(horizontal, g − a_z)‖ of an acceleration (NED)."""
    return np.linalg.norm(np.append(acc[:-1], 9.81 - acc[-1]))


def safety_case(ctrl, dim, rng, speed=2.0):
    """A random state beside one obstacle, up to 1.5× its boundary's rest semi-axes away."""
    x_fields = ctrl.fn.fields["x"]
    pos_i = [x_fields.index(a) for a in AXES[dim]]
    vel_i = [x_fields.index(f"v{a}") for a in AXES[dim]]
    x = np.zeros(len(x_fields))
    x[pos_i], x[vel_i] = rng.uniform(-1, 1, dim), rng.uniform(-speed, speed, dim)
    ref = rng.uniform(-2, 2, 3 * dim)
    radius = rng.uniform(0, 0.4, 1)
    rest = own_axes(ctrl.params, dim, radius[0]) * np.sqrt(ctrl.params["delta"])
    o = x[pos_i] - rng.uniform(-1.5, 1.5, (1, dim)) * rest
    ov, oa = rng.uniform(-1, 1, (1, dim)), rng.uniform(-1, 1, (1, dim))
    ctrl.set_obstacles(o, ov, oa, radius)
    ctrl.step_ref(x, ref)
    return x[pos_i] - o[0], x[vel_i] - ov[0], oa[0], radius[0]


@pytest.mark.parametrize("name,dim", [("cbf-eb", 2), ("cbf-cb", 2), ("cbf-eb", 3)])
@pytest.mark.parametrize("terms", [{}, {"kappa": 0.0, "k_escape": 0.0}])
def test_filtered_command_makes_h1_dot_equal_mu_vMv(name, dim, terms):
    """Wherever the filter is active (h1 < δ and the nominal breaks the row), ḣ1 with the
    filtered input is μ ḋᵀMḋ (eq. 18) plus the recovery's μ κ (δ − h1) ‖M d‖; the
    tangential escape adds nothing to ḣ1. Each
    obstacle has its own radius, so its own M_i. With both terms off, the tangent part of
    the command is the nominal's (eq. 13). Where the hard floor is active, or the command
    needs more thrust than the airframe has, those come first (tested below)."""
    ctrl = ClosedFormCBF(name, dim, terms)
    barrier = barrier_function(dim, "h1")
    mu, delta, kappa = (ctrl.params[k] for k in ("mu", "delta", "kappa"))
    f_max = specific_force_limit(ctrl)
    rng = np.random.default_rng(18)
    checked = recovering = 0
    for _ in range(6000):
        d, d_dot, oa, radius = safety_case(ctrl, dim, rng)
        if (ctrl.outputs["active"][0] < 0.5 or floor_h1(ctrl.params, d, d_dot, radius) < delta
                or specific_force(ctrl.outputs["acc_safe"]) >= f_max * (1 - 1e-12)):
            continue
        axes = own_axes(ctrl.params, dim, radius)
        M = np.diag(1 / axes**2)
        d_ddot = ctrl.outputs["acc_safe"] - oa
        h1, h1_dot = (float(v) for v in barrier(d, d_dot, d_ddot, axes, mu))
        assert h1 == pytest.approx(ctrl.outputs["h1"][0], rel=1e-12)
        push = mu * kappa * max(delta - h1, 0.0) * np.linalg.norm(M @ d)
        expected = mu * d_dot @ M @ d_dot + push
        assert h1_dot == pytest.approx(expected, rel=1e-9, abs=1e-12)
        recovering += push > 1e-6 * abs(expected)
        Md = M @ d
        pi_perp = np.eye(dim) - np.outer(Md, Md) / (Md @ Md)
        d_ddot_nominal = ctrl.outputs["acc_nominal"] - oa
        blocked = max(-Md @ d_ddot_nominal / np.linalg.norm(Md), 0.0)
        escape = pi_perp @ (d_ddot - d_ddot_nominal)
        k_escape = ctrl.params["k_escape"]
        scale = np.abs(d_ddot_nominal).max()
        along = np.linalg.norm(pi_perp @ d_ddot_nominal)  # what eq. 13 keeps
        np.testing.assert_allclose(np.linalg.norm(escape), max(k_escape * blocked - along, 0),
                                   rtol=1e-9, atol=1e-9 * scale)
        # it goes the command's own way round where that is more than the fixed side's bias
        if along > ctrl.params["escape_bias"] * blocked:
            assert escape @ (pi_perp @ d_ddot_nominal) >= -1e-9 * scale**2
        checked += 1
    assert checked > 200, "too few samples fell in D⊥ to test eq. 18"
    assert (recovering > checked // 2) == (kappa > 0), "the recovery term was not exercised"


def distance_to_ellipsoid(q, A):
    """Euclidean distance from points q (rows, outside) to the ellipsoid with semi-axes A:
    the foot point is A² q / (A² + t) with t ≥ 0 the root of Σ (A q / (A² + t))² = 1,
    found by bisection (the sum falls monotonically in t)."""
    lo, hi = np.zeros(len(q)), np.full(len(q), np.abs(q).max() * A.max())
    for _ in range(200):
        t = 0.5 * (lo + hi)
        outside = ((A * q / (A**2 + t[:, None])) ** 2).sum(axis=1) > 1
        lo, hi = np.where(outside, t, lo), np.where(outside, hi, t)
    foot = A**2 * q / (A**2 + lo[:, None])
    return np.linalg.norm(q - foot, axis=1)


def test_inflated_boundary_against_the_neighbourhood_of_the_paper_ellipse():
    """Semi-axes A + ρ (A = a√δ, …) versus the paper's ellipse E grown by ρ (the points
    within ρ of E). Along the axes the two boundaries meet; elsewhere the inflated ellipse
    lies inside the grown one: it does NOT contain the whole ρ-neighbourhood of E, only the
    ball of radius ρ + min A about the centre, which is what keeps surfaces apart. Checked on
    the 3D boundary (1, 2, 3)·√0.15 with ρ = 0.5 m."""
    A, rho = np.array([1.0, 2.0, 3.0]) * np.sqrt(0.15), 0.5
    u = np.random.default_rng(10).normal(size=(20000, 3))
    inflated = u / np.linalg.norm(u / (A + rho), axis=1, keepdims=True)  # on the boundary
    gap = distance_to_ellipsoid(inflated, A)
    assert gap.max() <= rho + 1e-9
    assert gap.min() < rho - 0.02  # measured 0.46 m: up to 0.04 m less than ρ off the axes
    assert np.linalg.norm(inflated, axis=1).min() >= rho + A.min() - 1e-12
    np.testing.assert_allclose(distance_to_ellipsoid(np.diag(A + rho), A), rho, rtol=1e-12)


@pytest.mark.parametrize("name,dim", [("cbf-eb", 2), ("cbf-cb", 2), ("cbf-eb", 3)])
def test_boundary_keeps_surfaces_apart_at_rest(name, dim):
    """At rest (ḋ = 0), h1 ≥ δ implies a surface gap of at least min(a, c)·√δ between vehicle
    and obstacle, whatever the radii. The paper's point-obstacle boundary (radius_scale 0)
    lets the surfaces overlap while h1 ≥ δ."""
    rng = np.random.default_rng(3)
    for scale, overlaps in ((1.0, False), (0.0, True)):
        ctrl = ClosedFormCBF(name, dim, {"radius_scale": scale})
        axes = np.array([ctrl.params[a] for a in boundary_axis_fields(dim)])
        least = axes.min() * np.sqrt(ctrl.params["delta"])
        x = np.zeros(len(ctrl.fn.fields["x"]))
        pos_i = [ctrl.fn.fields["x"].index(a) for a in AXES[dim]]
        outside_overlapping, gaps = 0, []
        for _ in range(3000):
            radius = rng.uniform(0.15, 3 * least)
            u = rng.normal(size=dim)
            gap = rng.uniform(-0.3, 3 * least)
            o = x[pos_i] - u / np.linalg.norm(u) * (radius + ctrl.params["r_vehicle"] + gap)
            ctrl.set_obstacles(o[None], np.zeros((1, dim)), np.zeros((1, dim)), [radius])
            ctrl.step_ref(x, np.zeros(3 * dim))
            if ctrl.outputs["h1"][0] >= ctrl.params["delta"]:
                gaps.append(gap)
                outside_overlapping += gap < 0
        assert len(gaps) > 100
        if overlaps:
            assert outside_overlapping > 0
        else:
            assert min(gaps) >= least - 1e-9


def test_filter_is_off_without_active_obstacles():
    ctrl = ClosedFormCBF("cbf-eb", 2)
    ctrl.set_obstacles(np.zeros((0, 2)), np.zeros((0, 2)), np.zeros((0, 2)), np.zeros(0))
    ctrl.step_ref(np.zeros(6), np.array([1.0, -2, 0, 0, 0, 0]))
    assert ctrl.outputs["active"][0] == 0
    assert ctrl.outputs["closest"][0] == -1
    np.testing.assert_array_equal(ctrl.outputs["acc_safe"], ctrl.outputs["acc_nominal"])


def test_filter_acts_on_closest_obstacle():
    """With several obstacles, the one with the smallest h1 is filtered."""
    ctrl = ClosedFormCBF("cbf-eb", 2)
    far, near = [5.0, 0.0], [0.8, 0.1]
    ctrl.set_obstacles(np.array([far, near]), np.zeros((2, 2)), np.zeros((2, 2)), np.zeros(2))
    ctrl.step_ref(np.zeros(6), np.zeros(6))
    assert ctrl.outputs["closest"][0] == 1
    assert ctrl.outputs["active"][0] == 1


def test_more_obstacles_than_slots_keep_the_nearest():
    """Ten static obstacles along a line, eight slots: the two farthest are left out."""
    ctrl = ClosedFormCBF("cbf-eb", 2)
    x = np.zeros(len(ctrl.fn.fields["x"]))
    pos = np.column_stack([np.arange(10.0, 0.0, -1.0) + 2.0, np.zeros(10)])
    zero = np.zeros_like(pos)
    ctrl.set_obstacles(pos, zero, zero, np.full(10, 0.2))
    ctrl.step_ref(x, np.zeros(len(ctrl.fn.fields["ref"])))
    slots = ctrl.fn.inputs["obs"].reshape(ctrl.slots, -1)
    np.testing.assert_array_equal(slots[:, 0], pos[2:, 0])
    assert np.isfinite(ctrl.outputs["u"]).all()


@pytest.mark.parametrize("name,dim", [("cbf-eb", 2), ("cbf-eb", 3)])
def test_vehicle_started_inside_the_boundary_is_pushed_out(name, dim):
    """At rest inside the boundary, the nominal command pointing straight at the obstacle:
    eq. 13 alone leaves the vehicle there (ḣ1 = μ ḋᵀMḋ = 0); the recovery term drives h1 back
    towards δ, at the rate μ κ ‖M d‖ (about 0.1/s on the 2D boundary, 0.3/s in 3D). Ideal
    double integrator, acc_safe realised exactly at the control period, 10 s."""
    def fly(terms):
        ctrl = ClosedFormCBF(name, dim, terms)
        fields = ctrl.fn.fields["x"]
        pi = [fields.index(a) for a in AXES[dim]]
        vi = [fields.index(f"v{a}") for a in AXES[dim]]
        x = np.zeros(len(fields))
        rest = own_axes(ctrl.params, dim, 0.3)[0] * np.sqrt(ctrl.params["delta"])
        obstacle = np.zeros((1, dim))
        obstacle[0, 0] = 0.7 * rest  # straight ahead along x, h1 = 0.49 δ
        ref = np.concatenate([obstacle[0], np.zeros(2 * dim)])
        zero, dt = np.zeros((1, dim)), ctrl.period_s
        h1 = []
        for _ in range(10000):
            ctrl.set_obstacles(obstacle, zero, zero, [0.3])
            ctrl.step_ref(x, ref)
            a = ctrl.outputs["acc_safe"]
            x[pi] += x[vi] * dt + 0.5 * a * dt**2
            x[vi] += a * dt
            h1.append(ctrl.outputs["h1"][0])
        return np.array(h1), ctrl.params["delta"]

    h1, delta = fly({"k_escape": 0.0})
    assert h1[0] == pytest.approx(0.49 * delta)
    assert (np.diff(h1) > 0).all() and delta - h1[-1] < 0.5 * (delta - h1[0])
    h1, _ = fly({"kappa": 0.0, "k_escape": 0.0})
    np.testing.assert_allclose(h1, 0.49 * delta, rtol=1e-9)  # eq. 13 alone: trapped


def barrier_rows(ctrl, dim, d, d_dot, oa, radii):
    """The row nᵢᵀ(P̈ − Öᵢ) ≥ βᵢ on the vehicle's acceleration of each active barrier the
    filter keeps (the `relevant` of least h1), as (N, b): N P̈ ≥ b (eq. 18 + recovery, per
    barrier); and how many active barriers it leaves out."""
    mu, delta, kappa = (ctrl.params[k] for k in ("mu", "delta", "kappa"))
    rows = []
    for di, vi, ai, r in zip(d, d_dot, oa, radii):
        M = np.diag(1 / own_axes(ctrl.params, dim, r) ** 2)
        h1 = di @ M @ di + mu * di @ M @ vi
        if h1 < delta:
            n = M @ di / np.linalg.norm(M @ di)
            rows.append((h1, n, -(2 / mu) * n @ vi + kappa * max(delta - h1, 0) + n @ ai))
    rows.sort(key=lambda r: r[0])
    kept = rows[:ctrl.fn.meta["baked"]["relevant"]]
    return (np.array([r[1] for r in kept]), np.array([r[2] for r in kept]),
            len(rows) - len(kept))


def nonnegative_combination(rows, g, tol) -> bool:
    """Whether g = Σ λᵢ rowsᵢ with every λᵢ ≥ 0 (tried on each set of ≤ dim rows: a
    nonnegative combination, if one exists, exists on linearly independent rows)."""
    if np.linalg.norm(g) <= tol:
        return True
    for k in range(1, min(len(rows), len(g)) + 1):
        for subset in itertools.combinations(range(len(rows)), k):
            lam = np.linalg.lstsq(rows[list(subset)].T, g, rcond=None)[0]
            if (lam >= -tol).all() and np.linalg.norm(rows[list(subset)].T @ lam - g) <= tol:
                return True
    return False


def least_change(a0, rows, b, tol):
    """The QP min ‖a − a0‖² s.t. rows a ≥ b by enumeration (an independent numpy one): the
    nearest to a0 of the solutions of every set of ≤ dim rows as equalities that meet all
    rows; None if none does."""
    best = a0 if (rows @ a0 - b).min() >= -tol else None
    for k in range(1, min(len(b), len(a0)) + 1):
        for subset in itertools.combinations(range(len(b)), k):
            n = rows[list(subset)]
            a = a0 + n.T @ np.linalg.lstsq(n @ n.T, b[list(subset)] - n @ a0, rcond=None)[0]
            if (rows @ a - b).min() >= -tol and (
                    best is None or np.linalg.norm(a - a0) < np.linalg.norm(best - a0)):
                best = a
    return best


@pytest.mark.parametrize("name,dim", [("cbf-eb", 2), ("cbf-cb", 2), ("cbf-eb", 3)])
@pytest.mark.parametrize("moving", [False, True])
def test_several_active_barriers_keep_their_rows_at_least_change(name, dim, moving):
    """Two to five obstacles with overlapping boundaries: the command keeps ḣᵢ ≥ μ ḋᵢᵀMᵢḋᵢ
    + the recovery for every active barrier, not only the closest (for the dim of least h1
    where more are active, and `dropped` counts the others), and it is the least
    change of the single-barrier command a0 (eq. 13 against the closest) that does:
    a − a0 = Σ λᵢ nᵢ over the rows it meets with equality, λᵢ ≥ 0 (the QP's KKT
    conditions). Static obstacles with κ = 0 always admit such a command (a = −(2/μ) ḋ
    meets every row); moving ones, or κ > 0, may not (skipped, and counted). Cases where
    a hard floor is active, or a command needs more thrust than the airframe has, are
    skipped: those come first (tested below)."""
    # 3D's closing-speed cap shapes the nominal by every kept obstacle: off, so that a0 is
    # the single-barrier command of the closest alone
    terms = ({} if moving else {"kappa": 0.0}) | ({"brake_ahead": 0.0} if dim == 3 else {})
    ctrl, single = ClosedFormCBF(name, dim, terms), ClosedFormCBF(name, dim, terms)
    x_fields = ctrl.fn.fields["x"]
    pos_i = [x_fields.index(a) for a in AXES[dim]]
    vel_i = [x_fields.index(f"v{a}") for a in AXES[dim]]
    rng = np.random.default_rng(13)
    f_max = specific_force_limit(ctrl)
    checked = corrected = infeasible = 0
    for _ in range(3000):
        k = rng.integers(2, 6)
        x = np.zeros(len(x_fields))
        x[vel_i] = rng.uniform(-1.5, 1.5, dim)
        ref = rng.uniform(-2, 2, 3 * dim)
        radii = rng.uniform(0.15, 0.4, k)
        rest = own_axes(ctrl.params, dim, 0.4) * np.sqrt(ctrl.params["delta"])
        o = rng.uniform(-1.2, 1.2, (k, dim)) * rest
        ov = rng.uniform(-1, 1, (k, dim)) if moving else np.zeros((k, dim))
        oa = rng.uniform(-1, 1, (k, dim)) if moving else np.zeros((k, dim))
        ctrl.set_obstacles(o, ov, oa, radii)
        ctrl.step_ref(x, ref)
        N, b, left_out = barrier_rows(ctrl, dim, x[pos_i] - o, x[vel_i] - ov, oa, radii)
        assert ctrl.outputs["dropped"][0] == left_out
        if len(b) < 2:
            continue
        c = int(ctrl.outputs["closest"][0])
        single.set_obstacles(o[c:c + 1], ov[c:c + 1], oa[c:c + 1], radii[c:c + 1])
        single.step_ref(x, ref)
        a0, a = single.outputs["acc_safe"].copy(), ctrl.outputs["acc_safe"].copy()
        floors = [floor_h1(ctrl.params, x[pos_i] - oi, x[vel_i] - vi, r)
                  for oi, vi, r in zip(o, ov, radii)]
        scale = 1 + np.abs(b).max()
        qp = least_change(a0, N, b, 1e-9 * scale)
        if min(floors) < ctrl.params["delta"] or max(
                specific_force(v) for v in (a0, a, a if qp is None else qp)) >= f_max - 1e-9:
            continue
        slack = N @ a - b
        if slack.min() < -1e-7 * scale:
            infeasible += 1
            continue
        assert nonnegative_combination(N[slack < 1e-7 * scale], a - a0, 1e-7 * scale)
        corrected += (N @ a0 - b).min() < -1e-6 * scale  # the closest alone breaks a row
        checked += 1
    assert checked > 200
    assert corrected > checked // 10, "the closest barrier's filter broke too few rows to test"
    assert infeasible <= (checked // 5 if moving else 0)


@pytest.mark.parametrize("name,dim", [("cbf-eb", 2), ("cbf-eb", 3)])
def test_more_active_barriers_than_kept_fly_as_the_most_relevant_alone(name, dim):
    """dim + 2 static obstacles, the vehicle at rest inside all their boundaries (h1 =
    dᵀM d at set levels): the command is the one for the dim of least h1 handed on alone,
    and `dropped` is 2."""
    ctrl, alone = ClosedFormCBF(name, dim), ClosedFormCBF(name, dim)
    relevant = ctrl.fn.meta["baked"]["relevant"]
    assert relevant == dim
    x = np.zeros(len(ctrl.fn.fields["x"]))
    rng = np.random.default_rng(4)
    zero = np.zeros((dim + 2, dim))
    for _ in range(50):
        ref = rng.uniform(-2, 2, 3 * dim)
        radii = rng.uniform(0.15, 0.4, dim + 2)
        levels = rng.permutation(np.linspace(0.2, 0.9, dim + 2)) * ctrl.params["delta"]
        u = rng.normal(size=(dim + 2, dim))
        u /= np.linalg.norm(u, axis=1, keepdims=True)
        o = -np.array([np.sqrt(lv) * own_axes(ctrl.params, dim, r) * ui
                       for lv, r, ui in zip(levels, radii, u)])
        ctrl.set_obstacles(o, zero, zero, radii)
        ctrl.step_ref(x, ref)
        keep = np.argsort(levels)[:relevant]
        alone.set_obstacles(o[keep], zero[keep], zero[keep], radii[keep])
        alone.step_ref(x, ref)
        assert ctrl.outputs["dropped"][0] == 2 and alone.outputs["dropped"][0] == 0
        assert ctrl.outputs["closest"][0] == keep[0]
        for k in ("setpoint", "u", "acc_safe", "h1", "active"):
            np.testing.assert_allclose(ctrl.outputs[k], alone.outputs[k], rtol=1e-12,
                                       atol=1e-12)


def test_3d_closing_speed_is_capped_to_stop_behind_the_attitude_lag():
    """3D: the velocity setpoint's closing speed on an obstacle ahead, v = (v_sp − Ȯᵢ)·u
    with u the unit vector to it, is at most the speed from which the vehicle stops within
    the gap g (centre distance − both radii), braking at g·tan(tilt_max) after the
    attitude lag k_θd/k_θp: v·lag + v²/(2 decel) = g. Its other components are eq. 5's;
    brake_ahead = 0 is eq. 5 (with the speed cap) alone."""
    on, off = ClosedFormCBF("cbf-eb", 3), ClosedFormCBF("cbf-eb", 3, {"brake_ahead": 0.0})
    P = on.params
    lag, decel = P["k_att_d"] / P["k_att_p"], 9.81 * np.tan(P["tilt_max"])
    k_pos = np.array([P["kp"], P["kp"], P["kzp"]])
    k_vel = np.array([P["kd"], P["kd"], P["kzd"]])
    rng = np.random.default_rng(9)
    capped = 0
    for _ in range(300):
        x = np.zeros(len(on.fn.fields["x"]))
        x[3:6] = rng.uniform(-1, 1, 3)
        ref = np.concatenate([rng.uniform(-0.3, 0.3, 3), [rng.uniform(0.5, 2.5), 0, 0],
                              np.zeros(3)])
        o, ov = np.array([[rng.uniform(1.0, 4.0), *rng.uniform(-0.3, 0.3, 2)]]), \
            rng.uniform(-0.3, 0.3, (1, 3))
        radius = rng.uniform(0.15, 0.4)
        for c in (on, off):
            c.set_obstacles(o, ov, np.zeros((1, 3)), [radius])
            c.step_ref(x, ref)
        # the velocity setpoint each flew: acc_nominal = Ö_d + k_d (v_sp − Ȯ)
        v_on, v_off = ((c.outputs["acc_nominal"] - ref[6:]) / k_vel + x[3:6] for c in (on, off))
        v_sp = ref[3:6] - k_pos / k_vel * (x[:3] - ref[:3])
        u = o[0] / np.linalg.norm(o[0])
        gap = np.linalg.norm(o[0]) - radius - P["r_vehicle"]
        v_stop = decel * (np.sqrt(lag**2 + 2 * max(gap, 0) / decel) - lag)
        over = max((v_sp - ov[0]) @ u - v_stop, 0)
        capped += over > 0
        for v, expected in ((v_on, v_sp - over * u), (v_off, v_sp)):
            expected = expected * min(1, P["v_max"] / np.linalg.norm(expected))  # speed cap
            np.testing.assert_allclose(v, expected, atol=1e-9)
    assert capped > 30


@pytest.mark.parametrize("gains", [{"k_att_p": 0.0}, {"k_att_p": 0.0, "k_att_d": 0.0},
                                   {"k_att_d": 0.0}, {"tilt_max": 5e-324}])
def test_closing_speed_cap_stays_finite_at_degenerate_gains(gains):
    """The cap's lag k_θd/k_θp and deceleration g·tan(tilt_max) reach ∞, 0/0 and ~0 at
    these settings, which the ranges refuse (codegen.params.RUNTIME_RANGES: floors) but
    the generated function takes: the command stays finite, and with no attitude
    stiffness (infinite lag) the closing speed on the obstacle ahead is capped at 0."""
    ctrl = ClosedFormCBF("cbf-eb", 3)
    p = {**ctrl.params, **gains}  # past the ranges, into the step's parameter vector
    ctrl.fn.inputs["p"][:] = [p[f] for f in ctrl.fn.fields["p"]]
    x = np.zeros(len(ctrl.fn.fields["x"]))
    ref = np.concatenate([[0.0, 0, 0], [1.5, 0, 0], np.zeros(3)])
    ctrl.set_obstacles(np.array([[3.0, 0.2, 0.0]]), np.zeros((1, 3)), np.zeros((1, 3)), [0.3])
    ctrl.step_ref(x, ref)
    for name, value in ctrl.outputs.items():
        assert np.isfinite(value).all(), name
    if ctrl.params["k_att_p"] == 0 and ctrl.params["k_att_d"] > 0:
        P = ctrl.params
        v = (ctrl.outputs["acc_nominal"] - ref[6:]) / np.array([P["kd"], P["kd"], P["kzd"]])
        assert v @ np.array([3.0, 0.2, 0.0]) == pytest.approx(0.0, abs=1e-12)


@pytest.mark.parametrize("dim", [2, 3])
def test_eq5_velocity_setpoint_is_capped_far_behind_the_reference(dim):
    """u* = Ö_d + k_d (v_sp − Ȯ), v_sp = Ȯ_d + (k_p/k_d)(O_d − O): eq. 5 exactly while
    ‖v_sp‖ ≤ v_max, else v_sp scaled down to v_max (no obstacle, so acc_safe = u*)."""
    ctrl = ClosedFormCBF("cbf-eb", dim)
    ctrl.set_obstacles(np.zeros((0, dim)), np.zeros((0, dim)), np.zeros((0, dim)), np.zeros(0))
    fields = ctrl.fn.fields["x"]
    pi = [fields.index(a) for a in AXES[dim]]
    vi = [fields.index(f"v{a}") for a in AXES[dim]]
    P = ctrl.params
    k_pos = np.array([P["kp"]] * (dim - 1) + [P["kzp"]])
    k_vel = np.array([P["kd"]] * (dim - 1) + [P["kzd"]])
    rng = np.random.default_rng(5)
    capped = 0
    for _ in range(200):
        x = np.zeros(len(fields))
        x[pi], x[vi] = rng.uniform(-0.4, 0.4, dim), rng.uniform(-2, 2, dim)
        ref = np.concatenate([rng.uniform(-0.4, 0.4, dim), rng.uniform(-1, 1, 2 * dim)])
        ctrl.step_ref(x, ref)
        e, ref_v, ref_a = x[pi] - ref[:dim], ref[dim:2 * dim], ref[2 * dim:]
        eq5 = ref_a + k_vel * (ref_v - x[vi]) - k_pos * e
        v_sp = ref_v - k_pos / k_vel * e
        speed = np.linalg.norm(v_sp)
        if speed > P["v_max"]:
            capped += 1
            expected = ref_a + k_vel * (v_sp * P["v_max"] / speed - x[vi])
        else:
            expected = eq5
        np.testing.assert_allclose(ctrl.outputs["acc_nominal"], expected, rtol=1e-12,
                                   atol=1e-12 * np.abs(eq5).max())
    assert 20 < capped < 180


@pytest.mark.parametrize("name,dim", [("cbf-eb", 2), ("cbf-cb", 2), ("cbf-eb", 3)])
def test_commands_stay_within_the_airframe_whatever_the_input(name, dim):
    """States, references and obstacles from hovering to absurd (positions to 1 km, speeds
    to 1 km/s, rates to 1e4 rad/s), obstacles about the vehicle up to contact: the thrust
    setpoint is within [0, thrust_max_n] and each torque of u within ±torque_max_n_m (both
    baked), every output finite."""
    ctrl = ClosedFormCBF(name, dim)
    thrust_max, torque_max = (ctrl.fn.meta["baked"][k] for k in ("thrust_max_n",
                                                                 "torque_max_n_m"))
    torques = slice(0, 1) if dim == 2 else slice(1, 4)
    n_x = len(ctrl.fn.fields["x"])
    rng = np.random.default_rng(21)
    at_limit = 0
    for scale in (1e-3, 1.0, 1e3):
        for _ in range(300):
            x = rng.uniform(-scale, scale, n_x)
            ref = rng.uniform(-scale, scale, 3 * dim)
            k = rng.integers(1, 6)
            pos = x[[0, 2] if dim == 2 else [0, 1, 2]]
            radii = rng.uniform(0.1, 0.5, k)
            u = rng.normal(size=(k, dim))
            o = pos + u / np.linalg.norm(u, axis=1, keepdims=True) * (
                radii + ctrl.params["r_vehicle"] + rng.uniform(0, 1, k))[:, None]
            ctrl.set_obstacles(o, rng.uniform(-scale, scale, (k, dim)),
                               rng.uniform(-scale, scale, (k, dim)), radii)
            ctrl.step_ref(x, ref)
            for key, value in ctrl.outputs.items():
                assert np.isfinite(value).all(), key
            thrust = ctrl.outputs["setpoint"][0]
            assert 0 <= thrust <= thrust_max
            assert np.abs(ctrl.outputs["u"][torques]).max() <= torque_max
            at_limit += thrust == pytest.approx(thrust_max)
    assert at_limit > 100  # the limits were exercised


@pytest.mark.parametrize("name,dim", [("cbf-eb", 2), ("cbf-cb", 2), ("cbf-eb", 3)])
def test_the_hard_floor_is_kept_where_delta_gives_way(name, dim):
    """Two to dim obstacles about a moving vehicle, 0–30 cm clear of it: where δ's command
    (hard_floor = 0), as the vehicle flies it (acc), keeps every floor row of the obstacles
    whose contact sphere grown by floor_margin the vehicle is within (h_floor < δ: nᵀa ≥
    −(2/μ) nᵀḋ + κ (δ − h_floor), n = d/‖d‖), it is flown unchanged; where it does not, the
    command flown breaks them by no more, and mostly by less: δ gives way for them."""
    # 3D's closing-speed cap shapes the nominal by the kept obstacles in their order, which
    # the floors change: off
    terms = {"brake_ahead": 0.0} if dim == 3 else {}
    on, off = ClosedFormCBF(name, dim, terms), ClosedFormCBF(name, dim,
                                                             terms | {"hard_floor": 0.0})
    P = on.params
    mu, delta, kappa = P["mu"], P["delta"], P["kappa"]
    x_fields = on.fn.fields["x"]
    pos_i = [x_fields.index(a) for a in AXES[dim]]
    vel_i = [x_fields.index(f"v{a}") for a in AXES[dim]]
    rng = np.random.default_rng(7)
    kept = improved = 0
    for _ in range(1500):
        k = rng.integers(2, dim + 1)
        x = np.zeros(len(x_fields))
        x[vel_i] = rng.uniform(-1, 1, dim)
        ref = rng.uniform(-2, 2, 3 * dim)
        radii = rng.uniform(0.15, 0.4, k)
        u = rng.normal(size=(k, dim))
        u /= np.linalg.norm(u, axis=1, keepdims=True)
        d = u * (radii + P["r_vehicle"] + rng.uniform(0.0, 0.3, k))[:, None]
        for c in (on, off):
            c.set_obstacles(x[pos_i] - d, np.zeros((k, dim)), np.zeros((k, dim)), radii)
            c.step_ref(x, ref)
        if on.outputs["closest"][0] != off.outputs["closest"][0]:
            continue  # eq. 13 taken against another obstacle: another δ command
        rows = []
        for di, r in zip(d, radii):
            hf = floor_h1(P, di, x[vel_i], r)
            if hf < delta:
                n = di / np.linalg.norm(di)
                rows.append((n, -(2 / mu) * n @ x[vel_i] + kappa * (delta - hf)))

        def broken(acc):
            return max([b - n @ acc for n, b in rows], default=0.0)

        if broken(off.outputs["acc"]) <= 1e-9:
            np.testing.assert_array_equal(on.outputs["acc"], off.outputs["acc"])
            kept += 1
        else:
            assert broken(on.outputs["acc"]) <= broken(off.outputs["acc"])
            improved += broken(on.outputs["acc"]) < broken(off.outputs["acc"]) - 1e-9
    assert kept > 100 and improved > 100
