"""`quadcbf profile` end to end on one controller: C loop, cffi, onboard SITL, baseline,
report and figure. (The full profile flies seven real-time SITL runs: a user job.)"""

import json
import os

import numpy as np
import pytest

from harness import acados_rti
from harness.controllers import NMPC
from harness.profile import CASES, PAPER_DECISION_S, profile, recorded_inputs


def test_profile_one_controller_end_to_end(tmp_path):
    out = profile(tmp_path, samples=50, repeat=5, json_path=tmp_path / "p.json",
                  cases=[CASES[0]], embedded=False)  # tests/test_embedded.py has those
    entry = out["controllers"]["cbf-eb/2d"]
    for where in ("c", "cffi", "casadi", "sitl", "sitl-step"):
        st = entry[where]
        assert 0 < st["median"] <= st["p90"] <= st["p99"] <= st["max"]
        assert st["speedup_vs_paper"] == pytest.approx(PAPER_DECISION_S["cbf"] / st["median"])
    assert entry["sitl"]["samples"] == 24000  # every control step of the flight, onboard
    assert entry["sitl_physics_periods"] == 24000  # 24 s at 1 kHz
    assert entry["sitl_deadline_misses"] <= entry["sitl_physics_periods"]
    assert entry["static_workspace_bytes"] > 0
    saved = json.loads((tmp_path / "p.json").read_text())
    assert saved["machine"]["cores"] == os.cpu_count()
    report = (tmp_path / "profile.md").read_text()
    assert "| cbf-eb/2d | 300 |" in report and "deadline misses" in report
    assert f"cbf-eb/2d {entry['sitl_deadline_misses']} of 24000" in report
    acados = out["acados"]
    if acados["available"]:
        assert acados["version"].startswith("comma-deps-acados")
    else:  # said why, in the report too
        assert acados["reason"] and f"acados: not measured: {acados['reason']}." in report
    assert (tmp_path / "profile_cdf.png").stat().st_size > 10_000


@pytest.mark.skipif(not acados_rti.availability()["available"],
                    reason="acados extra not installed (docs/usage.md: quadcbf profile)")
@pytest.mark.parametrize("name", ["mpc-dc", "mpc-cbf"])
def test_acados_rti_solves_the_same_ocp(name):
    rows = recorded_inputs("moving-2d", name, samples=40, solver="rti")
    ns, u0 = acados_rti.time_rti(name, rows)
    fn = NMPC(name, 2, solver="rti").fn
    ours = np.array([fn.evaluate(**{k: v[s] for k, v in rows.items()})["w"][:2]
                     for s in range(len(u0))])
    assert (ns > 0).all()
    # one RTI step each, IPM vs active set, per-stage vs per-slot slacks: close, not equal
    assert np.median(np.abs(ours - u0).max(axis=1)) < 1e-2
