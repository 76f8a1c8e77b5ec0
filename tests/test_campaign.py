"""quadcbf campaign: fair seeded scenarios, run records, resume, engines, worker death."""

import json
import math
import os

import numpy as np
import pytest

from harness import campaign as C
from harness.cli import main
from harness.generated import load_manifest
from harness.scenario import Scenario, load

SPECS = ("cbf-eb", "mpc-cbf:rti")
KILL_RUN = "head-on-2d-s5-0000__cbf-eb"  # the run on which dying_run kills its worker


def dying_run(text: str, spec: str) -> dict:
    """run_one, except that the worker process dies on KILL_RUN (a crash in C, an OOM)."""
    if f'name = "{KILL_RUN.split("__")[0]}"' in text and spec == KILL_RUN.split("__")[1]:
        os._exit(3)
    return C.run_one(text, spec)


def never_run(text: str, spec: str) -> dict:
    raise AssertionError(f"{spec} on a finished run was flown again")


def level_flight(obstacles, start=(0.0, -2.0)) -> Scenario:
    return Scenario.model_validate({
        "name": "t", "dim": 2, "duration_s": 12.0, "vehicle_radius_m": 0.15,
        "initial": {"position_m": list(start)},
        "reference": {"kind": "line", "start_m": [0.0, -2.0], "velocity_m_s": [0.75, 0.0]},
        "obstacles": obstacles})


# Each family's (static, moving) obstacle counts, inclusive: the ranges.
COUNTS = {"static-2d": ((1, 4), (0, 0)), "moving-2d": ((0, 0), (1, 3)),
          "head-on-2d": ((1, 1), (0, 0)), "static-3d": ((2, 6), (0, 0)),
          "cluttered-2d": ((5, 9), (0, 0)), "mixed-2d": ((3, 5), (2, 3)),
          "cluttered-3d": ((6, 12), (0, 0))}
CLUTTER = ("cluttered-2d", "mixed-2d", "cluttered-3d")


def counts(sc: Scenario) -> tuple[int, int]:
    """(static, moving) obstacles of a scenario."""
    moving = sum(bool(o.velocity_m_s and any(o.velocity_m_s)) for o in sc.obstacles)
    return len(sc.obstacles) - moving, moving


@pytest.mark.parametrize("family", C.FAMILIES)
def test_generators_are_seeded_fair_and_round_trip(family, tmp_path):
    a, _ = C.generate(family, 7, 3)
    assert C.generate(family, 7, 3)[0].model_dump() == a.model_dump()
    assert C.generate(family, 7, 4)[0].model_dump()["obstacles"] != a.model_dump()["obstacles"]
    assert C.unfair_reason(a, C.FAIRNESS[family]) is None
    r = a.obstacle_radii
    assert ((r >= 0.15) & (r <= 0.4)).all()
    for n, (low, high) in zip(counts(a), COUNTS[family]):
        assert low <= n <= high
    path = tmp_path / "s.toml"
    path.write_text(C.scenario_toml(a))
    assert load(path).model_dump() == a.model_dump()
    # The reference moves, then holds its end for the last SETTLE_S of the flight.
    moving_s = a.duration_s - C.SETTLE_S
    assert a.reference_end_s() == moving_s
    assert a.reference_at(moving_s - 1.0)[a.dim:2 * a.dim].any()
    np.testing.assert_array_equal(a.reference_at(a.duration_s), a.reference_at(moving_s))
    assert not a.reference_at(a.duration_s)[a.dim:].any()


def test_the_first_families_draw_as_before_the_clutter_families():
    """Scenarios 0–4 of seed 0 of each of the first four families, as scenario_toml wrote
    them before the clutter families were added (bd5e264): a family's index seeds its
    draws, and the draws and the fairness check are shared code."""
    import hashlib
    recorded = {"static-2d": "205934ddf753e852", "moving-2d": "140c1b5dba329665",
                "head-on-2d": "7fc3e6edcce00584", "static-3d": "6815b52345f32429"}
    for family, digest in recorded.items():
        text = "".join(C.scenario_toml(C.generate(family, 0, i)[0]) for i in range(5))
        assert hashlib.sha256(text.encode()).hexdigest()[:16] == digest, family


