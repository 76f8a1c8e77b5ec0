"""`quadcbf profile` end to end on one controller: C loop, cffi, onboard SITL, baseline,
report and figure. (The full profile flies seven real-time SITL runs: a user job.)"""

import dataclasses
import json
import os

import numpy as np
import pytest

from harness import acados_rti
from harness.controllers import NMPC
from harness.profile import (CASES, PAPER_DECISION_S, acados_agreement, embedded_markdown,
                             fair, profile, recorded_inputs)


def test_profile_one_controller_end_to_end(tmp_path):
    out = profile(tmp_path, samples=50, repeat=5, json_path=tmp_path / "p.json",
                  cases=[CASES[0]], targets=("host",))  # tests/test_embedded.py: the rest
    entry = out["controllers"]["cbf-eb/2d"]
    for where in ("c", "cffi", "casadi", "sitl", "sitl-step"):
        st = entry[where]
        assert 0 < st["median"] <= st["p90"] <= st["p99"] <= st["max"]
        assert st["speedup_vs_paper"] == pytest.approx(PAPER_DECISION_S["cbf"] / st["median"])
    # every control instant ran in the controller's task or was skipped while the previous
    # step still ran: the vehicle's own counts over its armed time (≥ the 24 s flight);
    # the ground's samples are the status messages it received of those steps (UDP). How
    # many ran, and how many were skipped, is the machine's load: not asserted
    steps, skipped = entry["sitl_control_steps"], entry["sitl_control_skipped"]
    assert steps + skipped >= 24000 and steps > 0
    assert 0 < entry["sitl"]["samples"] <= min(steps, 24000)
    assert entry["sitl_physics_periods"] == 24000  # 24 s at 1 kHz
    assert entry["sitl_deadline_misses"] <= entry["sitl_physics_periods"]
    assert entry["static_workspace_bytes"] > 0
    assert out["onboard"]["cbf-eb/2d"]["step"]["obstacles"] == 32  # the host bench ran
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
@pytest.mark.parametrize("formulation", acados_rti.FORMULATIONS)
def test_acados_rti_solves_the_same_ocp(name, formulation):
    rows = recorded_inputs("moving-2d", name, samples=40, solver="rti")
    config = dataclasses.replace(acados_rti.DEFAULT, formulation=formulation)
    peer = acados_rti.time_rti(name, rows, config)  # its C loop solved as Python's, or raises
    a = acados_agreement(NMPC(name, 2, solver="rti").fn, rows, peer)
    assert (peer["ns"] > 0).all() and (peer["time_tot_ns"] > 0).all()
    # partial condensing: HPIPM meets its stopping test on every solve (on the fully
    # condensed QP it stalled at the cap on a few)
    assert a["status"] == {0: 40} and a["qp_iter"]["at_cap"] == 0 and fair(a)
    # one Gauss–Newton step from the same point: the same first input up to the QP
    # solvers' stopping tests (HPIPM's interior point stops short of the exact solution,
    # DAQP's active set is exact), on every step for the identical NLP, and where no slack is active for
    # the per-stage soft constraints (fair: within 1e-2); the peer with W = I and per-stage
    # slacks was 4e-4 off at the median
    d = a["du0"] if formulation == "same" else a["du0_no_slack"]
    assert d["median"] < 1e-5 and d["p90"] < 1e-4
    assert formulation == "soft" or d["max"] < 1e-3


def test_acados_configurations_are_named_and_parsed():
    for c in acados_rti.CONFIGS:
        assert acados_rti.Config.parse(c.key) == c
    assert acados_rti.DEFAULT.key == "same/PARTIAL_CONDENSING_HPIPM/3/SPEED_ABS/100"
    with pytest.raises(ValueError):  # condensing horizon without partial condensing
        acados_rti.Config("same", "FULL_CONDENSING_HPIPM", 3, "SPEED", None)


def test_a_missing_toolchain_is_named_and_the_rest_of_the_profile_runs(tmp_path, monkeypatch):
    from harness import cli, embedded
    monkeypatch.setattr(embedded.shutil, "which",
                        lambda tool: None if tool == "qemu-system-arm" else f"/usr/bin/{tool}")
    out = profile(tmp_path, samples=20, repeat=2, sitl=False, cases=[CASES[0]],
                  targets=("host", "cortex-m7"))
    why = out["embedded"]["cortex-m7"]
    assert why == f"qemu-system-arm not installed: {embedded.INSTALL}"
    assert out["controllers"]["cbf-eb/2d"]["c"]["median"] > 0  # the host part still ran
    assert f"Not measured: {why}." in (tmp_path / "profile.md").read_text()
    # asked for explicitly, the emulator part refuses with the same message
    assert cli.main(["profile", "--target", "cortex-m7", "--out", str(tmp_path)]) == 2


