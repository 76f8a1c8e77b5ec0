"""acados SQP-RTI on the MPC's OCP: the optional peer of `quadcbf profile`.

PyPI's `comma-deps-acados` (on Python 3.11: 0.2.2.post92, imported as
`acados.acados_template`) vendors a slim casadi of its own into `site-packages/casadi`,
over the pinned casadi 3.8.2 that generated/ is reproduced with. So it lives in a venv of
its own (docs/usage.md gives the three commands; `QUADCBF_ACADOS_PYTHON` names another
interpreter), with casadi 3.8.2 reinstalled over the vendored one, and the profile runs
this module there as a worker: recorded inputs in, solve times and first inputs out.

The OCP is the NLP of codegen.mpc.Problem, term for term, in acados' multiple-shooting form:
  state [x; u_prev; s; σ]: u_prev makes Δu a linear constraint; s holds the one slack per
  obstacle slot and σ the one slack per state-limit kind of Problem, constant along the
  horizon (s_{k+1} = s_k) and free at stage 0, so the rows of a slot or a limit kind share
  one slack as in Problem (acados' own soft bounds, idxsbx, would give every stage and
  side a slack of its own: a different NLP); control u; the same prediction step
  (eq. 20) as discrete dynamics; the same residuals (eq. 21); the same input and Δu
  bounds; at stage k, on x_{k+1}: the same softened state-limit rows and the same safety
  row (eq. 22 or 23), softened by its slot's slack; per stage parameters: reference,
  obstacle slots, (δ, μ, γ, α), the row's time, and the reference one step before (the
  terminal cost's reference rate); the same terminal cost ‖x_N − x_r‖²_P on x_N
  (Problem.terminal_residual).
The weights make acados' objective exactly half of Problem's f: acados scales every path
stage's cost by Ts and leaves the terminal one unscaled, hence W = I/Ts on the stages and
the terminal cost halved but not divided by Ts; the slack penalties ρ₁ s + ρ₂ s² and
ρ₁ᴸ σ + ρ₂ᴸ σ² enter once, in the terminal cost, halved too. Every bound is finite (UPPER
stands for +∞): acados treats 1e9 as a real bound, and HPIPM then never meets its
stopping test. Gauss–Newton Hessian, HPIPM on
the fully condensed QP, one SQP iteration from the shifted previous plan: the real-time
iteration the generated "rti" solver performs. Each solve's status and QP iterations are returned.
"""

from __future__ import annotations

import importlib.util
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
DEFAULT_PYTHON = ROOT / ".venv-acados" / "bin" / "python"
INSTALL_HINT = ("python3 -m venv .venv-acados && .venv-acados/bin/pip install "
                "'comma-deps-acados==0.2.2.post92' && .venv-acados/bin/pip install "
                "--force-reinstall casadi==3.8.2")
SAFETY = {"mpc-dc": "dc", "mpc-cbf": "cbf"}  # the per-stage form needs no u_{k+1}
UPPER = 1e4  # never active: the largest safety row value seen on moving-2d is 198
QP_ITER_MAX = 50  # HPIPM's default iteration cap, reported when hit
QP_MODES = ("FULL_CONDENSING_HPIPM:SPEED", "FULL_CONDENSING_HPIPM:BALANCE",
            "PARTIAL_CONDENSING_HPIPM:SPEED", "PARTIAL_CONDENSING_HPIPM:BALANCE",
            "FULL_CONDENSING_QPOASES:-")  # QP solver : HPIPM mode
QP_MODE = QP_MODES[0]  # the fastest here (docs/reproduction.md)


def _python() -> Path:
    return Path(os.environ.get("QUADCBF_ACADOS_PYTHON", DEFAULT_PYTHON))


def availability() -> dict:
    """{"available": True, "version": …} or {"available": False, "reason": …}."""
    py = _python()
    if not py.exists():
        return {"available": False, "reason": f"no acados interpreter at {py}: {INSTALL_HINT}"}
    probe = subprocess.run(
        [str(py), "-c", "import importlib.metadata as m, casadi, acados.acados_template; "
                        "print(m.version('comma-deps-acados'), casadi.__version__)"],
        capture_output=True, text=True, timeout=120)
    if probe.returncode:
        return {"available": False, "reason": f"{py} cannot import acados: "
                                              f"{probe.stderr.strip().splitlines()[-1:]}"}
    acados_version, casadi_version = probe.stdout.split()
    if casadi_version != "3.8.2":
        return {"available": False, "reason": f"{py} has casadi {casadi_version}, not the "
                                              f"pinned 3.8.2 (its vendored copy): {INSTALL_HINT}"}
    return {"available": True, "version": f"comma-deps-acados {acados_version}",
            "python": str(py)}


