"""`quadcbf reproduce`: the paper's Tables I–II and Figs. 1–9 from our scenarios, with the
paper's claims checked against our numbers."""

from __future__ import annotations

import platform
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from tqdm import tqdm

from harness import agreement, report, scenario
from harness.simulate import SimulationError, replay, simulate

PAPER_TABLE_I = {"eb": {"mae": 0.49, "mse": 0.40, "msm": 1.34, "os": 1.34},
                 "cb": {"mae": 0.95, "mse": 1.39, "msm": 2.08, "os": 2.23}}
PAPER_TABLE_II = {"cbf": {"mae": 0.49, "mse": 0.40, "decision_s": 0.0003, "execution_s": 35.504},
                  "mpc-dc": {"mae": 0.26, "mse": 0.13, "decision_s": 0.019, "execution_s": 37.948},
                  "mpc-cbf": {"mae": 0.42, "mse": 0.34, "decision_s": 0.053, "execution_s": 42.876}}
DELTA_3D_M = 0.15  # the threshold Fig. 4 draws under the 3D clearance
DELTA_MPC_M = 0.4  # the clearance of Figs. 6, 8, 9
# The paper's cascade taken literally: no tilt limit, and in 3D no attitude-rate
# feed-forward (codegen.attitude explains why both matter). Reported beside our default.
LITERAL = {2: {"tilt_max": 2.0}, 3: {"tilt_max": 2.0, "att_rate_ff": 0.0}}


@dataclass(frozen=True)
class Run:
    key: str
    scenario: str
    controller: str
    solver: str | None = None
    prediction: str | None = None
    overrides: dict = field(default_factory=dict)
    check_integration: bool = False


RUNS = (
    Run("eb", "static-2d", "cbf-eb", check_integration=True),
    Run("cb", "static-2d", "cbf-cb", check_integration=True),
    Run("eb3d", "cluttered-3d", "cbf-eb", check_integration=True),
    Run("mpc-dc", "static-2d", "mpc-dc", "sqp", check_integration=True),
    Run("mpc-cbf", "static-2d", "mpc-cbf", "sqp", check_integration=True),
    *(Run(f"{c}-{s}", "static-2d", c, s) for c in ("mpc-dc", "mpc-cbf")
      for s in ("rti", "ipopt-c", "ipopt")),
    *(Run(f"{c}-rk4", "static-2d", c, "sqp", "rk4") for c in ("mpc-dc", "mpc-cbf")),
    *(Run(f"moving-{c}", "moving-2d", c) for c in ("cbf-eb", "cbf-cb", "mpc-dc", "mpc-cbf")),
    *(Run(f"moving-{c}-rk4", "moving-2d", c, "sqp", "rk4") for c in ("mpc-dc", "mpc-cbf")),
    *(Run(f"{k}-literal", s, "cbf-eb" if k != "cb" else "cbf-cb",
          overrides=LITERAL[3 if k == "eb3d" else 2])
      for k, s in (("eb", "static-2d"), ("cb", "static-2d"), ("eb3d", "cluttered-3d"))),
)


def _fly(run: Run, refine: int = 1):
    # The step path (one controller call per control period, as onboard): Table II's
    # decision time is the controller's own call, which the generated closed loop, timing
    # controller and plant together per period, does not measure. Same flight bit for bit.
    return simulate(scenario.load(run.scenario), run.controller, overrides=run.overrides or None,
                    solver=run.solver, prediction=run.prediction, refine=refine, fast=False)


def _claim(text: str, held: bool, evidence: str) -> dict:
    return {"claim": text, "held": bool(held), "evidence": evidence}


