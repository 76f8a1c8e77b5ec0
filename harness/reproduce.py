"""`quadcbf reproduce`: the paper's Table I and Figs. 1–4 from our scenarios, with claims."""

from __future__ import annotations

import platform
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from tqdm import tqdm

from harness import report, scenario
from harness.simulate import SimulationError, simulate

PAPER_TABLE_I = {"eb": {"mae": 0.49, "mse": 0.40, "msm": 1.34, "os": 1.34},
                 "cb": {"mae": 0.95, "mse": 1.39, "msm": 2.08, "os": 2.23}}
DELTA_3D_M = 0.15  # the threshold Fig. 4 draws under the 3D clearance
# The paper's cascade taken literally: no tilt limit, and in 3D no attitude-rate
# feed-forward (codegen.attitude explains why both matter). Reported beside our default.
LITERAL = {2: {"tilt_max": 2.0}, 3: {"tilt_max": 2.0, "att_rate_ff": 0.0}}


@dataclass(frozen=True)
class Run:
    key: str
    scenario: str
    controller: str
    overrides: dict | None = None


RUNS = (Run("eb", "static-2d", "cbf-eb"), Run("cb", "static-2d", "cbf-cb"),
        Run("eb3d", "cluttered-3d", "cbf-eb"))


def _claim(text: str, held: bool, evidence: str) -> dict:
    return {"claim": text, "held": bool(held), "evidence": evidence}


def reproduce(out: Path) -> dict:
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    literal = tuple(Run(f"{r.key}-literal", r.scenario, r.controller,
                        LITERAL[scenario.load(r.scenario).dim]) for r in RUNS)
    plan = [(r, 1) for r in RUNS] + [(r, 2) for r in RUNS] + [(r, 1) for r in literal]
    results, checks, literal_out = {}, {}, {}
    with tqdm(total=len(plan), desc="quadcbf reproduce", unit="run") as bar:
        for run, refine in plan:
            bar.set_postfix_str(f"{run.key} (plant step /{refine})")
            try:
                res = simulate(scenario.load(run.scenario), run.controller,
                               overrides=run.overrides, refine=refine)
            except SimulationError as e:
                literal_out[run.key] = {"error": str(e)}
                bar.update()
                continue
            if refine == 2:
                checks[run.key] = float(np.abs(res.position - results[run.key].position).max())
            elif run in literal:
                literal_out[run.key] = report.run_json(res)
            else:
                results[run.key] = res
            bar.update()

    ours = {k: report.run_json(r) for k, r in results.items()}
    m = {k: v["metrics"] for k, v in ours.items()}
    table = {"paper": PAPER_TABLE_I, "ours": {k: {q: m[k][q] for q in ("mae", "mse", "msm", "os")}
                                               for k in ("eb", "cb")}}
    eb3d = m["eb3d"]
    delta3d = results["eb3d"].params["delta"]
    claims = [
        _claim("EB tracks better than CB (lower MAE and MSE)",
               m["eb"]["mae"] < m["cb"]["mae"] and m["eb"]["mse"] < m["cb"]["mse"],
               f"MAE {m['eb']['mae']:.3f} vs {m['cb']['mae']:.3f} m; "
               f"MSE {m['eb']['mse']:.3f} vs {m['cb']['mse']:.3f} m²"),
        _claim("EB keeps a tighter clearance than CB (lower MSM)",
               m["eb"]["msm"] < m["cb"]["msm"],
               f"MSM {m['eb']['msm']:.3f} vs {m['cb']['msm']:.3f} m"),
        _claim(f"3D EB keeps clearance above δ = {DELTA_3D_M} (Fig. 4, metres)",
               eb3d["msm"] > DELTA_3D_M, f"MSM {eb3d['msm']:.3f} m"),
        _claim(f"3D EB keeps the barrier level h1 ≥ δ = {delta3d} (eq. 11)",
               eb3d["h1_min"] >= delta3d, f"min h1 {eb3d['h1_min']:.4f}"),
    ]
    summary = {"table_i": table, "runs": ours, "claims": claims,
               "integration_check_max_position_change_m": checks,
               "paper_literal_cascade": literal_out,
               "machine": {"python": platform.python_version(), "platform": platform.platform(),
                           "processor": platform.processor() or platform.machine()}}
    report.write_json(summary, out / "table1.json")
    (out / "table1.md").write_text(_markdown(summary))
    r = results
    report.plot_trajectories([r["eb"], r["cb"]], out / "fig1_trajectory_eb_cb.png",
                             "Fig. 1 — static-2d: EB and CB vs desired path")
    report.plot_clearance([r["eb"], r["cb"]], out / "fig2_clearance_eb_cb.png",
                          "Fig. 2 — static-2d: minimum clearance")
    report.plot_trajectories([r["eb3d"]], out / "fig3_trajectory_3d.png",
                             "Fig. 3 — cluttered-3d: EB tracking")
    report.plot_clearance([r["eb3d"]], out / "fig4_clearance_3d.png",
                          "Fig. 4 — cluttered-3d: minimum clearance", threshold=DELTA_3D_M)
    return summary


