"""Bad inputs give clear errors naming what is wrong, and leave nothing half-written."""

import json
import re

import numpy as np
import pytest

from codegen.params import RANGE_FACTOR, runtime_range
from harness import metrics, scenario
from harness.cli import main
from harness.controllers import ClosedFormCBF, NonFiniteInputError
from harness.reproduce import LITERAL
from harness.scenario import ScenarioError
from harness.simulate import SimulationError, make_controller, simulate

GOOD = (scenario.SCENARIOS / "static-2d.toml").read_text()


def write(tmp_path, text, name="s.toml"):
    p = tmp_path / name
    p.write_text(text)
    return p


@pytest.mark.parametrize("path", scenario.shipped(), ids=lambda p: p.stem)
def test_shipped_scenarios_load(path):
    sc = scenario.load(path)
    assert sc.obstacles and sc.duration_s > 0


@pytest.mark.parametrize("edit,field", [
    (lambda t: t + "\nwind_m_s = 3\n", "wind_m_s"),  # unknown key
    (lambda t: t.replace("position_m = [6.0, -1.8]", "position_m = [6.0, -1.8, 0.0]"),
     "obstacles[0].position_m"),  # wrong shape
    (lambda t: t.replace("velocity_m_s = [0.75, 0.0]", "velocity_m_s = [0.75, 0.0, 0.0]"),
     "reference.velocity_m_s"),
    (lambda t: t.replace("radius_m = 0.25", "radius_m = nan", 1), "obstacles.0.radius_m"),
    (lambda t: t.replace("duration_s = 24.0", "duration_s = inf"), "duration_s"),
    (lambda t: t.replace("duration_s = 24.0", "duration_s = -1.0"), "duration_s"),
    (lambda t: t.replace('kind = "line"', 'kind = "spiral"'), "reference"),
    (lambda t: t.replace("dim = 2", "dim = 4"), "dim"),
    (lambda t: t.replace("vehicle_radius_m = 0.15\n", ""), "vehicle_radius_m"),  # missing
    (lambda t: t.replace("start_m = [0.0, -2.0]", 'start_m = "origin"'), "start_m"),
])
def test_malformed_scenario_names_file_and_field(tmp_path, edit, field):
    p = write(tmp_path, edit(GOOD))
    with pytest.raises(ScenarioError) as e:
        scenario.load(p)
    assert str(p) in str(e.value) and field in str(e.value)


def test_waypoint_segments_must_match(tmp_path):
    text = GOOD.replace('''kind = "line"
start_m = [0.0, -2.0]
velocity_m_s = [0.75, 0.0]''', '''kind = "waypoints"
points_m = [[0.0, -2.0], [5.0, -2.0], [10.0, -3.0]]
segment_duration_s = [5.0]''')
    with pytest.raises(ScenarioError, match="segment_duration_s needs 2"):
        scenario.load(write(tmp_path, text))


def test_not_toml_and_missing_file(tmp_path):
    with pytest.raises(ScenarioError, match="not valid TOML"):
        scenario.load(write(tmp_path, "name = [unclosed"))
    with pytest.raises(ScenarioError, match="no such scenario file.*static-2d"):
        scenario.load(tmp_path / "nope.toml")


def test_waypoint_reference_passes_through_points(tmp_path):
    text = GOOD.replace('''kind = "line"
start_m = [0.0, -2.0]
velocity_m_s = [0.75, 0.0]''', '''kind = "waypoints"
points_m = [[0.0, -2.0], [5.0, -2.0], [10.0, -3.0]]
segment_duration_s = [5.0, 4.0]''')
    sc = scenario.load(write(tmp_path, text))
    np.testing.assert_allclose(sc.reference_at(5.0), [5, -2, 0, 0, 0, 0], atol=1e-12)
    np.testing.assert_allclose(sc.reference_at(30.0)[:2], [10, -3])


