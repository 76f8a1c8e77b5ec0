"""`quadcbf profile`: decision times of the generated controllers as a flight computer
sees them, against the paper's Table II, with the alternatives timed in the same run.

Every controller is timed on the inputs it saw in a closed-loop run of a shipped scenario
(states, references, obstacles and, for the MPCs, the warm start), so the filter is active
and the solvers iterate as in flight. Per controller:
  c       the C loop of csrc/timing.c, no Python in the loop;
  cffi    the bare call from Python with preallocated buffers;
  sitl    onboard: the SITL vehicle flying the same scenario in real time, each control
          step's generated call as its QUADCBF_CONTROLLER_STATUS reports it (and the
          whole control step in the controller's task, the control instants it skipped
          because the previous step still ran, and the physics loop's deadline misses);
baselines, in the same run:
  casadi  the same expression evaluated by CasADi in Python (closed form);
  ipopt-c / ipopt   IPOPT as generated C and from Python on the same NLP (MPCs);
  acados  acados SQP-RTI on the identical NLP, when its venv is installed (MPCs).
Ratios are against the paper's Table II and against the in-run baseline. On the same
inputs, the emulated flight-controller targets of harness/embedded.py ("cortex-m7",
"cortex-m4f") give instructions per call, sizes and stack instead of host times.
"""

from __future__ import annotations

import datetime
import os
import platform
import subprocess
import time
from pathlib import Path

import numpy as np
from tqdm import tqdm

from harness import acados_rti, embedded, metrics, onboard, report, scenario
from harness.controllers import NMPC, ClosedFormCBF
from harness.reproduce import PAPER_TABLE_II
from harness.simulate import simulate

PAPER_DECISION_S = {k: v["decision_s"] for k, v in PAPER_TABLE_II.items()}
# (key, scenario, controller, MPC solver)
CASES = (("cbf-eb/2d", "static-2d", "cbf-eb", None), ("cbf-cb/2d", "static-2d", "cbf-cb", None),
         ("cbf-eb/3d", "cluttered-3d", "cbf-eb", None),
         ("mpc-dc/rti", "moving-2d", "mpc-dc", "rti"), ("mpc-dc/sqp", "moving-2d", "mpc-dc", "sqp"),
         ("mpc-cbf/rti", "moving-2d", "mpc-cbf", "rti"),
         ("mpc-cbf/sqp", "moving-2d", "mpc-cbf", "sqp"))
TARGETS = ("host", *embedded.TARGETS)
# Where the closed forms are measured as their whole onboard step over recorded sequences
# (onboard.measure): the Cortex-M7. On the Cortex-M4F, whose single-precision FPU makes
# every double operation a library call (ten times the instructions), the generated
# function alone shows it cannot keep the 1 kHz period.
ONBOARD_TARGETS = ("cortex-m7",)
WHERE = ("c", "cffi", "sitl", "sitl-step", "casadi", "ipopt-c", "ipopt", "acados-rti")
SITL_RECORD_US = 20_000  # 50 Hz position telemetry while profiling: the status is the point
OVERRUNS_LISTED = 10  # overrunning samples named in the markdown; the JSON holds every one
ACADOS_PASSES = 3  # C-loop passes of ours and of every acados configuration, alternating
SLACK_ACTIVE = 1e-9  # our slack above which a step counts as relaxing a constraint
# |Δu₀| (the larger of the torque [N·m] and thrust [N] differences) a fair acados
# configuration keeps where no slack is active: HPIPM's stopping tests alone move it by up
# to about 1e-3
AGREE_MAX = 1e-2


def paper_decision_s(controller: str) -> float:
    """Table II's decision time of a controller ("cbf-eb", "mpc-dc/rti", …)."""
    name = controller.split("/")[0]
    return PAPER_DECISION_S["cbf" if name.startswith("cbf") else name]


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
    """ns per call of a wrapped function (CompiledFunction or an adapter) from Python."""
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
    the QP solver's static workspace (generated/qp_daqp.c) where it links one."""
    ws = fn.meta["work"]
    total = 8 * ws["sz_w"] + 4 * ws["sz_iw"] + 8 * (ws["sz_arg"] + ws["sz_res"])
    if fn.meta["baked"].get("links") == ["daqp"]:
        size, refused = (fn.ffi.new("size_t*") for _ in range(2))
        fn.lib.quadcbf_qp_stats(size, refused)
        total += size[0]
    return int(total)