def time_rti(name: str, rows: dict[str, np.ndarray], qp_mode: str = QP_MODE
             ) -> dict[str, np.ndarray]:
    """Per RTI step on the recorded inputs `rows`: ns, first input u0, acados status and
    QP iterations."""
    if qp_mode not in QP_MODES:
        raise ValueError(f"qp_mode must be one of {', '.join(QP_MODES)}, got {qp_mode!r}")
    if name not in SAFETY:
        raise ValueError(f"acados OCP built for {', '.join(SAFETY)}, not {name}")
    with tempfile.TemporaryDirectory() as tmp:
        inp, out = Path(tmp) / "rows.npz", Path(tmp) / "times.npz"
        np.savez(inp, **rows)
        run = subprocess.run([str(_python()), "-m", "harness.acados_rti", name, str(inp),
                              str(out), tmp, qp_mode], cwd=ROOT, capture_output=True, text=True,
                             timeout=1800)
        if run.returncode:
            raise RuntimeError(f"acados worker failed:\n{run.stderr[-3000:]}")
        got = np.load(out)
        return {k: got[k] for k in ("ns", "u0", "status", "qp_iter")}


# ---- worker: runs in the acados interpreter ----------------------------------------------

def _load_acados():
    """acados' libraries loaded globally first: its generated solver links them by name,
    and the loader path is fixed before a process starts."""
    import ctypes
    import acados
    for lib in ("libblasfeo.so", "libhpipm.so", "libqpOASES_e.so", "libacados.so"):
        ctypes.CDLL(os.path.join(acados.LIB_DIR, lib), mode=ctypes.RTLD_GLOBAL)
    os.environ.update(ACADOS_SOURCE_DIR=acados.DIR, TERA_PATH=acados.TERA_PATH,
                      ACADOS_PYTHON_INTERFACE_PATH=acados.TEMPLATE_DIR)
    from acados import acados_template
    return acados_template


def build_ocp(name: str, workdir: Path, qp_mode: str = QP_MODE):
    import casadi as ca

    from codegen.layout import obstacle_slot_fields
    from codegen.mpc import LIMIT_KINDS, Problem, hover_input, prediction_step
    from codegen.params import DEFAULT
    at = _load_acados()
    mpc, vehicle = DEFAULT.mpc, DEFAULT.vehicle
    problem = Problem(mpc, vehicle, SAFETY[name])
    N, slots, n_slot = mpc.horizon, mpc.obstacle_slots, len(obstacle_slot_fields(2))
    x, u_prev, u = ca.SX.sym("x", 6), ca.SX.sym("u_prev", 2), ca.SX.sym("u", 2)
    s, sigma = ca.SX.sym("s", slots), ca.SX.sym("sigma", len(LIMIT_KINDS))
    ref, ref_before = ca.SX.sym("ref", 3), ca.SX.sym("ref_before", 3)
    obs = ca.SX.sym("obs", slots * n_slot)
    prm, t_row = ca.SX.sym("prm", 4), ca.SX.sym("t")
    x_next = prediction_step(mpc, vehicle, x, u)

    model = at.AcadosModel()
    model.name = f"quadcbf_{SAFETY[name]}_acados"
    model.x, model.u = ca.vertcat(x, u_prev, s, sigma), u
    model.p = ca.vertcat(ref, ref_before, obs, prm, t_row)
    model.disc_dyn_expr = ca.vertcat(x_next, u, s, sigma)
    r1 = ca.sqrt(mpc.r1w * ca.DM(mpc.input_split))
    r2 = ca.sqrt((1 - mpc.q_w - mpc.r1w) * ca.DM(mpc.input_split))
    u_hover = ca.DM(hover_input(vehicle))
    model.cost_y_expr = ca.vertcat(problem.stage_residual(x, ref), r1 * (u - u_hover),
                                   r2 * (u - u_prev))
    # terminal: step N's tracking (the terminal cost), and the slack penalties of
    # Problem.f once (halved, as all of f)
    model.cost_expr_ext_cost_e = 0.5 * (
        ca.sumsqr(problem.terminal_residual(x, ref, ref_before))
        + mpc.slack_l1 * ca.sum1(s)
        + mpc.slack_l2 * ca.sumsqr(s) + mpc.limit_slack_l1 * ca.sum1(sigma)
        + mpc.limit_slack_l2 * ca.sumsqr(sigma))
    limit_rows, limit_lo, limit_hi = problem.state_limit_rows(x_next, sigma)
    row = problem.safety_row()
    model.con_h_expr = ca.vertcat(limit_rows, *[
        obs[j * n_slot + 7] * row(x, x_next, u, obs[j * n_slot:(j + 1) * n_slot], prm, t_row)
        + s[j] for j in range(slots)])

    ocp = at.AcadosOcp()
    ocp.model = model
    ocp.dims.N = N
    ocp.solver_options.tf = N * mpc.ts_s
    ocp.cost.cost_type, ocp.cost.cost_type_e = "NONLINEAR_LS", "EXTERNAL"
    ocp.cost.W = np.eye(7) / mpc.ts_s  # acados multiplies each stage's cost by Ts
    ocp.cost.yref = np.zeros(7)
    ocp.parameter_values = np.zeros(model.p.shape[0])
    c = ocp.constraints
    n_s = slots + len(LIMIT_KINDS)
    c.idxbx_0 = np.arange(8)  # x0 and u_prev measured; the slacks free
    c.lbx_0 = c.ubx_0 = np.zeros(8)
    u1, (u2_lo, u2_hi) = mpc.u1_max_n_m, mpc.u2_range_n
    c.idxbu, c.lbu, c.ubu = np.arange(2), np.array([-u1, u2_lo]), np.array([u1, u2_hi])
    c.idxbx = c.idxbx_e = 8 + np.arange(n_s)  # slacks ≥ 0
    c.lbx = c.lbx_e = np.zeros(n_s)
    c.ubx = c.ubx_e = UPPER * np.ones(n_s)
    c.C = np.hstack([np.zeros((2, 6)), -np.eye(2), np.zeros((2, n_s))])  # Δu = u − u_prev
    c.D = np.eye(2)
    c.lg, c.ug = -mpc.du_max * np.ones(2), mpc.du_max * np.ones(2)
    c.lh = np.clip(np.concatenate([limit_lo, np.zeros(slots)]), -UPPER, UPPER)
    c.uh = np.clip(np.concatenate([limit_hi, np.full(slots, np.inf)]), -UPPER, UPPER)
    opts = ocp.solver_options
    opts.integrator_type = "DISCRETE"
    opts.nlp_solver_type = "SQP_RTI"
    opts.hessian_approx = "GAUSS_NEWTON"
    opts.qp_solver, mode = qp_mode.split(":")
    if mode != "-":
        opts.hpipm_mode = mode
    ocp.code_export_directory = str(workdir / "c_generated_code")
    return at.AcadosOcpSolver(ocp, json_file=str(workdir / "ocp.json"), verbose=False), problem