def test_line_reference_holds_its_point(tmp_path):
    text = GOOD.replace("velocity_m_s = [0.75, 0.0]", "velocity_m_s = [0.75, 0.0]\nhold_s = 4.0")
    sc = scenario.load(write(tmp_path, text))
    np.testing.assert_array_equal(sc.reference_at(np.array([4.0, 9.0])),
                                  [[3.0, -2, 0, 0, 0, 0]] * 2)
    np.testing.assert_allclose(sc.reference_at(3.0), [2.25, -2, 0.75, 0, 0, 0])
    assert sc.as_waypoints(beyond_s=1.5).points_m[-1] == [3.0, -2.0]
    with pytest.raises(ScenarioError, match="hold_s"):
        scenario.load(write(tmp_path, text.replace("hold_s = 4.0", "hold_s = -1.0")))


@pytest.mark.parametrize("where", ["state", "obstacle"])
@pytest.mark.parametrize("bad", [np.nan, np.inf])
def test_non_finite_inputs_are_refused(where, bad):
    ctrl = ClosedFormCBF("cbf-eb", 2)
    x, obs = np.zeros(6), np.array([[3.0, 0.0]])
    (x if where == "state" else obs)[0] = bad
    with pytest.raises(NonFiniteInputError, match="not finite"):
        ctrl.set_obstacles(obs, np.zeros((1, 2)), np.zeros((1, 2)), np.zeros(1))
        ctrl.step_ref(x, np.zeros(6))


def test_obstacle_in_contact_at_start(tmp_path):
    text = GOOD.replace("position_m = [6.0, -1.8]", "position_m = [0.3, -2.1]")
    sc = scenario.load(write(tmp_path, text))
    with pytest.raises(SimulationError, match=r"obstacle\(s\) \[0\] start in contact"):
        simulate(sc, "cbf-eb")


@pytest.mark.parametrize("duration, controller, match", [
    (0.05, "mpc-dc", r"duration_s = 0.05 s is less than one control period of mpc-dc"),
    (0.0004, "cbf-eb", r"less than one control period of cbf-eb"),
    # a scenario file is refused beyond MAX_DURATION_S; one made in code is not checked
    (1e12, "cbf-eb", r"1e\+15 physics samples, more than one flight holds"),
])
def test_durations_a_flight_cannot_hold_are_refused(duration, controller, match):
    sc = scenario.load("static-2d").model_copy(update={"duration_s": duration})
    with pytest.raises(SimulationError, match=match):
        simulate(sc, controller)