def _markdown(s: dict) -> str:
    t = s["table_i"]
    lines = ["# Table I — elliptical (EB) vs circular (CB) boundary, scenario static-2d", "",
             "| metric | EB ours | EB paper | CB ours | CB paper |", "|---|---|---|---|---|"]
    for q, label in (("mae", "MAE (m)"), ("mse", "MSE (m²)"), ("msm", "MSM (m)"),
                     ("os", "OS (m)")):
        lines.append(f"| {label} | {t['ours']['eb'][q]:.3f} | {t['paper']['eb'][q]:.2f} | "
                     f"{t['ours']['cb'][q]:.3f} | {t['paper']['cb'][q]:.2f} |")
    lines += ["", "MSM is centre distance minus obstacle radius (0.25 m here; the paper's "
              "obstacles are points).", "", "## Claims", ""]
    for c in s["claims"]:
        lines.append(f"- {'held' if c['held'] else 'NOT held'}: {c['claim']} — {c['evidence']}")
    lines += ["", "## Runs", "", "| run | MAE | MSE | MSM | OS | min h1 | max tilt (°) | "
              "collisions | decision median (µs) | execution (s) |", "|---|---|---|---|---|---|---|---|---|---|"]
    for k, v in s["runs"].items():
        m = v["metrics"]
        lines.append(f"| {k} | {m['mae']:.3f} | {m['mse']:.3f} | {m['msm']:.3f} | {m['os']:.3f} | "
                     f"{m['h1_min']:.4f} | {m['max_tilt_deg']:.1f} | {v['collisions']} | "
                     f"{m['decision_time_s']['median'] * 1e6:.2f} | {m['execution_time_s']:.2f} |")
    lines += ["", "Decision time here is one controller call through cffi from Python, "
              "input checks included; `quadcbf bench` times the C alone.", "",
              "## Plant integration check (substep halved)", ""]
    for k, v in s["integration_check_max_position_change_m"].items():
        lines.append(f"- {k}: max position change {v:.2e} m")
    lines += ["", "## The paper's cascade taken literally (no tilt limit; 3D: no rate feed-forward)", ""]
    for k, v in s["paper_literal_cascade"].items():
        if "error" in v:
            lines.append(f"- {k}: {v['error']}")
        else:
            m = v["metrics"]
            lines.append(f"- {k}: MAE {m['mae']:.3g} m, MSM {m['msm']:.3f} m, min h1 "
                         f"{m['h1_min']:.4f}, max tilt {m['max_tilt_deg']:.0f}°, "
                         f"collisions {v['collisions']}")
    mach = s["machine"]
    lines += ["", f"Machine: Python {mach['python']}, {mach['platform']}, {mach['processor']}.", ""]
    return "\n".join(lines)