@pytest.mark.parametrize("family", CLUTTER)
def test_clutter_families_draw_near_the_path_with_a_safe_start(family):
    """Ten scenarios each: fair under the clutter rule, obstacle counts in range, every
    obstacle START_CLEARANCE_M from the start at t = 0, static ones within 0.8 m of the
    path (of its samples 1 cm apart in time: to 1 cm); 2D paths straight at up to ±8° with
    their lower end at 2 m altitude."""
    for i in range(10):
        sc, _ = C.generate(family, 1, i)
        assert C.FAIRNESS[family] == C.CLUTTERED
        assert C.unfair_reason(sc, C.CLUTTERED) is None
        for n, (low, high) in zip(counts(sc), COUNTS[family]):
            assert low <= n <= high
        start = np.asarray(sc.initial.position_m)
        p0, vel, _ = sc.obstacles_at(0.0)
        assert (np.linalg.norm(p0 - start, axis=1) >= C.START_CLEARANCE_M).all()
        path = sc.reference_at(np.arange(0.0, sc.reference_end_s(), 0.01))[:, :sc.dim]
        static = p0[~np.any(vel, axis=1)]
        near = np.linalg.norm(static[:, None] - path[None], axis=2).min(axis=1)
        assert (near <= 0.8 + 0.01).all(), near
        if sc.dim == 2:
            vx, vz = sc.reference.velocity_m_s
            assert abs(math.atan2(vz, vx)) <= math.radians(8.03)
            ends = sc.reference_at(np.array([0.0, sc.reference_end_s()]))[:, 1]
            assert ends.max() == pytest.approx(-2.0)
            np.testing.assert_array_equal(start, sc.reference.start_m)


def test_mixed_movers_meet_the_sloped_path():
    """Each mover of mixed-2d passes within 0.45 m of the reference's centre line at
    5–20 s (crossing within 0.3 m of the reference, or head-on 5–40 cm off it), crossing
    along the path's normal or flying along it."""
    seen = set()
    for i in range(10):
        sc, _ = C.generate("mixed-2d", 2, i)
        u = np.asarray(sc.reference.velocity_m_s) / math.hypot(*sc.reference.velocity_m_s)
        t = np.linspace(5.0, 20.0, 1501)
        ref = sc.reference_at(t)[:, :2]
        for o in sc.obstacles:
            if not o.velocity_m_s:
                continue
            v = np.asarray(o.velocity_m_s)
            kind = "crossing" if abs(v @ u) < 1e-12 else "head-on"
            assert kind == "crossing" or v @ u < 0 and abs(u[0] * v[1] - u[1] * v[0]) < 1e-12
            seen.add(kind)
            track = np.asarray(o.position_m) + v * t[:, None]
            assert np.linalg.norm(track - ref, axis=1).min() <= 0.45
    assert seen == {"crossing", "head-on"}


def test_unfair_scenarios_are_named():
    assert C.unfair_reason(level_flight([{"position_m": [6.0, -2.0], "radius_m": 0.2}])) \
        is None
    wall = level_flight([{"position_m": [6.0, -2.0], "radius_m": 3.5}])
    assert "no collision-free flight" in C.unfair_reason(wall)
    near = level_flight([{"position_m": [1.0, -2.0], "radius_m": 0.2}])
    assert "starts within" in C.unfair_reason(near)
    close = level_flight([{"position_m": [6.0, -2.5], "radius_m": 0.2},
                          {"position_m": [6.0, -1.5], "radius_m": 0.2}])
    assert "come within 1.00 m" in C.unfair_reason(close)
    assert C.unfair_reason(close, C.CLUTTERED) is None  # the clutter rule has no spacing
    # a moving obstacle that sits on the reference's end when the flight ends
    late = level_flight([{"position_m": [9.0, 4.0], "velocity_m_s": [0.0, -0.5],
                          "radius_m": 0.4}])
    assert C.unfair_reason(late) == "no collision-free flight reaches the reference's end"