def reproduce(out: Path) -> dict:
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    res, runs, checks, failed = {}, {}, {}, {}
    work = len(RUNS) + sum(r.check_integration for r in RUNS) + 1
    with tqdm(total=work, desc="quadcbf reproduce", unit="run") as bar:
        for run in RUNS:
            bar.set_postfix_str(run.key)
            try:
                res[run.key] = _fly(run)
                runs[run.key] = report.run_json(res[run.key])
            except SimulationError as e:
                failed[run.key] = str(e)
            bar.update()
            if run.check_integration and run.key in res:
                bar.set_postfix_str(f"{run.key}, plant step halved")
                r = res[run.key]
                checks[run.key] = {
                    "open_loop": float(np.abs(replay(r, 2) - r.position).max()),
                    "closed_loop": float(np.abs(_fly(run, refine=2).position - r.position).max())}
                bar.update()
        bar.set_postfix_str("SQP vs IPOPT agreement")
        agree = {k: agreement.summarise(agreement.study(k, 50)) for k in ("dc", "cbf", "cbf_cont")}
        bar.update()

    m = {k: v["metrics"] for k, v in runs.items()}
    dec = {k: v["decision_time_s"]["median"] for k, v in m.items()}
    mpc_keys = [k for k in m if k.startswith(("mpc-", "moving-mpc-"))]
    summary = {
        "table_i": {"paper": PAPER_TABLE_I, "ours": {k: {q: m[k][q] for q in
                                                         ("mae", "mse", "msm", "os")}
                                                     for k in ("eb", "cb")}},
        "table_ii": {"paper": PAPER_TABLE_II, "ours": {
            name: {"mae": m[k]["mae"], "mse": m[k]["mse"], "decision_s": dec[k],
                   "execution_s": m[k]["execution_time_s"]}
            for name, k in (("cbf", "eb"), ("mpc-dc", "mpc-dc"), ("mpc-cbf", "mpc-cbf"))}},
        "claims": [
            _claim("EB tracks better than CB (lower MAE and MSE)",
                   m["eb"]["mae"] < m["cb"]["mae"] and m["eb"]["mse"] < m["cb"]["mse"],
                   f"MAE {m['eb']['mae']:.3f} vs {m['cb']['mae']:.3f} m; "
                   f"MSE {m['eb']['mse']:.3f} vs {m['cb']['mse']:.3f} m²"),
            _claim("EB keeps a tighter clearance than CB (lower MSM)",
                   m["eb"]["msm"] < m["cb"]["msm"],
                   f"MSM {m['eb']['msm']:.3f} vs {m['cb']['msm']:.3f} m"),
            _claim(f"3D EB keeps clearance above δ = {DELTA_3D_M} (Fig. 4, metres)",
                   m["eb3d"]["msm"] > DELTA_3D_M, f"MSM {m['eb3d']['msm']:.3f} m"),
            _claim("3D EB keeps the barrier level h1 ≥ δ (eq. 11)",
                   m["eb3d"]["h1_min"] >= res["eb3d"].params["delta"],
                   f"min h1 {m['eb3d']['h1_min']:.4f} vs δ {res['eb3d'].params['delta']}"),
            _claim("MPC-DC has the lowest MAE of the three (Table II)",
                   m["mpc-dc"]["mae"] < min(m["eb"]["mae"], m["mpc-cbf"]["mae"]),
                   f"MAE CBF {m['eb']['mae']:.3f}, MPC-DC {m['mpc-dc']['mae']:.3f}, "
                   f"MPC-CBF {m['mpc-cbf']['mae']:.3f} m"),
            _claim("MPC-DC dips under δ = 0.4 m among moving obstacles (Fig. 8)",
                   m["moving-mpc-dc"]["msm"] < DELTA_MPC_M,
                   f"min clearance {m['moving-mpc-dc']['msm']:.3f} m"),
            _claim("MPC-CBF keeps δ = 0.4 m, static (Fig. 6b) and moving (Fig. 9)",
                   min(m["mpc-cbf"]["msm"], m["moving-mpc-cbf"]["msm"]) >= DELTA_MPC_M,
                   f"min clearance static {m['mpc-cbf']['msm']:.3f}, "
                   f"moving {m['moving-mpc-cbf']['msm']:.3f} m"),
            _claim("The closed form decides fastest",
                   dec["eb"] < min(dec[k] for k in mpc_keys),
                   f"median {dec['eb'] * 1e6:.1f} µs vs fastest MPC "
                   f"{min(dec[k] for k in mpc_keys) * 1e6:.1f} µs (through Python)"),
        ],
        "runs": runs, "failed_runs": failed,
        "integration_check_max_position_change_m": checks,
        "agreement": {k: {q: v for q, v in s.items() if q != "infeasible"} | {
            "infeasible_problems": len(s["infeasible"])} for k, s in agree.items()},
        "machine": {"python": platform.python_version(), "platform": platform.platform(),
                    "processor": platform.processor() or platform.machine()},
    }
    report.write_json(summary, out / "tables.json")
    (out / "tables.md").write_text(_markdown(summary))
    _figures(res, out)
    return summary


def _figures(r: dict, out: Path) -> None:
    trj, clr = report.plot_trajectories, report.plot_clearance
    trj([r["eb"], r["cb"]], out / "fig1_trajectory_eb_cb.png",
        "Fig. 1 — static-2d: EB and CB vs desired path")
    clr([r["eb"], r["cb"]], out / "fig2_clearance_eb_cb.png",
        "Fig. 2 — static-2d: minimum clearance")
    trj([r["eb3d"]], out / "fig3_trajectory_3d.png", "Fig. 3 — cluttered-3d: EB tracking")
    clr([r["eb3d"]], out / "fig4_clearance_3d.png", "Fig. 4 — cluttered-3d: minimum clearance",
        threshold=DELTA_3D_M)
    for tag, k in (("a", "mpc-dc"), ("b", "mpc-cbf")):
        trj([r[k]], out / f"fig5{tag}_trajectory_{k}.png", f"Fig. 5{tag} — static-2d: {k}")
        clr([r[k]], out / f"fig6{tag}_clearance_{k}.png",
            f"Fig. 6{tag} — static-2d: {k} minimum clearance", threshold=DELTA_MPC_M)
    trj([r["moving-cbf-eb"], r["moving-cbf-cb"]], out / "fig7_moving_eb_cb.png",
        "Fig. 7 — moving-2d: closed form, EB and CB")
    clr([r["moving-cbf-eb"], r["moving-cbf-cb"]], out / "fig7_moving_eb_cb_clearance.png",
        "Fig. 7 — moving-2d: closed form, minimum clearance")
    for n, k in ((8, "mpc-dc"), (9, "mpc-cbf")):
        trj([r[f"moving-{k}"]], out / f"fig{n}_moving_{k}.png", f"Fig. {n} — moving-2d: {k}")
        clr([r[f"moving-{k}"]], out / f"fig{n}_moving_{k}_clearance.png",
            f"Fig. {n} — moving-2d: {k} minimum clearance", threshold=DELTA_MPC_M)


