"""Converged embedded SQP vs IPOPT on seeded random problems (issue 3 agreement study).

Problems: hover-near states, a level reference ahead, 1–3 obstacles (some moving) that the
vehicle does not already violate. IPOPT runs to convergence (not the paper's 20
iterations) so the comparison is with the NLP's solution. A problem on which IPOPT itself
needs slack (the safety constraints cannot all be met) is labelled infeasible and reported
apart: there the two solvers may legitimately settle on different compromises.
"""

from __future__ import annotations

import numpy as np

from harness.generated import load_manifest

AGREE_U0 = 1e-4  # first-input agreement threshold [N·m, N]


def random_problem(rng, mpc: dict, hover: np.ndarray) -> dict[str, np.ndarray]:
    from codegen.mpc import LIMIT_KINDS
    N, slots = mpc["horizon"], mpc["obstacle_slots"]
    x0 = np.array([0, rng.uniform(-0.5, 0.5), -2, rng.uniform(-0.3, 0.3),
                   rng.uniform(-0.1, 0.1), rng.uniform(-0.05, 0.05)])
    u_prev = hover + rng.uniform(-0.05, 0.05, 2) * [1e-4, 1]
    v = rng.uniform(0.3, 1.0)
    ref = np.concatenate([[v * (k + 1) * mpc["ts_s"], -2, 0] for k in range(N)])
    obs = np.zeros((slots, 8))
    for j in range(rng.integers(1, slots + 1)):
        while True:
            p = np.array([rng.uniform(0.5, 2.5), -2 + rng.uniform(-0.8, 0.8)])
            if np.linalg.norm(p - x0[[0, 2]]) > mpc["delta_m"] + 0.2 + 0.15:
                break
        obs[j] = [*p, *rng.uniform(-0.3, 0.3, 2), 0, 0, 0.2, 1]
    p = np.array([mpc["delta_m"], mpc["mu_s"], mpc["gamma"], mpc["alpha_1_s"],
                  mpc["r_vehicle_m"]])
    w_prev = np.concatenate([np.tile(hover, N), np.zeros(slots + len(LIMIT_KINDS))])
    return {"x0": x0, "u_prev": u_prev, "ref": ref, "obs": obs.ravel(), "p": p,
            "w_prev": w_prev}


def study(kind: str, n: int, seed: int = 3) -> list[dict]:
    """One row per problem: both first inputs, objectives, violations, statuses."""
    from codegen.mpc import Problem, ipopt_nlpsol
    from codegen.params import DEFAULT
    from harness.controllers import hover_input
    from harness.generated import CompiledFunction
    manifest = load_manifest()
    mpc = manifest["parameters"]["mpc"]
    prob = Problem(DEFAULT.mpc, DEFAULT.vehicle, kind)
    ipopt = ipopt_nlpsol(prob, max_iter=500, tol=1e-10)
    sqp = CompiledFunction(manifest["controllers"][f"mpc-{kind.replace('_', '-')}/2d"]["function"])
    names = sqp.meta["baked"]["status"]
    hover = hover_input(manifest)
    lbg, ubg = np.asarray(prob.lbg).ravel(), np.asarray(prob.ubg).ravel()
    rng = np.random.default_rng(seed)
    rows = []
    for i in range(n):
        a = random_problem(rng, mpc, hover)
        out = sqp.evaluate(**a, max_iter=[mpc["sqp_max_iter"]])
        P = np.concatenate([a[k] for k in ("x0", "u_prev", "ref", "obs", "p")])
        sol = ipopt(x0=prob.shifted(a["w_prev"]), p=P, lbx=prob.lbw, ubx=prob.ubw, lbg=lbg,
                    ubg=ubg)
        w = np.asarray(sol["x"]).ravel()
        g = np.asarray(sol["g"]).ravel()
        rows.append({
            "problem": i,
            "du0": float(np.abs(out["u"] - w[:2]).max()),
            "sqp_u0": out["u"].tolist(), "ipopt_u0": w[:2].tolist(),
            "sqp_cost": float(out["cost"][0]), "ipopt_cost": float(sol["f"]),
            "sqp_violation": float(out["violation"][0]),
            "ipopt_violation": float(max((lbg - g).max(), (g - ubg).max(), 0.0)),
            "sqp_status": names[str(int(out["status"][0]))],
            "sqp_iterations": int(out["iterations"][0]),
            "ipopt_status": ipopt.stats()["return_status"],
            "infeasible": bool(w[2 * mpc["horizon"]:][:mpc["obstacle_slots"]].max() > 1e-6),
        })
    return rows


def summarise(rows: list[dict]) -> dict:
    feasible = [r for r in rows if not r["infeasible"]]
    agree = [r for r in feasible if r["du0"] <= AGREE_U0]
    return {"problems": len(rows), "feasible": len(feasible), "agree": len(agree),
            "median_du0": float(np.median([r["du0"] for r in feasible])),
            "max_du0_feasible": float(max(r["du0"] for r in feasible)),
            "disagreements": [r for r in feasible if r["du0"] > AGREE_U0],
            "infeasible": [r for r in rows if r["infeasible"]]}
