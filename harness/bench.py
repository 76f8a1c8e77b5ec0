"""`quadcbf bench`: decision time of the generated controllers, with baselines in the run.

Every controller is timed on the inputs it saw in a closed-loop run of a shipped scenario
(states, references, obstacles and, for the MPCs, the warm start), so the filter is active
and the solvers iterate as in flight. Timings per controller, one run:
  c       the C loop of csrc/timing.c, no Python in the loop;
  cffi    the bare call from Python with preallocated buffers;
  casadi  the same expression evaluated by CasADi in Python (closed form; the baseline);
  ipopt-c / ipopt   IPOPT as generated C and from Python on the same NLP (MPCs; baselines).
Ratios are against the paper's Table II and against the in-run baseline.
"""

from __future__ import annotations

import time

import numpy as np

from harness import metrics, report, scenario
from harness.controllers import NMPC, ClosedFormCBF
from harness.embedded import all_figures, print_figures
from harness.reproduce import PAPER_TABLE_II
from harness.simulate import simulate

PAPER_DECISION_S = {k: v["decision_s"] for k, v in PAPER_TABLE_II.items()}
CLOSED_FORM = (("static-2d", "cbf-eb"), ("static-2d", "cbf-cb"), ("cluttered-3d", "cbf-eb"))
MPCS = ("mpc-dc", "mpc-cbf")
MPC_SCENARIO = "moving-2d"  # three obstacles: the "up to 3"


def recorded_inputs(scenario_name: str, controller: str, samples: int | None = None,
                    solver: str | None = None) -> dict[str, np.ndarray]:
    """The generated-function inputs of every control step of one closed-loop run
    (`samples` evenly spaced ones if given)."""
    res = simulate(scenario.load(scenario_name), controller, solver=solver, record_inputs=True)
    rows = {k[3:]: v for k, v in res.info.items() if k.startswith("in.")}
    if samples:
        idx = np.linspace(0, len(res.decision_s) - 1, samples).astype(int)
        rows = {k: v[idx] for k, v in rows.items()}
    return rows


def time_calls(fn, rows, repeat: int) -> np.ndarray:
    """ns per call of a wrapped function (CompiledFunction or the IPOPT adapter) from Python."""
    out = np.empty(len(next(iter(rows.values()))))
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
    names = casadi_fn.name_in()
    for s in range(count):
        args = [rows[k][s] for k in names]
        t0 = time.perf_counter_ns()
        casadi_fn(*args)
        out[s] = time.perf_counter_ns() - t0
    return out


def workspace_bytes(fn) -> int:
    """Static work memory of a generated function: w, iw and the argument pointers, plus
    the QP solver's arena high-water mark where it has one."""
    ws = fn.meta["work"]
    total = 8 * ws["sz_w"] + 4 * ws["sz_iw"] + 8 * (ws["sz_arg"] + ws["sz_res"])
    if hasattr(fn.lib, "quadcbf_arena_stats"):
        hw, fb, cap = (fn.ffi.new("size_t*") for _ in range(3))
        fn.lib.quadcbf_arena_stats(hw, fb, cap)
        total += hw[0]
    return int(total)


def _row(results: dict, key: str, where: str, ns: np.ndarray, paper_s: float,
         base_ns: float | None) -> None:
    st = metrics.timing_stats(ns * 1e-9)
    st["speedup_vs_paper"] = paper_s / st["median"]
    if base_ns is not None:
        st["speedup_vs_baseline"] = base_ns / float(np.median(ns))
    results.setdefault(key, {})[where] = st
    base = f"{st['speedup_vs_baseline']:>10.1f}" if base_ns is not None else f"{'':>10}"
    print(f"{key:<22}{where:<9}{st['median'] * 1e6:>10.2f}{st['p99'] * 1e6:>10.2f}"
          f"{st['max'] * 1e6:>10.2f}{st['mean'] * 1e6:>10.2f}{base}{st['speedup_vs_paper']:>10.0f}")


def bench(samples: int = 2000, repeat: int = 200, json_path=None) -> dict:
    from codegen.params import DEFAULT
    from codegen.problems import specs  # CasADi's own evaluator, the closed-form baseline
    reference = {s.function.name(): s.function for s in specs(DEFAULT)}
    results: dict = {}
    print(f"{'controller':<22}{'where':<9}{'median':>10}{'p99':>10}{'max':>10}{'mean':>10}"
          f"{'×baseline':>10}{'×paper':>10}   (µs per call)")
    for sc_name, name in CLOSED_FORM:
        rows = recorded_inputs(sc_name, name, samples)
        ctrl = ClosedFormCBF(name, scenario.load(sc_name).dim)
        key = f"{name}/{ctrl.dim}d"
        base = _time_casadi(reference[ctrl.fn.name], rows, min(samples, 500))
        b = float(np.median(base))
        _row(results, key, "c", ctrl.fn.time_in_c(rows, repeat), PAPER_DECISION_S["cbf"], b)
        _row(results, key, "cffi", time_calls(ctrl.fn, rows, max(1, repeat // 10)),
             PAPER_DECISION_S["cbf"], b)
        _row(results, key, "casadi", base, PAPER_DECISION_S["cbf"], b)
        results[key]["filter_active_fraction"] = float(
            np.mean([ctrl.fn.evaluate(**{k: rows[k][s] for k in rows})["active"][0]
                     for s in range(len(rows["x"]))]))
        results[key]["static_workspace_bytes"] = workspace_bytes(ctrl.fn)
    for name in MPCS:
        paper = PAPER_DECISION_S[name]
        ipopt_c = NMPC(name, 2, solver="ipopt-c").fn
        for solver in ("rti", "sqp"):
            rows = recorded_inputs(MPC_SCENARIO, name, solver=solver)
            key = f"{name}/{solver}"
            base = time_calls(ipopt_c, rows, 1)
            b = float(np.median(base))
            fn = NMPC(name, 2, solver=solver).fn
            _row(results, key, "c", fn.time_in_c(rows, 5), paper, b)
            _row(results, key, "cffi", time_calls(fn, rows, 5), paper, b)
            _row(results, key, "ipopt-c", base, paper, b)
            _row(results, key, "ipopt", time_calls(NMPC(name, 2, solver="ipopt").fn, rows, 1),
                 paper, b)
            results[key]["static_workspace_bytes"] = workspace_bytes(fn)
            results[key]["iterations_mean"] = float(np.mean([
                fn.evaluate(**{k: rows[k][s] for k in rows})["iterations"][0]
                for s in range(len(rows["x0"]))]))
    print("static workspace (bytes): " + ", ".join(
        f"{k} {v['static_workspace_bytes']}" for k, v in results.items()))
    results["embedded"] = all_figures()
    print_figures(results["embedded"])
    if json_path:
        report.write_json(results, json_path)
    return results