# (edit of the static-2d file, the field the refusal names, the bound it names)
TOO_LARGE = {
    "reference speed": ("velocity_m_s = [0.75, 0.0]", "velocity_m_s = [1e300, 0.0]",
                        "velocity_m_s", "20 m/s"),
    "reference end": ("start_m = [0.0, -2.0]", "start_m = [990.0, -2.0]",
                      "start_m + velocity_m_s", "1000 m"),
    "start": ("start_m = [0.0, -2.0]", "start_m = [0.0, -2e3]", "reference.start_m", "500 m"),
    "amplitude": ("velocity_m_s = [0.75, 0.0]", "velocity_m_s = [0.75, 0.0]\n"
                  "amplitude_m = [0.0, 1e300]\nangular_rate_rad_s = [0.0, 1e-300]",
                  "reference.amplitude_m", "500 m"),
    "angular rate": ("velocity_m_s = [0.75, 0.0]", "velocity_m_s = [0.75, 0.0]\n"
                     "amplitude_m = [0.0, 1e-9]\nangular_rate_rad_s = [0.0, 1e6]",
                     "reference.angular_rate_rad_s", "3141.59 rad/s"),
    "reference acceleration": ("velocity_m_s = [0.75, 0.0]", "velocity_m_s = [0.75, 0.0]\n"
                               "amplitude_m = [0.0, 1.0]\nangular_rate_rad_s = [0.0, 5.0]",
                               "angular_rate_rad_s²", "20 m/s²"),
    "hold": ("velocity_m_s = [0.75, 0.0]", "velocity_m_s = [0.75, 0.0]\nhold_s = 1e300",
             "reference.hold_s", "3600 s"),
    "duration": ("duration_s = 24.0", "duration_s = 1e12", "duration_s", "3600"),
    "initial position": ("position_m = [0.0, -2.0]", "position_m = [1e300, -2.0]",
                         "initial.position_m", "1000 m"),
    "initial velocity": ("position_m = [0.0, -2.0]",
                         "position_m = [0.0, -2.0]\nvelocity_m_s = [0.0, -1e300]",
                         "initial.velocity_m_s", "20 m/s"),
    "obstacle position": ("position_m = [6.0, -1.8]", "position_m = [6.0, 1e300]",
                          "obstacles[0].position_m", "500 m"),
    "obstacle velocity": ("position_m = [6.0, -1.8]",
                          "position_m = [6.0, -1.8]\nvelocity_m_s = [-30.0, 0.0]",
                          "obstacles[0].velocity_m_s", "20 m/s"),
    "obstacle radius": ("radius_m = 0.25", "radius_m = 1e300", "obstacles.0.radius_m", "100"),
    "vehicle radius": ("vehicle_radius_m = 0.15", "vehicle_radius_m = 3.0", "vehicle_radius_m",
                       "2"),
    # each position within, what the motion reaches beyond
    "sinusoid's reach": ("velocity_m_s = [0.75, 0.0]", "velocity_m_s = [0.0, 0.0]\n"
                         "amplitude_m = [0.0, 499.0]\nangular_rate_rad_s = [0.0, 0.01]",
                         "reference.start_m (with amplitude_m)", "500 m"),
    "obstacle's path": ("position_m = [6.0, -1.8]",
                        "position_m = [990.0, -1.8]\nvelocity_m_s = [1.0, 0.0]",
                        "obstacles[0]: the position at duration_s", "1000 m"),
}
WAYPOINTS = GOOD.replace('''kind = "line"
start_m = [0.0, -2.0]
velocity_m_s = [0.75, 0.0]''', '''kind = "waypoints"
points_m = [[0.0, -2.0], [5.0, -2.0], [10.0, -3.0]]
segment_duration_s = [5.0, 4.0]''')
TOO_LARGE_WAYPOINTS = {
    "point": ("[10.0, -3.0]", "[1e300, -3.0]", "reference.points_m[2]", "1000 m"),
    "quintic speed": ("[5.0, 4.0]", "[5.0, 0.2]", "segment 1: the peak speed", "20 m/s"),
    "quintic acceleration": ("[5.0, 4.0]", "[5.0, 0.6]", "segment 1: the peak acceleration",
                             "20 m/s²"),
    "linear speed": ("[5.0, 4.0]", "[5.0, 0.2]\nprofile = \"linear\"",
                     "segment 1: the peak speed", "20 m/s"),
    "segment": ("[5.0, 4.0]", "[5.0, 1e300]", "reference.segment_duration_s[1]", "3600 s"),
}


@pytest.mark.parametrize("case", [*TOO_LARGE, *TOO_LARGE_WAYPOINTS])
def test_magnitudes_beyond_the_envelope_are_refused(tmp_path, case):
    """Finite but absurd numbers (1e300 m/s) are refused on load, the file, the field and
    the bound named; each within its bound loads."""
    text, edits = ((GOOD, TOO_LARGE) if case in TOO_LARGE else (WAYPOINTS, TOO_LARGE_WAYPOINTS))
    old, bad, field, bound = edits[case]
    assert old in text
    p = write(tmp_path, text.replace(old, bad, 1))
    with pytest.raises(ScenarioError) as e:
        scenario.load(p)
    assert str(p) in str(e.value) and field in str(e.value) and bound in str(e.value)