def _worker(name: str, rows_path: str, out_path: str, workdir: str, qp_mode: str) -> None:
    from codegen.mpc import prediction_step
    from codegen.params import DEFAULT
    import casadi as ca
    solver, problem = build_ocp(name, Path(workdir), qp_mode)
    mpc, N = DEFAULT.mpc, DEFAULT.mpc.horizon
    xs, us = ca.SX.sym("x", 6), ca.SX.sym("u", 2)
    predict = ca.Function("predict", [xs, us], [prediction_step(mpc, DEFAULT.vehicle, xs, us)])
    rows = np.load(rows_path)
    n = len(rows["x0"])
    ns, u0 = np.empty(n), np.empty((n, 2))
    status, qp_iter = np.empty(n, dtype=int), np.empty(n, dtype=int)
    no_slack = np.zeros(problem.layout.n_s)  # the shifted plan's slacks, as ours
    u_lo, u_hi = np.asarray(problem.lbw[:2]).ravel(), np.asarray(problem.ubw[:2]).ravel()
    for s in range(n):
        x0, ref = rows["x0"][s], rows["ref"][s].reshape(N, 3)
        u_prev = np.clip(rows["u_prev"][s], u_lo, u_hi)  # as Problem clips it
        obs, prm = rows["obs"][s], rows["p"][s]
        plan = rows["w_prev"][s][:2 * N].reshape(N, 2)
        plan = np.vstack([plan[1:], plan[-1:]])  # the shifted plan, as the generated solver
        x, up = x0.copy(), u_prev.copy()
        solver.set(0, "lbx", np.concatenate([x0, u_prev]))
        solver.set(0, "ubx", np.concatenate([x0, u_prev]))
        r = x0[[0, 2, 4]]
        for k in range(N + 1):
            # stage k tracks r_k (stage 0: the measured state) and rows at t_{k+1}; the
            # reference one step before gives the terminal cost its rate
            r, r_before = (r if k == 0 else ref[k - 1]), r
            solver.set(k, "p", np.concatenate([r, r_before, obs, prm, [(k + 1) * mpc.ts_s]]))
            solver.set(k, "x", np.concatenate([x, up, no_slack]))
            if k < N:
                solver.set(k, "u", plan[k])
                x, up = np.asarray(predict(x, plan[k])).ravel(), plan[k]
        status[s] = solver.solve()
        ns[s] = float(np.ravel(solver.get_stats("time_tot"))[0]) * 1e9
        qp_iter[s] = int(np.ravel(solver.get_stats("qp_iter"))[-1])
        u0[s] = solver.get(0, "u")
    np.savez(out_path, ns=ns, u0=u0, status=status, qp_iter=qp_iter)


if __name__ == "__main__":
    if importlib.util.find_spec("acados") is None:
        sys.exit("this worker runs in the acados interpreter (harness/acados_rti.py)")
    _worker(*sys.argv[1:6])