def test_the_fairness_margin_closes_a_gap_narrower_than_it():
    # A wall across the whole searched grid at x = 6 with one gap on the path: discs of
    # 0.4 m, 0.5 m apart, the two beside the path 0.77 m from it. A cell there is 0.77 m
    # from both centres: passable as 0.4 + 0.15 (vehicle) + 0.141 (cell diagonal) =
    # 0.69 m, not with a 0.15 m margin more (0.84 m).
    wall = level_flight([{"position_m": [6.0, -2.0 + side * (0.77 + 0.5 * k)],
                          "radius_m": 0.4} for side in (-1, 1) for k in range(9)])
    assert C.unfair_reason(wall, C.Fairness(spacing_m=None, margin_m=0.0)) is None
    assert "no collision-free flight" in C.unfair_reason(wall, C.CLUTTERED)
    assert "come within 0.50 m" in C.unfair_reason(wall)  # the spacing rule's reason
    for bad, match in [({"spacing_m": 0.0, "margin_m": 0.1}, "spacing_m"),
                       ({"spacing_m": None, "margin_m": -0.1}, "margin_m"),
                       ({"spacing_m": None, "margin_m": float("nan")}, "margin_m")]:
        with pytest.raises(ValueError, match=match):
            C.Fairness(**bad)


def test_a_reviewers_cluttered_reproducer_is_fair_only_without_spacing():
    # An outside reviewer's reproducer (MPC-CBF collided): five static discs, two movers
    # and a climb at 7.9°, no hold. Its movers pass within 0.46 m of its discs: the first
    # families' spacing rule rejects it, the clutter rule's search flies it with margin.
    def disc(x, z, r, v=None):
        return {"position_m": [x, z], "radius_m": r, **({"velocity_m_s": v} if v else {})}
    sc = Scenario.model_validate({
        "name": "reviewer", "dim": 2, "duration_s": 26.7, "vehicle_radius_m": 0.15,
        "initial": {"position_m": [0.0, -2.966]},
        "reference": {"kind": "line", "start_m": [0.0, -2.966],
                      "velocity_m_s": [0.5462, -0.07562]},
        "obstacles": [disc(5.42, -3.68, 0.326), disc(6.37, -4.60, 0.297),
                      disc(11.76, -4.52, 0.214), disc(8.65, -3.95, 0.279),
                      disc(4.20, -4.04, 0.296), disc(3.70, -1.94, 0.342, [0.004, -0.219]),
                      disc(8.61, -6.01, 0.312, [0.061, 0.093])]})
    assert "come within 0.46 m" in C.unfair_reason(sc)
    assert C.unfair_reason(sc, C.CLUTTERED) is None


def test_packed_dilation_is_the_chebyshev_step():
    # Across word boundaries (130 cells: three 64-bit words) and in 2D and 3D, against
    # scipy's binary dilation by the full 3×…×3 neighbourhood.
    from scipy import ndimage
    rng = np.random.default_rng(0)
    for shape in [(7, 130), (5, 6, 70), (9, 64)]:
        mask = rng.random(shape) < 0.05
        inside = C._pack(np.ones(shape, dtype=bool))
        expected = ndimage.binary_dilation(mask, np.ones((3,) * len(shape), dtype=bool))
        np.testing.assert_array_equal(C._dilate(C._pack(mask)) & inside, C._pack(expected))


def test_wilson_interval():
    np.testing.assert_allclose(C.wilson(0, 10), (0.0, 0.27753), atol=1e-5)
    np.testing.assert_allclose(C.wilson(5, 10), (0.23659, 0.76341), atol=1e-5)
    assert C.wilson(0, 0) == (0.0, 1.0)


def test_controller_specs():
    assert C.parse_controller("mpc-cbf:rti:rk4") == ("mpc-cbf", "rti", "rk4")
    assert C.parse_controller("cbf-eb") == ("cbf-eb", None, None)
    for bad, match in [("cbf-eb:rti", "MPCs only"), ("pid", "NAME one of"),
                       ("mpc-dc:sqp:rk5", "prediction"), ("mpc-dc:sqp:rk4:x", "expected")]:
        with pytest.raises(C.CampaignError, match=match):
            C.parse_controller(bad)
    assert C.flies("cbf-eb", 3) and not C.flies("mpc-dc", 3)


def test_an_aborted_flight_is_a_record_with_its_message():
    touching = level_flight([{"position_m": [0.3, -2.0], "radius_m": 0.2}])
    rec = C.run_one(C.scenario_toml(touching), "cbf-eb")
    assert rec["aborted"] is True and rec["collision"] is False
    assert rec["error"].startswith("SimulationError:") and "in contact" in rec["error"]


