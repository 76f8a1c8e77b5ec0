"""`quadcbf bench`: decision time of the generated closed-form controllers.

Inputs are recorded from closed-loop runs of the shipped scenarios, so the filter is
active on part of the samples as in flight. Three timings per controller, one run:
(a) the C loop of csrc/timing.c, no Python in the loop; (b) the bare cffi call with
preallocated buffers; (c) the same CasADi Function evaluated by CasADi in Python, the
baseline. Ratios are against (c) and against the paper's 0.3 ms (Table II).
"""

from __future__ import annotations

import time

import numpy as np

from harness import metrics, report, scenario
from harness.controllers import ClosedFormCBF
from harness.simulate import simulate

PAPER_DECISION_S = 3e-4  # Table II, closed form
CASES = (("static-2d", "cbf-eb"), ("static-2d", "cbf-cb"), ("cluttered-3d", "cbf-eb"))


def recorded_inputs(scenario_name: str, controller: str, samples: int) -> dict[str, np.ndarray]:
    """`samples` evenly spaced controller inputs (x, ref, obs, p) from one closed-loop run."""
    sc = scenario.load(scenario_name)
    res = simulate(sc, controller)
    ctrl = ClosedFormCBF(controller, sc.dim)
    idx = np.linspace(0, len(res.t) - 1, samples).astype(int)
    rows = {k: np.empty((samples, len(v))) for k, v in ctrl.fn.inputs.items()}
    for j, i in enumerate(idx):
        ctrl.set_obstacles(*sc.obstacles_at(res.t[i]), sc.obstacle_radii)
        rows["x"][j], rows["ref"][j] = res.state[i], res.ref[i]
        rows["obs"][j], rows["p"][j] = ctrl.fn.inputs["obs"], ctrl.fn.inputs["p"]
    return rows


def _time_cffi(fn, rows, repeat: int) -> np.ndarray:
    out = np.empty(len(rows["x"]))
    for s in range(len(out)):
        for k, buf in fn.inputs.items():
            buf[:] = rows[k][s]
        call = fn.call
        t0 = time.perf_counter_ns()
        for _ in range(repeat):
            call()
        out[s] = (time.perf_counter_ns() - t0) / repeat
    return out


def _time_casadi(casadi_fn, rows, count: int) -> np.ndarray:
    out = np.empty(count)
    for s in range(count):
        args = [rows[k][s] for k in ("x", "ref", "obs", "p")]
        t0 = time.perf_counter_ns()
        casadi_fn(*args)
        out[s] = time.perf_counter_ns() - t0
    return out


def _active_fraction(ctrl, rows) -> float:
    """Fraction of the recorded samples on which the filter is active (D⊥)."""
    act = []
    for s in range(len(rows["x"])):
        out = ctrl.fn.evaluate(**{k: rows[k][s] for k in ctrl.fn.inputs})
        act.append(out["active"][0])
    return float(np.mean(act))


def bench(samples: int = 2000, repeat: int = 200, json_path=None) -> dict:
    from codegen.params import DEFAULT
    from codegen.problems import specs  # the baseline: CasADi's own evaluator
    reference = {s.function.name(): s.function for s in specs(DEFAULT)}
    results = {}
    print(f"{'controller':<16}{'where':<8}{'median':>10}{'p99':>10}{'max':>10}{'mean':>10}"
          f"{'×CasADi':>10}{'×paper':>9}   (ns per call)")
    for sc_name, name in CASES:
        rows = recorded_inputs(sc_name, name, samples)
        dim = scenario.load(sc_name).dim
        ctrl = ClosedFormCBF(name, dim)
        timings = {"c": ctrl.fn.time_in_c(rows, repeat),
                   "cffi": _time_cffi(ctrl.fn, rows, max(1, repeat // 10)),
                   "casadi": _time_casadi(reference[ctrl.fn.name], rows, min(samples, 500))}
        key = f"{name}/{dim}d"
        base = float(np.median(timings["casadi"]))
        results[key] = {"active_fraction": float(_active_fraction(ctrl, rows))}
        for where, ns in timings.items():
            st = metrics.timing_stats(ns * 1e-9)
            st["speedup_vs_casadi"] = base / float(np.median(ns))
            st["speedup_vs_paper"] = PAPER_DECISION_S / st["median"]
            results[key][where] = st
            print(f"{key:<16}{where:<8}{st['median'] * 1e9:>10.1f}{st['p99'] * 1e9:>10.1f}"
                  f"{st['max'] * 1e9:>10.1f}{st['mean'] * 1e9:>10.1f}"
                  f"{st['speedup_vs_casadi']:>10.1f}{st['speedup_vs_paper']:>9.0f}")
        ws = ctrl.fn.meta["work"]
        results[key]["static_workspace_bytes"] = 8 * ws["sz_w"] + 4 * ws["sz_iw"] + \
            8 * (ws["sz_arg"] + ws["sz_res"])
    if json_path:
        report.write_json(results, json_path)
    return results