def test_magnitudes_at_the_bounds_load(tmp_path):
    """Within the bounds loads: 15 m/s and 15 m/s² on a line 0.9 km long, a linear segment
    at 19.6 m/s, an hour's run."""
    line = GOOD.replace("velocity_m_s = [0.75, 0.0]", "velocity_m_s = [12.0, 0.0]\n"
                        "amplitude_m = [0.0, 0.6]\nangular_rate_rad_s = [0.0, 5.0]\n"
                        "hold_s = 75.0").replace("duration_s = 24.0", "duration_s = 3600.0")
    sc = scenario.load(write(tmp_path, line))
    assert sc.reference_at(75.0)[0] == 900.0
    fast = WAYPOINTS.replace("[5.0, 4.0]", "[5.0, 0.26]\nprofile = \"linear\"")
    assert scenario.load(write(tmp_path, fast, "w.toml")).reference.profile == "linear"


def test_bad_parameter_overrides():
    with pytest.raises(ValueError, match="unknown parameter 'kq'"):
        ClosedFormCBF("cbf-eb", 2, {"kq": 1.0})
    with pytest.raises(ValueError, match=r"mu must be in \[0.01, 0.5\], got 0"):
        ClosedFormCBF("cbf-eb", 2, {"mu": 0.0})
    with pytest.raises(ValueError, match=r"kd must be in \[2, 50\], got 0"):  # divided by
        ClosedFormCBF("cbf-eb", 2, {"kd": 0.0})
    with pytest.raises(ValueError, match="mu must be finite, got nan"):
        ClosedFormCBF("cbf-eb", 2, {"mu": float("nan")})
    with pytest.raises(ValueError, match="no controller 'cbf-cb' for a 3D"):
        ClosedFormCBF("cbf-cb", 3)
    for bad in (0.4, 2.0):  # a switch read as a gain would be silently on or off
        with pytest.raises(ValueError, match="brake_ahead is a switch, 0 .off. or 1 .on."):
            ClosedFormCBF("cbf-eb", 3, {"brake_ahead": bad})
    assert ClosedFormCBF("cbf-eb", 2, {"keep_outward": 0}).params["keep_outward"] == 0


# Every runtime controller, by dim: its generated parameters' ranges are those of the SITL
# vehicle (tests/test_vehicle.py), from one definition (codegen.params.runtime_range).
RUNTIME = [("cbf-eb", 2), ("cbf-cb", 2), ("cbf-eb", 3), ("mpc-dc", 2), ("mpc-cbf", 2),
           ("mpc-cbf-cont", 2)]


@pytest.mark.parametrize("controller, dim", RUNTIME)
def test_overrides_beyond_their_range_are_refused_naming_it(controller, dim):
    """μ = 1e12 s flew a vehicle 923 km away: every parameter is refused beyond its range
    (the message names it) and accepted at its top; a refused change leaves the rest."""
    ctrl = make_controller(controller, dim)
    assert ctrl.ranges == {k: runtime_range(k, v) for k, v in ctrl.params.items()}
    for k, (low, high) in ctrl.ranges.items():
        top = high
        if k == "r_vehicle" and controller.startswith("mpc-"):
            # the MPCs' hard floor lies under δ's keep-out: r_vehicle ≤ δ − floor margin
            with pytest.raises(ValueError, match=r"delta \(0.4 m\) must be at least "
                                                 r"r_vehicle \(2 m\) \+ the floor margin"):
                make_controller(controller, dim, {k: high})
            top = ctrl.params["delta"] - ctrl.floor_m
        assert make_controller(controller, dim, {k: top}).params[k] == top
        shown = ("is a switch" if k in ctrl.switches
                 else rf"must be in .{re.escape(f'{low:g}, {high:g}]')}, got")
        with pytest.raises(ValueError, match=rf"parameter {k} {shown}"):
            ctrl.set_params({k: high * (1 + 1e-9)})
    before = dict(ctrl.params)
    with pytest.raises(ValueError, match=r"mu must be in \[0.01, "):
        ctrl.set_params({"delta": ctrl.ranges["delta"][1], "mu": 1e12})
    assert ctrl.params == before