def test_embedded_markdown_names_a_few_overruns_not_all():
    entry = {"text_B": 1, "data_B": 1, "bss_B": 1, "stack_B": 1, "ram_B": 3, "samples": 2000,
             "instructions": {"median": 2e5, "p99": 2e5, "max": 2e5},
             "implied_s": {"1ipc": {"max": 1.2e-3, "margin_s": -2e-4}, "2ipc": {"max": 6e-4}},
             "overruns": [{"sample": i} for i in range(2000)], "max_abs_diff": 0.0,
             "bit_identical": True}
    row = embedded_markdown("cortex-m4f", {"cbf-eb/3d": entry})[-1]
    assert "2000 of 2000 calls over the period" in row
    assert "samples 0, 1, 2, 3, 4, 5, 6, 7, 8, 9, …, all with their inputs in the JSON" in row


def test_the_acados_statement_gives_the_identical_nlp_beside_a_soft_headline():
    from harness import acados_rti
    from harness.profile import acados_statement, label
    soft, same = (acados_rti.Config(f, "PARTIAL_CONDENSING_HPIPM", 3, "SPEED_ABS", 100.0)
                  for f in ("soft", "same"))

    def entry(us, ratio):
        spread = {"median": 1e-7, "p90": 1e-6, "max": 1e-4, "samples": 240}
        return {"time_s": {"median": us * 1e-6, "time_tot_median": 2 * us * 1e-6},
                "ratio": {"median": ratio, "min": ratio - 0.5, "max": ratio + 0.5,
                          "passes": 3}, "du0": spread, "du0_no_slack": spread,
                "du0_slack_active": {"samples": 0}, "fair": True}
    configs = {soft.key: entry(190.0, 7.0) | {"label": label(soft)},
               same.key: entry(220.0, 8.0) | {"label": label(same)}}
    vs = configs[soft.key] | {"config": soft.key, "ours_c_median_s": 27e-6,
                              "configs": configs, "identical_nlp_config": same.key}
    text = acados_statement({"available": True, "version": "comma-deps-acados 0.2.2.post92",
                             "vs_ours": {"mpc-dc": vs}})
    assert "mpc-dc: per-stage soft constraints" in text and "7.0× (6.5–7.5×" in text
    assert "the fastest fair identical NLP, identical NLP" in text and "8.0× (7.5–8.5×)" in text
    assert text.count("Caveats") == 1


def test_a_step_sequence_is_encoded_as_the_changes_of_its_leaves():
    """The step driver's records (harness/target/step_driver.c) rebuild every recorded
    input exactly: init, the parameters, then each step's changed leaves."""
    from harness import embedded, onboard
    sc = onboard.crowded(2).model_copy(update={"duration_s": 0.25})
    seq, _ = onboard.record(sc, "cbf-cb")
    ffi, _, _ = onboard._model("cbf-cb/2d")
    leaves = embedded.struct_leaves(ffi, "quadcbf_cbf_in")
    assert len(leaves) == sum(1 for lf in leaves if lf.kind == embedded.LEAF_REAL) + 1
    seq.params = [(12, 0.2)]  # a parameter set after init (r_vehicle), as any flight's
    r = np.frombuffer(embedded.encode(seq, leaves), "<f8")
    now, steps, k = np.zeros(len(leaves)), [], 0
    while k < len(r):
        kind, n = int(r[k]), int(r[k + 1])
        body, k = r[k + 2:k + 2 + n], k + 2 + n
        if kind == embedded.INIT_RECORD:
            assert n == 0
        elif kind == embedded.PARAM_RECORD:
            assert [tuple(p) for p in body.reshape(-1, 2)] == [(i, v) for i, v in seq.params]
        else:
            j = 0
            while j < n:
                first, count = int(body[j]), int(body[j + 1])
                now[first:first + count] = body[j + 2:j + 2 + count]
                j += 2 + count
            steps.append(now.copy())
    want = embedded.leaf_values(leaves, seq.inputs)
    np.testing.assert_array_equal(np.array(steps).view(np.int64), want.view(np.int64))
    assert len(r) < 0.2 * want.size  # the obstacles and the window sent once, not per step


def test_the_onboard_host_bench_times_the_step_and_a_fast_flight():
    from harness import onboard
    b = onboard.host_bench("cbf-eb/2d", passes=1, repeats=1)
    st, f = b["step"], b["flight"]
    assert st["obstacles"] == 32 and st["steps"] > 1000
    for k in ("step_s", "filter_alone_s"):
        assert 0 < st[k]["median"] <= st[k]["p99"] <= st[k]["max"]
    assert st["ratio_median"] == pytest.approx(st["step_s"]["median"]
                                               / st["filter_alone_s"]["median"])
    assert f["same_flight"] and f["periods"] == 24000 and 0 < f["fast_loop_s"] < f["step_path_s"]
    assert [t["what"] for t in b["targets"]] == ["the step with 32 obstacles, median",
                                                 "a 24 s flight through the fast path"]