def test_a_flight_the_metrics_cannot_judge_is_an_aborted_record(monkeypatch):
    # a failure after the flight (here in the metrics) is a result too, not a dead campaign
    from harness import metrics
    monkeypatch.setattr(metrics, "summary", lambda res: 1 / 0)
    rec = C.run_one(C.scenario_toml(level_flight([])), "cbf-eb")
    assert rec["aborted"] is True and rec["error"].startswith("ZeroDivisionError:")


def test_liveness_features_measure_the_end_and_the_narrowest_gap():
    # Reference end (9, −2). A static pair 1.6 m apart (centres), a head-on obstacle that
    # passes 1.0 m from the upper one at t = 8 s, at x = 6.
    sc = level_flight([{"position_m": [8.0, -2.0], "radius_m": 0.3},
                       {"position_m": [6.0, -2.8], "radius_m": 0.2},
                       {"position_m": [6.0, -1.2], "radius_m": 0.2}])
    f = C.liveness_features(sc)
    assert f["end_clearance_m"] == pytest.approx(1.0 - 0.3)
    assert f["narrowest_gap_m"] == pytest.approx(1.6 - 0.4)
    crossing = level_flight([{"position_m": [14.0, -1.2], "radius_m": 0.2,
                              "velocity_m_s": [-1.0, 0.0]},
                             {"position_m": [6.0, -2.2], "radius_m": 0.2}])
    assert C.liveness_features(crossing)["narrowest_gap_m"] == pytest.approx(1.0 - 0.4)
    assert C.liveness_features(level_flight([]))["narrowest_gap_m"] == float("inf")


@pytest.mark.parametrize("controller", ["cbf-eb", "cbf-cb", "mpc-dc", "mpc-cbf"])
def test_rest_keep_out_is_the_generated_barriers_boundary(controller):
    """On each axis, a point at rest just inside the keep-out breaks the controller's own
    barrier and one just outside meets it: the closed form's generated h1 against δ, the
    MPC's safety function (codegen.mpc) against 0."""
    from codegen.mpc import cbf_barrier, distance_constraint
    from harness.controllers import ClosedFormCBF, rest_keep_out
    r, centre = 0.3, np.array([5.0, -2.0])
    axes = rest_keep_out(controller, 2, 0.15, [r])[0]
    for axis in range(2):
        for scale, safe in ((0.999, False), (1.001, True)):
            p = centre.copy()
            p[axis] += scale * axes[axis]
            if controller.startswith("cbf"):
                ctrl = ClosedFormCBF(controller, 2, {"r_vehicle": 0.15})
                x = np.array([p[0], 0, p[1], 0, 0, 0])
                h1 = ctrl.h1_each(x, np.r_[p, 0, 0, 0, 0], centre[None], np.zeros((1, 2)),
                                  np.zeros((1, 2)), np.array([r]))[0]
                assert (h1 >= ctrl.params["delta"]) == safe
            else:
                h = (distance_constraint(p, centre, r, 0.4) if controller == "mpc-dc" else
                     cbf_barrier(p, np.zeros(2), centre, np.zeros(2), r, 0.4, 0.6,
                                 (5 / 3, 1.0)))
                assert (float(h) >= 0) == safe


def test_end_allowed_is_the_nearest_point_outside_every_keep_out():
    # The reference ends at (9, −2), 1.5 m beyond an obstacle of radius 0.2 m at (7.5, −2),
    # inside the closed form's rest boundary (semi-axes a√δ + r + r_vehicle: EB 2.59 m
    # along x, 1.69 m along z): the nearest point it allows is at most 2.59 − 1.5 m away
    # (straight ahead); the end is outside MPC-DC's δ + r = 0.6 m.
    sc = level_flight([{"position_m": [7.5, -2.0], "radius_m": 0.2}])
    eb = C.end_allowed_m(sc, "cbf-eb")
    assert 0.5 < eb <= 5 * 0.2**0.5 + 0.35 - 1.5 + 1e-3
    assert C.end_allowed_m(sc, "mpc-dc") == 0.0
    assert C.end_allowed_m(level_flight([]), "cbf-eb") == 0.0
    # A second obstacle whose keep-out covers that nearest point pushes it farther away.
    pair = level_flight([{"position_m": [7.5, -2.0], "radius_m": 0.2},
                         {"position_m": [11.3, -2.0], "radius_m": 0.2}])
    assert C.end_allowed_m(pair, "cbf-eb") > eb