def _markdown(s: dict) -> str:
    t1, t2 = s["table_i"], s["table_ii"]
    L = ["# Table I — elliptical (EB) vs circular (CB) boundary, scenario static-2d", "",
         "| metric | EB ours | EB paper | CB ours | CB paper |", "|---|---|---|---|---|"]
    for q, label in (("mae", "MAE (m)"), ("mse", "MSE (m²)"), ("msm", "MSM (m)"), ("os", "OS (m)")):
        L.append(f"| {label} | {t1['ours']['eb'][q]:.3f} | {t1['paper']['eb'][q]:.2f} | "
                 f"{t1['ours']['cb'][q]:.3f} | {t1['paper']['cb'][q]:.2f} |")
    L += ["", "# Table II — closed form (EB) vs MPC-DC vs MPC-CBF, scenario static-2d", "",
          "MPCs: generated Gauss–Newton SQP to convergence, Euler prediction.", "",
          "| metric | CBF ours | CBF paper | MPC-DC ours | MPC-DC paper | MPC-CBF ours | "
          "MPC-CBF paper |",
          "|---|---|---|---|---|---|---|"]
    for q, label, f in (("mae", "MAE (m)", ".3f"), ("mse", "MSE (m²)", ".3f"),
                        ("decision_s", "decision time, median (s)", ".2e"),
                        ("execution_s", "execution time (s)", ".2f")):
        cells = [f"{t2['ours'][c][q]:{f}} | {t2['paper'][c][q]:g}"
                 for c in ("cbf", "mpc-dc", "mpc-cbf")]
        L.append(f"| {label} | " + " | ".join(cells) + " |")
    L += ["", "## Claims", ""]
    for c in s["claims"]:
        L.append(f"- {'held' if c['held'] else 'NOT held'}: {c['claim']} — {c['evidence']}")
    L += ["", "## All runs", "", "| run | MAE | MSE | MSM | OS | collisions | fallbacks | "
          "solver status | decision median / p99 (ms) | execution (s) |",
          "|---|---|---|---|---|---|---|---|---|---|"]
    for k, v in s["runs"].items():
        m = v["metrics"]
        d = m["decision_time_s"]
        status = ", ".join(f"{a} {b}" for a, b in m.get("solver_status", {}).items()) or "—"
        L.append(f"| {k} | {m['mae']:.3f} | {m['mse']:.3f} | {m['msm']:.3f} | {m['os']:.3f} | "
                 f"{v['collisions']} | {m.get('fallbacks', '—')} | {status} | "
                 f"{d['median'] * 1e3:.3f} / {d['p99'] * 1e3:.3f} | {m['execution_time_s']:.2f} |")
    for k, e in s["failed_runs"].items():
        L.append(f"| {k} | failed: {e} |||||||||")
    L += ["", "Decision time is one controller call from Python (packing, checks, the cffi "
          "call); `quadcbf profile` times the C alone. `-literal` runs fly the paper's cascade "
          "with no tilt limit (and, in 3D, no attitude-rate feed-forward).", "",
          "## Plant integration check (substep halved)", "",
          "Open loop: the recorded commands flown again with half the substep (integration "
          "error alone). Closed loop: the whole run again with half the substep (includes "
          "how the controller reacts to a 1e-12 difference).", "",
          "| run | open loop (m) | closed loop (m) |", "|---|---|---|"]
    for k, v in s["integration_check_max_position_change_m"].items():
        L.append(f"| {k} | {v['open_loop']:.1e} | {v['closed_loop']:.1e} |")
    L += ["", "## Converged SQP vs IPOPT (50 seeded problems each)", "",
          "| MPC | feasible | agree (\\|Δu₀\\| ≤ 1e-4) | median \\|Δu₀\\| | needing slack |",
          "|---|---|---|---|---|"]
    for k, a in s["agreement"].items():
        L.append(f"| {k} | {a['feasible']} | {a['agree']} | {a['median_du0']:.1e} | "
                 f"{a['infeasible_problems']} |")
        for r in a["disagreements"]:
            L.append(f"|  problem {r['problem']}: \\|Δu₀\\| {r['du0']:.3g}, cost SQP "
                     f"{r['sqp_cost']:.4g} vs IPOPT {r['ipopt_cost']:.4g}, violation "
                     f"{r['sqp_violation']:.1e} vs {r['ipopt_violation']:.1e}, SQP "
                     f"{r['sqp_status']} ||||")
    mach = s["machine"]
    L += ["", f"Machine: Python {mach['python']}, {mach['platform']}, {mach['processor']}.", ""]
    return "\n".join(L)