def machine() -> dict:
    """What the numbers were measured on."""
    cpu = platform.processor() or platform.machine()
    try:
        cpu = next(ln.split(":", 1)[1].strip() for ln in Path("/proc/cpuinfo").read_text()
                   .splitlines() if ln.startswith("model name"))
    except (OSError, StopIteration):
        pass
    cc = subprocess.run(["cc", "--version"], capture_output=True, text=True).stdout
    import casadi
    return {"cpu": cpu, "cores": os.cpu_count(), "os": platform.platform(),
            "python": platform.python_version(), "casadi": casadi.__version__,
            "compiler": cc.splitlines()[0] if cc else "unknown",
            "date": datetime.datetime.now(datetime.timezone.utc).date().isoformat()}


def _stats(seconds, paper_s: float, base_s: float | None) -> dict:
    st = metrics.timing_stats(np.asarray(seconds))
    st["speedup_vs_paper"] = paper_s / st["median"]
    if base_s is not None:
        st["speedup_vs_baseline"] = base_s / st["median"]
    st["samples"] = len(seconds)
    return st


def _sitl(sc_name: str, controller: str, solver: str | None, out: Path) -> dict:
    """The scenario flown by a real-time SITL vehicle; its onboard timings."""
    from harness.fly import fly
    sc = scenario.load(sc_name)
    res, run = fly(sc, controller, out, lockstep=False, solver=solver,
                   record_interval_us=SITL_RECORD_US)
    return {"call_s": res.info["call_s"], "step_s": res.decision_s,
            "deadline_misses": run["sitl"]["deadline_misses"],
            "control_steps": run["sitl"]["vehicle"].get("control_steps"),
            "control_skipped": run["sitl"]["vehicle"].get("control_skipped"),
            "physics_periods": round(sc.duration_s * 1e3)}