def test_nearest_outside_is_the_nearest_point_off_the_union_of_keep_outs():
    from harness.controllers import keep_out_level, nearest_outside
    unit = np.ones((1, 2))
    np.testing.assert_array_equal(nearest_outside([1.5, 0.0], np.zeros((1, 2)), unit),
                                  [1.5, 0.0])
    # Inside a unit circle at 0.3 from its centre: radially out, 0.7 m; the 1,440 boundary
    # samples are 4.4 mm apart, so the nearest lies within 2.2 mm of (1, 0).
    q = nearest_outside(np.array([0.3, 0.0]), np.zeros((1, 2)), unit)
    assert np.linalg.norm(q - [1.0, 0.0]) < 2.5e-3
    # A second circle centred on (1, 0) covers that point: the nearest outside both is
    # where the two boundaries cross, (0.5, ±√0.75), not through the second circle.
    centres, axes = np.array([[0.0, 0.0], [1.0, 0.0]]), np.ones((2, 2))
    q = nearest_outside(np.array([0.3, 0.0]), centres, axes)
    assert keep_out_level(q, centres, axes).min() > 1.0 - 1e-12  # on a boundary, to rounding
    assert abs(np.linalg.norm(q - [0.3, 0.0]) - np.hypot(0.2, 0.75**0.5)) < 5e-3
    # 3D: inside an ellipsoid of semi-axes (1, 2, 3) near its centre, out along x.
    q = nearest_outside(np.array([0.1, 0.0, 0.0]), np.zeros((1, 3)), np.array([[1.0, 2, 3]]))
    assert abs(q[0] - 1.0) < 0.05 and np.linalg.norm(q[1:]) < 0.15


def test_a_flight_ending_between_control_steps_is_recorded():
    # 10.04 s: the MPC's last 0.1 s step starts before the end, its samples stop short of it.
    sc = level_flight([{"position_m": [6.0, -2.0], "radius_m": 0.2}]).model_copy(
        update={"duration_s": 10.04})
    rec = C.run_one(C.scenario_toml(sc), "mpc-dc")
    assert rec["aborted"] is False and float(rec["end_closest_m"]) >= 0


def test_a_reference_through_overlapping_keep_outs_is_walled():
    # Two obstacles across the path at x = 6, radii 0.2 m. Across the path both MPCs'
    # keep-outs reach δ + r = 0.6 m from each centre (MPC-CBF's (δ + r)·(5/3, 1) is longer
    # along the path only): 1.3 m apart they leave a 0.1 m gap, 1.1 m apart they overlap.
    def pair(dz, third=()):
        return level_flight([{"position_m": [6.0, -2.0 - dz / 2], "radius_m": 0.2},
                             {"position_m": [6.0, -2.0 + dz / 2], "radius_m": 0.2}, *third])
    assert list(C.walls(pair(1.3), "mpc-dc")) == []
    assert list(C.walls(pair(1.3), "mpc-cbf")) == []
    assert list(C.walls(pair(1.1), "mpc-dc")) == [0, 1]
    assert list(C.walls(pair(1.1), "mpc-cbf")) == [0, 1]
    # A third obstacle apart from the pair is not part of its wall; one that overlaps
    # only the pair's far member is, through the chain, though the reference misses it.
    assert list(C.walls(pair(1.1, [{"position_m": [8.0, 1.0], "radius_m": 0.2}]),
                        "mpc-dc")) == [0, 1]
    assert list(C.walls(pair(1.1, [{"position_m": [6.0, -0.35], "radius_m": 0.2}]),
                        "mpc-dc")) == [0, 1, 2]
    # One obstacle alone on the path is no wall; a pair off the path is none either.
    assert list(C.walls(level_flight([{"position_m": [6.0, -2.0], "radius_m": 0.2}]),
                        "mpc-dc")) == []
    off = level_flight([{"position_m": [6.0, 1.0], "radius_m": 0.2},
                        {"position_m": [6.0, 2.1], "radius_m": 0.2}])
    assert list(C.walls(off, "mpc-dc")) == []
    moving = level_flight([{"position_m": [6.0, -2.0], "radius_m": 0.2,
                            "velocity_m_s": [0.0, 0.1]}])
    assert C.walls(moving, "mpc-dc") is None
    # Stopped in front of the wall (within 1 m of a keep-out of it) or elsewhere.
    sc = pair(1.1)
    idx = C.walls(sc, "mpc-dc")
    assert C.ended_at_wall(sc, "mpc-dc", idx, [6.0 - 0.6 - 0.9, -2.0]) is True
    assert C.ended_at_wall(sc, "mpc-dc", idx, [6.0 - 0.6 - 1.1, -2.0]) is False
    assert C.ended_at_wall(moving, "mpc-dc", None, [0.0, -2.0]) is None


