"""Bad inputs give clear errors naming what is wrong, and leave nothing half-written."""

import json

import numpy as np
import pytest

from harness import scenario
from harness.cli import main
from harness.controllers import ClosedFormCBF, NonFiniteInputError
from harness.scenario import ScenarioError
from harness.simulate import SimulationError, simulate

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
    ("0.05", "mpc-dc", r"duration_s = 0.05 s is less than one control period of mpc-dc"),
    ("0.0004", "cbf-eb", r"less than one control period of cbf-eb"),
    ("1e12", "cbf-eb", r"1e\+15 physics samples, more than one flight holds"),
])
def test_durations_a_flight_cannot_hold_are_refused(tmp_path, duration, controller, match):
    sc = scenario.load(write(tmp_path, GOOD.replace("duration_s = 24.0",
                                                    f"duration_s = {duration}")))
    with pytest.raises(SimulationError, match=match):
        simulate(sc, controller)


def test_bad_parameter_overrides():
    with pytest.raises(ValueError, match="unknown parameter 'kq'"):
        ClosedFormCBF("cbf-eb", 2, {"kq": 1.0})
    with pytest.raises(ValueError, match="mu must be finite and > 0"):
        ClosedFormCBF("cbf-eb", 2, {"mu": 0.0})
    with pytest.raises(ValueError, match="no controller 'cbf-cb' for a 3D"):
        ClosedFormCBF("cbf-cb", 3)
    for bad in (0.4, 2.0):  # a switch read as a gain would be silently on or off
        with pytest.raises(ValueError, match="brake_ahead is a switch, 0 .off. or 1 .on."):
            ClosedFormCBF("cbf-eb", 3, {"brake_ahead": bad})
    assert ClosedFormCBF("cbf-eb", 2, {"keep_outward": 0}).params["keep_outward"] == 0


def test_more_obstacles_than_slots_are_still_checked():
    """More obstacles than slots are ranked, not refused (deviations: campaign fixes), but
    a non-finite one is refused, named, wherever it sits in the list."""
    ctrl = ClosedFormCBF("cbf-eb", 2)
    n = ctrl.slots + 3
    pos = np.ones((n, 2))
    pos[n - 1, 1] = np.nan
    with pytest.raises(NonFiniteInputError, match=f"obstacle\\(s\\) \\[{n - 1}\\]"):
        ctrl.set_obstacles(pos, np.zeros((n, 2)), np.zeros((n, 2)), np.zeros(n))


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