def _host_times(fn, name, solver, rows, samples, repeat, reference, acados) -> tuple:
    """ns per call on the host, by where, and the in-run baseline's name."""
    if solver is None:
        return {"c": fn.time_in_c(rows, repeat), "cffi": time_calls(fn, rows, max(
            1, repeat // 10)), "casadi": _time_casadi(reference[fn.name], rows,
                                                      min(samples, 500))}, "casadi"
    times = {"c": fn.time_in_c(rows, 5), "cffi": time_calls(fn, rows, 5),
             "ipopt-c": time_calls(NMPC(name, 2, solver="ipopt-c").fn, rows, 1),
             "ipopt": time_calls(NMPC(name, 2, solver="ipopt").fn, rows, 1)}
    if solver == "rti" and acados["available"]:
        peer = acados_comparison(fn, name, rows)
        times["acados-rti"] = peer.pop("ns")
        acados.setdefault("vs_ours", {})[name] = peer
    return times, "ipopt-c"


def _ours(fn, rows) -> dict[str, np.ndarray]:
    """Our RTI step on every recorded input: first input and largest slack."""
    out = [fn.evaluate(**{k: v[s] for k, v in rows.items()}) for s in range(len(rows["x0"]))]
    return {"u": np.array([o["u"] for o in out]),
            "slack": np.array([max(np.max(o["slack"]), np.max(o["limit_slack"])) for o in out])}


def _spread(d: np.ndarray) -> dict:
    return ({"median": float(np.median(d)), "p90": float(np.percentile(d, 90)),
             "max": float(d.max())} if d.size else {}) | {"samples": int(d.size)}


def acados_agreement(fn, rows, peer: dict, ours: dict | None = None) -> dict:
    """How acados' RTI step compares with ours on the same inputs: |Δu₀| (the largest of
    the two inputs) median/p90/max, over all steps and split by whether a slack of ours is
    active (> SLACK_ACTIVE), its status counts and QP iterations."""
    ours = ours or _ours(fn, rows)
    du0 = np.abs(ours["u"] - peer["u0"]).max(axis=1)
    active = ours["slack"] > SLACK_ACTIVE
    it = peer["qp_iter"]
    return {"du0": _spread(du0), "du0_slack_active": _spread(du0[active]),
            "du0_no_slack": _spread(du0[~active]),
            "status": {int(k): int(v) for k, v in zip(*np.unique(peer["status"],
                                                                 return_counts=True))},
            "qp_iter": {"median": float(np.median(it)), "max": int(it.max()),
                        "at_cap": int((it >= acados_rti.QP_ITER_MAX).sum())},
            "samples": len(du0)}


def fair(a: dict) -> bool:
    """A configuration an acados user would fly: every solve a success, none stopped at
    the QP iteration cap, the first input ours wherever no slack is active."""
    return (set(a["status"]) == {0} and a["qp_iter"]["at_cap"] == 0
            and a["du0_no_slack"].get("max", 0) <= AGREE_MAX)


def acados_comparison(fn, name, rows) -> dict:
    """Every acados configuration of acados_rti.CONFIGS on the recorded inputs: agreement,
    status, QP iterations, and C-loop times in ACADOS_PASSES passes alternating with ours.
    The fastest fair configuration's fields are the top level (its per-step times, the
    median over passes, in "ns"); the others are under "configs"."""
    ours = _ours(fn, rows)
    with acados_rti.Peer(name, rows, acados_rti.CONFIGS) as peer:
        ours_ns, passes = [], []
        for _ in range(ACADOS_PASSES):  # per step the fastest of REPEAT calls, as acados'
            ours_ns.append(np.min([fn.time_in_c(rows, 1) for _ in range(acados_rti.REPEAT)],
                                  axis=0))
            passes.append(peer.time_pass())
        solves = peer.solves
    ours_med = np.array([np.median(t) for t in ours_ns])
    configs, ns = {}, {}
    for c in acados_rti.CONFIGS:
        for p in passes:  # every pass solved as the Python loop did
            if not (np.array_equal(p[c]["u0"], solves[c]["u0"])
                    and np.array_equal(p[c]["status"], solves[c]["status"])):
                raise RuntimeError(f"acados {c.key}: its C loop and Python loop differ")
        ns[c] = np.median([p[c]["solve_ns"] for p in passes], axis=0)
        med = np.array([np.median(p[c]["solve_ns"]) for p in passes])
        ratio = med / ours_med
        configs[c.key] = acados_agreement(fn, rows, solves[c], ours) | {
            "label": label(c),
            "time_s": {"median": float(np.median(med)) * 1e-9,
                       "time_tot_median": float(np.median(solves[c]["time_tot_ns"])) * 1e-9,
                       "set_inputs_median": float(np.median(
                           [p[c]["set_ns"] for p in passes])) * 1e-9},
            "ratio": {"median": float(np.median(ratio)), "min": float(ratio.min()),
                      "max": float(ratio.max()), "passes": ACADOS_PASSES}}
        configs[c.key]["fair"] = fair(configs[c.key])
    candidates = [c for c in acados_rti.CONFIGS if configs[c.key]["fair"]] or list(
        acados_rti.CONFIGS)
    best = min(candidates, key=lambda c: configs[c.key]["time_s"]["median"])
    same = [c for c in candidates if c.formulation == "same"]
    best_same = min(same, key=lambda c: configs[c.key]["time_s"]["median"]) if same else None
    return configs[best.key] | {"config": best.key, "ours_c_median_s": float(
        np.median(ours_med)) * 1e-9, "configs": configs, "ns": ns[best],
        "identical_nlp_config": best_same.key if best_same else None}


def label(c: acados_rti.Config) -> str:
    """A configuration in words, e.g. "identical NLP, PARTIAL_CONDENSING_HPIPM
    (qp_solver_cond_N 3), SPEED_ABS, μ0 100"."""
    words = ["identical NLP" if c.formulation == "same" else "per-stage soft constraints",
             c.qp_solver + (f" (qp_solver_cond_N {c.cond_n})" if c.cond_n else "")]
    if c.hpipm_mode:
        words.append(c.hpipm_mode)
        words.append(f"μ0 {c.mu0:g}" if c.mu0 else "default μ0")
    return ", ".join(words)


def acados_statement(acados: dict) -> str:
    """The one statement of how acados compares, for the printout and profile.md."""
    if not acados["available"]:
        return f"acados: not measured: {acados['reason']}."
    vs = acados.get("vs_ours", {})
    if not vs:
        return "acados: available, no RTI case profiled."
    parts = []
    for name, v in vs.items():
        t, r, d = v["time_s"], v["ratio"], v["du0"]
        config = acados_rti.Config.parse(v["config"])
        where = ""
        a, no = v["du0_slack_active"], v["du0_no_slack"]
        if config.formulation == "soft" and a["samples"]:
            where = (f" (on the {a['samples']} steps where a slack of ours is active, where "
                     f"the NLPs differ: max {a['max']:.1e}; elsewhere max "
                     f"{no.get('max', 0):.1e})")
        elif config.formulation == "soft":
            where = " (no slack of ours active on these steps, where the NLPs would differ)"
        same = v["configs"].get(v.get("identical_nlp_config") or "")
        if config.formulation == "soft" and same:
            st, sr = same["time_s"], same["ratio"]
            where += (f"; the fastest fair identical NLP, {same['label']}: "
                      f"{st['median'] * 1e6:.1f} µs, {sr['median']:.1f}× "
                      f"({sr['min']:.1f}–{sr['max']:.1f}×)")
        parts.append(
            f"{name}: {label(config)}{'' if v['fair'] else ' (no configuration was fair)'}, "
            f"{t['median'] * 1e6:.1f} µs (acados' time_tot from Python "
            f"{t['time_tot_median'] * 1e6:.1f} µs), ours {v['ours_c_median_s'] * 1e6:.1f} µs "
            f"in the same passes: {r['median']:.1f}× ({r['min']:.1f}–{r['max']:.1f}× over "
            f"{r['passes']} passes); first inputs |Δu₀| median {d['median']:.1e}, max "
            f"{d['max']:.1e}{where}")
    return ("acados against our RTI: the fastest fair configuration of harness/acados_rti.py "
            f"(every solve status 0, none at the {acados_rti.QP_ITER_MAX}-iteration QP cap, "
            f"first inputs within {AGREE_MAX:.0e} of ours where no slack is active; |Δu₀| is "
            "the larger of the torque [N·m] and thrust [N] differences); times "
            "are medians over the steps of each step's fastest of "
            f"{acados_rti.REPEAT} solves in C. " + "; ".join(parts)
            + f". Caveats: {acados['version']} is acados {acados_rti.ACADOS_RELEASE}, the "
            "newest installable here, built without DAQP (acados with DAQP, the like-for-like "
            "peer and possibly a faster one, is not compared: docs/usage.md says why), so its "
            "QPs go to HPIPM, an interior-point method with its own stopping tests (in "
            "SPEED_ABS mode on its complementarity measure, its step length and its iteration "
            "cap), where ours are solved by DAQP's active set; both take one Gauss–Newton step "
            "from the same shifted plan. The ratio's range is over the passes of this one run.")


def embedded_targets(targets) -> dict[str, str | None]:
    """Each requested emulator target, with None if it can run here or what to install."""
    missing = embedded.missing_tools()
    return {t: missing for t in targets if t != "host"}


def profile(out: Path = Path("results"), samples: int = 2000, repeat: int = 200,
            sitl: bool = True, targets=TARGETS, json_path: Path | None = None,
            cases=CASES, per_family: int = onboard.PER_FAMILY) -> dict:
    """Time `cases` (all controllers by default) on `targets`: "host" (C loop, cffi, the
    baselines and, with `sitl`, onboard; for the closed forms also their onboard step and
    a flight in C, harness/onboard.py) and the emulated flight-controller cores of
    harness/embedded.py (the MPCs on the Cortex-M7 only; skipped, saying what to install,
    where the toolchain is missing), all on the same recorded inputs. On the Cortex-M7 a
    closed form is measured as its whole onboard step over recorded sequences (the first
    `per_family` of each campaign family and the worst cases: onboard.measure), its
    generated filter alone under "generated"; elsewhere, and for the MPCs until their step
    is in C, the generated function alone."""
    from codegen.params import DEFAULT
    from codegen.problems import specs  # CasADi's own evaluator, the closed-form baseline
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    reference = {s.function.name(): s.function for s in specs(DEFAULT)}
    acados = acados_rti.availability()
    emulated = embedded_targets(targets)
    results: dict = {"machine": machine(), "paper_decision_s": PAPER_DECISION_S,
                     "acados": acados, "controllers": {}, "onboard": {},
                     "embedded": {t: why if why else {} for t, why in emulated.items()}}
    for t, why in emulated.items():
        if why:
            print(f"{t}: not measured: {why}")
    raw: dict[str, dict[str, np.ndarray]] = {}
    for key, sc_name, name, solver in tqdm(cases, desc="profile", unit="controller"):
        dim = scenario.load(sc_name).dim
        ctrl = ClosedFormCBF(name, dim) if solver is None else NMPC(name, dim, solver=solver)
        rows = recorded_inputs(sc_name, name, samples if solver is None else None, solver)
        for t, why in emulated.items():
            if why or (solver is not None and t != "cortex-m7"):
                continue
            alone = embedded.measure(ctrl.fn.name, t, rows, ctrl.period_s, ctrl.fn)
            if solver is None and t in ONBOARD_TARGETS:
                results["embedded"][t][key] = onboard.measure(key, t, per_family) | {
                    "generated": alone}
            else:
                results["embedded"][t][key] = alone
        if "host" not in targets:
            continue
        if solver is None:
            results["onboard"][key] = onboard.host_bench(key, flight=sc_name)
        times, base = _host_times(ctrl.fn, name, solver, rows, samples, repeat, reference,
                                  acados)
        secs = {k: v * 1e-9 for k, v in times.items()}
        entry = {}
        if sitl:
            flown = _sitl(sc_name, name, solver, out / "sitl")
            secs["sitl"], secs["sitl-step"] = flown["call_s"], flown["step_s"]
            entry["sitl_deadline_misses"] = flown["deadline_misses"]
            entry["sitl_physics_periods"] = flown["physics_periods"]
            entry["sitl_control_steps"] = flown["control_steps"]
            entry["sitl_control_skipped"] = flown["control_skipped"]
        paper, b = paper_decision_s(name), float(np.median(secs[base]))
        entry |= {where: _stats(v, paper, b) for where, v in secs.items()}
        entry["baseline"] = base
        entry["static_workspace_bytes"] = workspace_bytes(ctrl.fn)
        results["controllers"][key] = entry
        raw[key] = secs
    _print(results)
    onboard.print_host(results["onboard"])
    embedded.print_table(results["embedded"])
    onboard.print_embedded(results["embedded"])
    onboard.print_targets(results["onboard"], results["embedded"])
    written = [out / "profile.md"]
    if raw:
        plot_cdf(raw, out / "profile_cdf.png")
        written.append(out / "profile_cdf.png")
    (out / "profile.md").write_text(markdown(results))
    if json_path:
        report.write_json(results, json_path)
        written.append(json_path)
    print(f"wrote {', '.join(map(str, written))}")
    return results


def _print(results: dict) -> None:
    print(f"{'controller':<14}{'where':<11}{'median':>10}{'p90':>10}{'p99':>10}{'max':>10}"
          f"{'mean':>10}{'×baseline':>10}{'×paper':>9}   (µs per decision)")
    for key, entry in results["controllers"].items():
        for where, st in entry.items():
            if not isinstance(st, dict):
                continue
            print(f"{key:<14}{where:<11}" + "".join(
                f"{st[q] * 1e6:>10.2f}" for q in ("median", "p90", "p99", "max", "mean"))
                + f"{st['speedup_vs_baseline']:>10.1f}{st['speedup_vs_paper']:>9.0f}")
        if "sitl_deadline_misses" in entry:
            print(f"{key:<14}{'sitl':<11}deadline misses in real time: "
                  f"{entry['sitl_deadline_misses']}, control instants skipped: "
                  f"{entry['sitl_control_skipped']}")
    print(acados_statement(results["acados"]))


def plot_cdf(raw: dict[str, dict[str, np.ndarray]], path: Path) -> None:
    """Empirical CDF of every controller's decision time, one panel per controller."""
    import matplotlib.pyplot as plt
    fig, axes = plt.subplots(2, 4, figsize=(16, 7), sharey=True)
    for ax, (key, secs) in zip(axes.flat, raw.items()):
        for where, s in secs.items():
            x = np.sort(np.asarray(s)) * 1e6
            ax.step(x, np.arange(1, len(x) + 1) / len(x), where="post", label=where,
                    color=f"C{WHERE.index(where)}")  # one colour per timing in every panel
        paper = paper_decision_s(key)
        ax.axvline(paper * 1e6, color="k", ls="--", lw=1, label="paper (Table II)")
        ax.set_xscale("log")
        ax.set_title(key)
        ax.set_xlabel("decision time [µs]")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=7)
    for ax in axes.flat[len(raw):]:
        ax.axis("off")
    axes[0, 0].set_ylabel("fraction of decisions ≤ x")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def _host_markdown(results: dict) -> list[str]:
    """The host timings: Table II beside ours, SITL deadline misses, the acados peer."""
    lines = ["Medians in µs (p99 in parentheses); × = the paper's Table II decision time "
             "over our median. `c`: C timing loop; `cffi`: one call from Python; `sitl`: "
             "the generated call inside the real-time SITL vehicle loop; `sitl-step`: the "
             "whole control step there (Python included).", "",
             "| controller | paper | c | cffi | sitl | sitl-step | × paper (c) | "
             "workspace [B] | baselines (median, p99) |",
             "|---|---|---|---|---|---|---|---|---|"]

    def cell(st):
        return f"{st['median'] * 1e6:.2f} ({st['p99'] * 1e6:.2f})" if st else "—"
    for key, e in results["controllers"].items():
        paper = paper_decision_s(key)
        peers = [f"{w} {cell(e[w])}: c is {e[w]['median'] / e['c']['median']:.0f}× faster"
                 for w in ("casadi", "ipopt-c", "ipopt") if w in e]
        if "acados-rti" in e:  # its ratio: the statement below, on alternating passes
            peers.append(f"acados-rti {cell(e['acados-rti'])}")
        lines.append(f"| {key} | {paper * 1e6:.0f} | {cell(e['c'])} | {cell(e['cffi'])} | "
                     f"{cell(e.get('sitl'))} | {cell(e.get('sitl-step'))} | "
                     f"{e['c']['speedup_vs_paper']:.0f} | {e['static_workspace_bytes']} | "
                     f"{'; '.join(peers)} |")
    misses = [f"{k} {e['sitl_deadline_misses']} of {e['sitl_physics_periods']}"
              for k, e in results["controllers"].items() if "sitl_deadline_misses" in e]
    if misses:
        lines += ["", "Real-time SITL deadline misses (physics periods started more than one "
                  "period late): " + ", ".join(misses) + "."]
    lines += ["", acados_statement(results["acados"])]
    vs = results["acados"].get("vs_ours", {})
    if vs:
        lines += ["", "Every acados configuration (harness/acados_rti.py). C loop: µs, the "
                  "median over the passes of the statement's times; time_tot: acados' own, "
                  "from Python; × ours: over ours in the same pass (median, range); |Δu₀| in "
                  "N against our RTI, and on the steps where a slack of ours is active:", "",
                  "| MPC | configuration | fair | status | QP iterations median / max / at "
                  "cap | \\|Δu₀\\| median / p90 / max | \\|Δu₀\\| with a slack active: "
                  "steps, max | C loop | time_tot | × ours |",
                  "|---|---|---|---|---|---|---|---|---|---|"]
        for name, v in vs.items():
            for key, c in v["configs"].items():
                d, da, it, t, r = (c["du0"], c["du0_slack_active"], c["qp_iter"],
                                   c["time_s"], c["ratio"])
                best = " (the statement's)" if key == v["config"] else ""
                lines.append(
                    f"| {name} | {c['label']}{best} | {'yes' if c['fair'] else 'no'} | "
                    f"{c['status']} | {it['median']:.0f} / {it['max']} / {it['at_cap']} | "
                    f"{d['median']:.1e} / {d['p90']:.1e} / {d['max']:.1e} | "
                    f"{da['samples']}, {da.get('max', 0):.1e} | {t['median'] * 1e6:.1f} | "
                    f"{t['time_tot_median'] * 1e6:.1f} | {r['median']:.1f} "
                    f"({r['min']:.1f}–{r['max']:.1f}) |")
    return lines