def test_stuck_runs_get_one_reason_each():
    def row(stuck, allowed, end_error, closest, at_wall=""):
        r = dict.fromkeys(C.RUN_FIELDS, "")
        r.update(controller="c", family="f", aborted="False", collision="False",
                 under_delta="False", stuck=str(stuck), end_allowed_m=str(allowed),
                 end_error_m=str(end_error), end_closest_m=str(closest), fallbacks="0",
                 min_clearance_m="1.0", mae_m="0.1", decision_p99_s="1e-6",
                 ended_at_wall=str(at_wall))
        return r
    rows = [row(True, 1.6, 2.2, 2.2),   # forced: ended 0.6 m beyond the nearest allowed point
            row(True, 0.9, 1.5, 1.5),   # not forced: that point is within 1 m of the end
            row(True, 0.9, 2.5, 0.3),   # too far beyond it, though it had arrived
            row(True, 0.0, 1.4, 0.2, True),  # arrived, then left (past its wall)
            row(True, 0.0, 3.0, 3.0, True),  # stopped at a wall
            row(True, 0.0, 3.0, 3.0, False),  # never arrived, stopped elsewhere
            row(True, 0.0, 3.0, 3.0),   # never arrived, moving obstacles (not judged)
            row(False, 0.9, 1.2, 1.2), row(False, 0.0, 0.1, 0.0)]
    s = C.summarise(rows)["controllers"]["c"]["all"]
    assert [s[f"stuck_{w}_runs"] for w in C.STUCK_REASONS] == [1, 2, 1, 3]
    assert s["stuck_not_at_margin_rate"]["rate"] == pytest.approx(6 / 9)


def test_the_floor_binding_rate_counts_runs_at_the_floor_where_judged():
    def row(controller, at_floor):
        r = dict.fromkeys(C.RUN_FIELDS, "")
        r.update(controller=controller, family="f", aborted="False", collision="False",
                 under_delta="False", stuck="False", fallbacks="0", min_clearance_m="0.05",
                 mae_m="0.1", decision_p99_s="1e-6", at_floor=at_floor)
        return r
    s = C.summarise([row("m", "True"), row("m", "False"), row("m", "True"), row("c", "")])
    m, c = s["controllers"]["m"]["all"], s["controllers"]["c"]["all"]
    assert m["at_floor_runs"] == 2 and m["at_floor_rate"]["rate"] == pytest.approx(2 / 3)
    assert m["floor_judged"] and not c["floor_judged"] and c["at_floor_runs"] == 0
    assert C.floor_margin_m("mpc-cbf", {}) == load_manifest()["parameters"]["mpc"][
        "floor_margin_m"]
    assert C.floor_margin_m("cbf-eb", {"floor_margin": 0.05, "hard_floor": 1.0}) == 0.05
    assert C.floor_margin_m("cbf-eb", {"floor_margin": 0.05, "hard_floor": 0.0}) is None


def test_journal_refuses_another_versions_columns(tmp_path):
    path = tmp_path / "runs.csv"
    path.write_text("run_id,collision\nr0,False\nr1,Fa")  # its last row cut, too
    with pytest.raises(C.CampaignError, match="columns are not this version's"):
        C.Journal(path)
    assert path.read_text() == "run_id,collision\nr0,False\nr1,Fa"  # left as it was


def test_journal_keeps_finished_rows_and_drops_a_cut_one(tmp_path):
    j = C.Journal(tmp_path / "runs.csv")
    for i in range(2):
        j.append({"run_id": f"r{i}", "aborted": False})
    j.close()
    with (tmp_path / "runs.csv").open("a") as f:
        f.write("r2,half a row")  # the process was killed mid-write
    assert C.Journal(tmp_path / "runs.csv").done == {"r0", "r1"}