# The gains and shapes that mean nothing at zero or a denormal (codegen.params: FLOOR)
FLOORED = {"kp", "kd", "kzp", "kzd", "k_att_p", "k_att_d", "k_yaw_p", "k_yaw_d", "a", "b",
           "c", "delta", "tilt_max", "v_max"}


@pytest.mark.parametrize("controller, dim", RUNTIME)
def test_zero_and_denormal_gains_and_shapes_are_refused_at_their_floor(controller, dim):
    """EB_K_ATT_D = 0 flew a vehicle 95.7 km below home and a = 1e-45 into the obstacle,
    both accepted: each floored parameter is refused at 0, at the smallest denormal and
    just under its floor (default / RANGE_FACTOR), the refusal naming the range; the
    floor itself is accepted."""
    ctrl = make_controller(controller, dim)
    floored = FLOORED & set(ctrl.params)
    assert floored >= {"delta"}
    for k in floored:
        low, high = ctrl.ranges[k]
        assert low == pytest.approx(ctrl.params[k] / RANGE_FACTOR)
        for bad in (0.0, 1.4e-45, low * (1 - 1e-9)):
            with pytest.raises(ValueError, match=rf"parameter {k} must be in "
                                                 rf"\[{re.escape(f'{low:g}, {high:g}')}\]"):
                ctrl.set_params({k: bad})
        # an MPC's δ at its floor needs a vehicle small enough for the hard floor under it
        small = ({"r_vehicle": low - ctrl.floor_m}
                 if k == "delta" and controller.startswith("mpc-") else {})
        assert make_controller(controller, dim, {k: low, **small}).params[k] == low


@pytest.mark.parametrize("case", [("static-2d", "cbf-eb"), ("moving-2d", "cbf-cb"),
                                  ("cluttered-3d", "cbf-eb")], ids="/".join)
def test_flights_at_the_floors_stay_clear_of_the_obstacles(case):
    """Each floor is a value that still flies: every floored gain or shape at its floor,
    one at a time, and the boundary's axes and δ at theirs together, collide with
    nothing (measured clearance at least 0.18 m)."""
    sc = scenario.load(case[0])
    ctrl = make_controller(case[1], sc.dim)
    floors = {k: ctrl.ranges[k][0] for k in FLOORED & set(ctrl.params)}
    shape = {k: v for k, v in floors.items() if k in ("a", "b", "c", "delta")}
    for overrides in [{k: v} for k, v in floors.items()] + [shape]:
        assert metrics.collisions(simulate(sc, case[1], overrides=overrides)) == 0, overrides


def test_cli_set_refuses_out_of_range(tmp_path, capsys):
    assert main(["simulate", "--scenario", "moving-2d", "--controller", "cbf-eb",
                 "--set", "mu=1e12", "--out", str(tmp_path)]) == 2
    assert "parameter mu must be in [0.01, 0.5], got 1000000000000" in capsys.readouterr().err
    assert not list(tmp_path.iterdir())


def test_documented_ablations_stay_within_the_ranges():
    """The readings docs/usage.md and docs/deviations.md fly with --set: the paper's filter
    (v_max = 1e9 m/s is eq. 5 without the cap), the literal cascade (tilt_max ≥ π/2)."""
    paper = {"radius_scale": 0, "kappa": 0, "k_escape": 0, "keep_outward": 0, "v_max": 1e9,
             "hard_floor": 0}
    for dim in (2, 3):
        for overrides in (paper | ({"brake_ahead": 0} if dim == 3 else {}), LITERAL[dim],
                          {"tilt_max": 2.0, "mu": 0.2}):
            assert ClosedFormCBF("cbf-eb", dim, overrides).params.items() >= {
                k: float(v) for k, v in overrides.items()}.items()