def markdown(results: dict) -> str:
    """The report: machine, Table II beside ours, peers, embedded figures."""
    m = results["machine"]
    lines = ["# Decision-time profile (`quadcbf profile`)", "",
             f"Machine: {m['cpu']}, {m['cores']} cores, {m['os']}; Python {m['python']}, "
             f"CasADi {m['casadi']}, {m['compiler']}; {m['date']}."]
    if results["controllers"]:
        lines += ["", *_host_markdown(results)]
    for target, entries in results["embedded"].items():
        lines += ["", f"## {target} (QEMU, `quadcbf profile --target {target}`)", ""]
        if isinstance(entries, str):
            lines.append(f"Not measured: {entries}.")
            continue
        lines += embedded_markdown(target, entries)
    lines += onboard.markdown(results.get("onboard", {}), results["embedded"])
    return "\n".join(lines) + "\n"


def embedded_markdown(target: str, entries: dict) -> list[str]:
    """The emulator table of one target: sizes, stack, instructions, implied time."""
    clock = embedded.TARGETS[target].clock_hz / 1e6
    lines = [f"Freestanding -Os image (harness/embedded.py), outputs compared with the host "
             f"build's on the same recorded inputs. Instructions per call are exact (QEMU "
             f"plugin); the time is what they imply at {clock:.0f} MHz at 2 and 1 "
             f"instructions per cycle, and the margin is the control period less the slowest "
             f"call at 1 per cycle. RAM = .data + .bss + measured stack.", "",
             "| controller | .text [B] | .data [B] | .bss [B] | stack [B] | RAM [B] | "
             "instructions median / p99 / max | slowest call [ms] at 2–1 IPC | margin [ms] | "
             "max abs diff vs host |", "|---|---|---|---|---|---|---|---|---|---|"]
    for key, e in entries.items():
        if e.get("scope") == "onboard":  # the generated function alone, within the step's
            key, e = f"{key} (its generated filter)", e["generated"]
        sizes = f"| {key} | {e['text_B']} | {e['data_B']} | {e['bss_B']} |"
        if "failed" in e:
            f = e["failed"]
            lines.append(f"{sizes} — | — | **failed**: {f['reason']} (input: sample "
                         f"{f['sample']}, in the JSON) | — | — | — |")
            continue
        i, t = e["instructions"], e["implied_s"]
        over = [o["sample"] for o in e["overruns"]]
        shown = ", ".join(map(str, over[:OVERRUNS_LISTED])) + (
            ", …" if len(over) > OVERRUNS_LISTED else "")
        margin = f"{t['1ipc']['margin_s'] * 1e3:.2f}" + (
            f" (**{len(over)} of {e['samples']} calls over the period**: samples "
            f"{shown}, all with their inputs in the JSON)" if over else "")
        lines.append(f"{sizes} {e['stack_B']} | {e['ram_B']} | {i['median']:,.0f} / "
                     f"{i['p99']:,.0f} / {i['max']:,.0f} | {t['2ipc']['max'] * 1e3:.3f}–"
                     f"{t['1ipc']['max'] * 1e3:.3f} | {margin} | {e['max_abs_diff']:.1e}"
                     f"{'' if e['bit_identical'] else ' (not bit-identical)'} |")
    return lines