@pytest.fixture(scope="module")
def small(tmp_path_factory):
    """One scenario of each 2D family with two controllers on a local pool of 2."""
    out = tmp_path_factory.mktemp("campaign")
    s = C.campaign(out, per_family=1, families=("moving-2d", "head-on-2d"), controllers=SPECS,
                   seed=5, workers=2, progress=False)
    return out, s


def test_campaign_writes_every_artefact(small):
    out, s = small
    assert s["runs_total"] == s["runs_finished"] == 4
    on_disk = json.loads((out / "summary.json").read_text())
    for spec in SPECS:
        for fam in ("moving-2d", "head-on-2d", "all"):
            cell = on_disk["controllers"][spec][fam]
            assert {"runs", "collision_runs", "aborted_runs", "min_clearance_m",
                    "under_delta_runs", "stuck_runs"} <= cell.keys()
            lo, hi = cell["collision_rate"]["ci95"]
            assert lo <= cell["collision_rate"]["rate"] <= hi
        assert on_disk["controllers"][spec]["all"]["runs"] == 2
    for f in ("summary.md", "clearance.png", "failures.png", "runs.csv"):
        assert (out / f).stat().st_size > 0
    files = sorted((out / "scenarios").rglob("*.toml"))
    assert [f.stem for f in files] == ["head-on-2d-s5-0000", "moving-2d-s5-0000"]


def test_a_scenario_file_flies_again_as_recorded(small, tmp_path):
    out, _ = small
    rows = {r["run_id"]: r for r in C.Journal(out / "runs.csv").rows}
    rec = rows["moving-2d-s5-0000__cbf-eb"]
    assert 0 <= float(rec["end_closest_m"]) <= float(rec["end_error_m"]) \
        <= float(rec["end_window_max_m"])
    js = tmp_path / "run.json"
    assert main(["simulate", "--scenario", str(out / "scenarios/moving-2d/moving-2d-s5-0000.toml"),
                 "--controller", "cbf-eb", "--out", str(tmp_path), "--json", str(js)]) == 0
    assert json.loads(js.read_text())["metrics"]["mae"] == pytest.approx(float(rec["mae_m"]),
                                                                        rel=1e-9)


def test_resume_skips_finished_runs(small):
    out, _ = small
    s = C.campaign(out, per_family=1, families=("moving-2d", "head-on-2d"), controllers=SPECS,
                   seed=5, workers=2, fn=never_run, progress=False)
    assert s["runs_finished"] == 4


def test_backends_agree_seed_for_seed_and_a_dying_worker_is_counted(small, tmp_path):
    """The local pool (with one worker dying on one run), one process and a Dask cluster
    give the same record for every run; the run that kills its worker twice is aborted."""
    from distributed import Client, LocalCluster
    out, _ = small
    reference = C.Journal(out / "runs.csv").rows
    s = C.campaign(tmp_path / "dying", per_family=1, families=("moving-2d", "head-on-2d"),
                   controllers=SPECS, seed=5, workers=2, fn=dying_run, progress=False)
    rows = C.Journal(tmp_path / "dying" / "runs.csv").rows
    killed = {r["run_id"]: r for r in rows}[KILL_RUN]
    assert killed["aborted"] == "True" and "died" in killed["error"]
    assert C.same_results(reference, rows) == [KILL_RUN]
    assert s["controllers"]["cbf-eb"]["head-on-2d"]["aborted_runs"] == 1
    with LocalCluster(n_workers=1, threads_per_worker=1, processes=False,
                      dashboard_address=None) as cluster, Client(cluster) as client:
        C.campaign(tmp_path / "dask", per_family=1, families=("moving-2d", "head-on-2d"),
                   controllers=SPECS, seed=5, scheduler=client, progress=False)
    assert C.same_results(reference, C.Journal(tmp_path / "dask" / "runs.csv").rows) == []