def test_closed_form_step_refuses_a_non_finite_time_and_flies_its_safe_command():
    ctrl = ClosedFormCBF("cbf-eb", 2)
    ctrl.set_obstacles(np.zeros((0, 2)), np.zeros((0, 2)), np.zeros((0, 2)), np.zeros(0))
    ref = np.array([1.0, -2.0, 0, 0, 0, 0])
    with pytest.raises(NonFiniteInputError, match="time is not finite"):
        ctrl.step(float("nan"), np.zeros(6), lambda t: np.tile(ref, (np.size(t), 1))
                  if np.ndim(t) else ref)
    np.testing.assert_array_equal(ctrl.outputs["u"], [0.0, 0.3 * 9.81])  # level, hover
    assert ctrl.state.counters.refused == 1


def test_more_obstacles_than_slots_are_still_checked():
    """More obstacles than slots are ranked, not refused (deviations: campaign fixes), but
    a non-finite one is refused, named, wherever it sits in the list."""
    ctrl = ClosedFormCBF("cbf-eb", 2)
    n = ctrl.slots + 3
    pos = np.ones((n, 2))
    pos[n - 1, 1] = np.nan
    ctrl.set_obstacles(pos, np.zeros((n, 2)), np.zeros((n, 2)), np.zeros(n))
    with pytest.raises(NonFiniteInputError, match=f"obstacle\\(s\\) \\[{n - 1}\\]"):
        ctrl.step_ref(np.zeros(6), np.zeros(6))


def test_cli_simulate_writes_record_and_json(tmp_path, capsys):
    out, js = tmp_path / "out", tmp_path / "run.json"
    assert main(["simulate", "--scenario", "static-2d", "--controller", "cbf-cb",
                 "--out", str(out), "--json", str(js)]) == 0
    run = json.loads(js.read_text())
    m = run["metrics"]
    for k in ("mae", "mse", "msm", "os", "execution_time_s"):
        assert isinstance(m[k], float)
    assert set(m["decision_time_s"]) >= {"median", "p95", "p99", "max", "mean"}
    assert run["collisions"] == 0
    rows = np.loadtxt(out / "static-2d_cbf-cb.csv", delimiter=",", skiprows=1)
    assert rows.shape[0] == 24001 and (out / "static-2d_cbf-cb.png").stat().st_size > 0
    assert "MAE" in capsys.readouterr().out


def test_cli_reports_errors_without_traceback(tmp_path, capsys):
    p = write(tmp_path, GOOD + "\nbogus = 1\n")
    assert main(["simulate", "--scenario", str(p), "--controller", "cbf-eb",
                 "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert "bogus" in err and "Traceback" not in err
    assert not list(tmp_path.glob("*.csv"))
    assert main(["simulate", "--scenario", "static-2d", "--controller", "cbf-eb",
                 "--set", "mu", "--out", str(tmp_path)]) == 2
    assert "--set expects NAME=NUMBER" in capsys.readouterr().err


def test_generate_refuses_a_file_and_a_folder_it_did_not_write(tmp_path, capsys):
    afile = write(tmp_path, "hello", "afile")
    assert main(["generate", "--out", str(afile)]) == 2
    assert "is not a folder" in capsys.readouterr().err
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "notes.txt").write_text("important")
    assert main(["generate", "--out", str(mine)]) == 2
    assert "neither empty nor an earlier generation" in capsys.readouterr().err
    assert (mine / "notes.txt").read_text() == "important" and len(list(mine.iterdir())) == 1
    assert afile.read_text() == "hello"


def test_simulate_with_an_unusable_out_fails_before_flying(tmp_path, capsys):
    afile = write(tmp_path, "hello", "afile")
    assert main(["simulate", "--scenario", "static-2d", "--controller", "cbf-eb",
                 "--out", str(afile)]) == 2
    err = capsys.readouterr()
    assert "File exists" in err.err and "MAE" not in err.out  # no flight was flown