def test_user_scenarios_skip_invalid_files_by_name(tmp_path, capsys):
    folder = tmp_path / "mine"
    folder.mkdir()
    (folder / "good.toml").write_text(C.scenario_toml(level_flight(
        [{"position_m": [6.0, -1.8], "radius_m": 0.2}])))
    (folder / "bad.toml").write_text("name = 'x'\ndim = 4\n")
    (folder / "junk.toml").write_text("not toml [")
    assert main(["campaign", "--scenarios", str(folder), "--controllers", "cbf-eb",
                 "--out", str(tmp_path / "out"), "--workers", "1", "--no-progress"]) == 0
    printed = capsys.readouterr().out
    assert "skipped bad.toml" in printed and "skipped junk.toml" in printed
    s = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert s["controllers"]["cbf-eb"]["user"]["runs"] == 1
    assert set(s["meta"]["skipped_files"]) == {"bad.toml", "junk.toml"}
    assert main(["campaign", "--scenarios", str(tmp_path / "none"), "--out",
                 str(tmp_path / "o2")]) == 2


def test_ctrl_c_keeps_every_finished_run_and_resumes(tmp_path):
    """Ctrl-C (SIGINT to the whole process group, as a terminal sends it) once a run has
    landed: exit 130, every journalled run kept, a summary of them; a re-run completes."""
    import signal
    import subprocess
    import sys
    import time
    out = tmp_path / "c"
    # Enough runs that the interrupt, sent within 0.2 s of the first landing, finds most
    # of them unflown: a closed-form run takes ~30 ms, the 40 over 1 s
    runs = 40
    cmd = [sys.executable, "-m", "harness.cli", "campaign", "--out", str(out),
           "--per-family", str(runs), "--families", "static-2d", "--controllers", "cbf-eb",
           "--workers", "1", "--no-progress"]
    # A shell's background job inherits SIGINT ignored (POSIX), and so would the campaign:
    # give it the default disposition, so Python turns SIGINT into KeyboardInterrupt.
    proc = subprocess.Popen(cmd, start_new_session=True, stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    journal = out / "runs.csv"
    deadline = time.monotonic() + 240
    while not (journal.exists() and journal.read_text().count("\n") >= 2):
        assert proc.poll() is None and time.monotonic() < deadline, proc.stderr.read()
        time.sleep(0.2)
    os.killpg(proc.pid, signal.SIGINT)
    assert proc.wait(timeout=120) == 130, proc.stderr.read()
    kept = C.Journal(journal).rows
    assert 1 <= len(kept) < runs
    assert json.loads((out / "summary.json").read_text())["runs_finished"] == len(kept)
    assert f"Interrupted: {len(kept)} of {runs} runs" in (out / "summary.md").read_text()
    assert subprocess.run(cmd, capture_output=True, timeout=300).returncode == 0
    rows = C.Journal(journal).rows
    assert len(rows) == runs and rows[:len(kept)] == kept
    assert "Interrupted" not in (out / "summary.md").read_text()


def test_a_dask_worker_dying_on_a_run_is_retried_then_counted(tmp_path):
    """On a cluster of worker processes, the run that kills its worker is lost, resubmitted
    once, lost again and recorded as aborted; the other runs land."""
    import sys

    import cloudpickle
    import dask
    from distributed import Client, LocalCluster
    cloudpickle.register_pickle_by_value(sys.modules[__name__])
    with dask.config.set({"distributed.scheduler.allowed-failures": 0}), \
            LocalCluster(n_workers=1, threads_per_worker=1, processes=True,
                         dashboard_address=None) as cluster, Client(cluster) as client:
        s = C.campaign(tmp_path, per_family=1, families=("head-on-2d",),
                       controllers=("cbf-eb", "cbf-cb"), seed=5, scheduler=client,
                       fn=dying_run, progress=False)
    rows = {r["run_id"]: r for r in C.Journal(tmp_path / "runs.csv").rows}
    assert rows[KILL_RUN]["aborted"] == "True" and "lost twice" in rows[KILL_RUN]["error"]
    assert rows["head-on-2d-s5-0000__cbf-cb"]["aborted"] == "False"
    assert s["controllers"]["cbf-eb"]["head-on-2d"]["aborted_runs"] == 1


def test_journal_reads_finished_rows_only(tmp_path):
    # The summary of an interrupted campaign is read back from runs.csv: a row cut short
    # by the interrupt is not a finished run.
    path = tmp_path / "runs.csv"
    journal = C.Journal(path)
    journal.append({"run_id": "r0", "collision": False})
    journal.close()
    with path.open("a") as f:
        f.write("r1,s,f")
    assert [r["run_id"] for r in journal.read()] == ["r0"]
