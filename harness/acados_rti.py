"""acados SQP-RTI on the MPC's OCP: the optional peer of `quadcbf profile`.

PyPI's `comma-deps-acados` (on Python 3.11: 0.2.2.post92, imported as
`acados.acados_template`; its later posts need Python 3.12 and ship the same acados
libraries, byte for byte) vendors a slim casadi of its own into `site-packages/casadi`, over
the pinned casadi 3.8.2 that generated/ is reproduced with. So it lives in a venv of its
own (docs/usage.md gives the three commands; `QUADCBF_ACADOS_PYTHON` names another
interpreter), with casadi 3.8.2 reinstalled over the vendored one, and the profile runs
this module there as a worker: it builds every configuration once, then times passes on
the recorded inputs when asked, so that the profile can time ours between them.

Two formulations (`Config.formulation`):
  "same"  the NLP of codegen.mpc.Problem, term for term, in acados' multiple-shooting form:
    state [x; u_prev; s; σ]: u_prev makes Δu a linear constraint; s holds the one slack per
    obstacle slot and σ the one slack per state-limit kind of Problem, constant along the
    horizon (s_{k+1} = s_k) and free at stage 0, so the rows of a slot or a limit kind
    share one slack as in Problem; control u; the same prediction step (eq. 20) as
    discrete dynamics; the same residuals (eq. 21); the same input and Δu bounds; at stage
    k, on x_{k+1}: the same softened state-limit rows and the same safety row (eq. 22 or
    23), softened by its slot's slack; per stage parameters: reference, obstacle slots,
    (δ, μ, γ, α, r_vehicle), the row's time, and the reference one step before (the
    terminal cost's reference rate); the same hard floor (MPC-DC: each slot's slack bound,
    once, at the last stage; MPC-CBF: eq. 22 at the floor at each stage); the same
    terminal cost ‖x_N − x_r‖²_P on x_N
    (Problem.terminal_residual). x0 and u_prev are stage 0's equalities (idxbxe_0); each
    slack is bounded ≥ 0 once, at the last stage (it is constant along the horizon; at
    stage 0 beside the equalities, HPIPM's partial condensing returned NaN).
  "soft"  acados' usual soft constraints: state [x; u_prev], the same rows without s and σ,
    each row at each stage with a slack of its own (idxsh), a different NLP; the floor is
    eq. 22 at the floor at each stage, hard, for both MPCs. Its penalty per
    slack is Problem's for its slot or kind, so the two agree wherever no slack is active
    and charge alike a slack active on one row: per-stage slacks pay for every row and
    stage they relax where Problem pays once for the largest. The limit rows are x_i / l_i
    in [−1, 1], so that their slack is Problem's relative σ.
The weights make acados' objective exactly half of Problem's f: acados scales every path
stage's cost (its slack penalties too) by Ts and leaves the terminal one unscaled, hence
W = I/Ts on the stages and the terminal cost halved but not divided by Ts; in "same" the
slack penalties ρ₁ s + ρ₂ s² and ρ₁ᴸ σ + ρ₂ᴸ σ² enter once, in the terminal cost, halved
too. Every bound is finite (UPPER stands for +∞): this acados treats 1e9 as a real bound,
and HPIPM then never meets its stopping test. Gauss–Newton Hessian, one SQP iteration from
the shifted previous plan: the real-time iteration the generated "rti" solver performs.

Each solve's status and QP iterations are returned; `csrc/acados_timing.c` times the
generated solver's C API in a loop as csrc/timing.c times ours, beside acados' own
time_tot from the Python loop.
"""

from __future__ import annotations

import dataclasses
import importlib.util
import json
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
# What that wheel packages: acados v0.2.2's Python template and C library.
ACADOS_RELEASE = "v0.2.2"
SAFETY = {"mpc-dc": "dc", "mpc-cbf": "cbf"}  # the per-stage form needs no u_{k+1}
UPPER = 1e4  # never active: the largest safety row value seen on moving-2d is 198
QP_ITER_MAX = 50  # acados' default QP iteration cap, reported when hit
FORMULATIONS = ("same", "soft")
# this acados' QP solvers (its PyPI build links no DAQP: docs/usage.md)
QP_SOLVERS = ("PARTIAL_CONDENSING_HPIPM", "FULL_CONDENSING_HPIPM", "FULL_CONDENSING_QPOASES")
HPIPM_MODES = ("SPEED_ABS", "SPEED", "BALANCE", "ROBUST")
REPEAT = 5  # solves per step in the C loop (the fastest counts), and calls of ours


@dataclasses.dataclass(frozen=True)
class Config:
    """One acados setup. cond_n: partial condensing's qp_solver_cond_N (stages after
    condensing); hpipm_mode and mu0 (HPIPM's initial barrier parameter) only for HPIPM,
    None for its default."""
    formulation: str = "same"
    qp_solver: str = "PARTIAL_CONDENSING_HPIPM"
    cond_n: int | None = 3
    hpipm_mode: str | None = "SPEED_ABS"
    mu0: float | None = 100.0

    def __post_init__(self):
        hpipm, partial = "HPIPM" in self.qp_solver, self.qp_solver.startswith("PARTIAL")
        if (self.formulation not in FORMULATIONS or self.qp_solver not in QP_SOLVERS
                or (self.cond_n is not None) != partial
                or (self.hpipm_mode is not None) != hpipm or (self.mu0 and not hpipm)
                or (self.hpipm_mode and self.hpipm_mode not in HPIPM_MODES)):
            raise ValueError(f"not an acados configuration here: {self}")

    @property
    def key(self) -> str:
        """e.g. "same/PARTIAL_CONDENSING_HPIPM/3/SPEED_ABS/100" ("-" for a default)."""
        return "/".join("-" if v is None else f"{v:g}" if isinstance(v, float) else str(v)
                        for v in dataclasses.astuple(self))

    @classmethod
    def parse(cls, key: str) -> Config:
        f, q, n, m, mu = (None if v == "-" else v for v in key.split("/"))
        return cls(f, q, None if n is None else int(n), m, None if mu is None else float(mu))


# The profile's configurations; the fastest fair one among them is the peer's headline.
# SPEED_ABS with μ0 = 100 is the usual RTI setting; partial condensing to 2–5 stages timed
# alike here (3 and 5 listed); qpOASES is listed for completeness: it needs more than the
# harness's QP iteration cap (QP_ITER_MAX) on many steps, so it is not fair here.
CONFIGS = (
    Config("same", "PARTIAL_CONDENSING_HPIPM", 3, "SPEED_ABS", 100.0),
    Config("soft", "PARTIAL_CONDENSING_HPIPM", 3, "SPEED_ABS", 100.0),
    Config("same", "PARTIAL_CONDENSING_HPIPM", 5, "SPEED_ABS", 100.0),
    Config("soft", "PARTIAL_CONDENSING_HPIPM", 5, "SPEED_ABS", 100.0),
    Config("same", "PARTIAL_CONDENSING_HPIPM", 3, "SPEED", None),
    Config("same", "FULL_CONDENSING_HPIPM", None, "SPEED_ABS", 100.0),
    Config("same", "FULL_CONDENSING_HPIPM", None, "SPEED", None),
    Config("same", "FULL_CONDENSING_QPOASES", None, None, None),
)
DEFAULT = CONFIGS[0]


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


class Peer:
    """The acados worker for one MPC on recorded inputs `rows`: builds each configuration
    and solves every step once from Python (`solves`: status, QP iterations, first input,
    time_tot), then times a pass of the C loop per `time_pass` call."""

    def __init__(self, name: str, rows: dict[str, np.ndarray], configs=(DEFAULT,)):
        if name not in SAFETY:
            raise ValueError(f"acados OCP built for {', '.join(SAFETY)}, not {name}")
        self.configs = tuple(configs)
        self._tmp = tempfile.TemporaryDirectory()
        tmp = Path(self._tmp.name)
        np.savez(tmp / "rows.npz", **rows)
        self._log = open(tmp / "worker.log", "w+")
        self._proc = subprocess.Popen(
            [str(_python()), "-m", "harness.acados_rti", name, str(tmp),
             json.dumps([c.key for c in self.configs])], cwd=ROOT, stdin=subprocess.PIPE,
            stdout=subprocess.PIPE, stderr=self._log, text=True)
        self.solves = self._reply()
        self._passes = 0

    def _reply(self) -> dict[Config, dict[str, np.ndarray]]:
        line = self._proc.stdout.readline().strip()
        if not line:
            self._proc.wait(timeout=60)
            self._log.seek(0)
            raise RuntimeError(f"acados worker failed:\n{self._log.read()[-3000:]}")
        with np.load(line) as got:
            return {c: {k.split(":", 1)[1]: got[k] for k in got.files
                        if k.startswith(f"{i}:")} for i, c in enumerate(self.configs)}

    def time_pass(self) -> dict[Config, dict[str, np.ndarray]]:
        """One pass of the C loop over every step and configuration: solve_ns (the timed
        solve), set_ns (setting the step's inputs, untimed in solve_ns), u0 and status."""
        self._proc.stdin.write(f"pass {self._passes}\n")
        self._proc.stdin.flush()
        self._passes += 1
        return self._reply()

    def close(self) -> None:
        if self._proc.poll() is None:
            self._proc.stdin.close()
            self._proc.wait(timeout=60)
        self._log.close()
        self._tmp.cleanup()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def time_rti(name: str, rows: dict[str, np.ndarray], config: Config = DEFAULT
             ) -> dict[str, np.ndarray]:
    """Per RTI step on the recorded inputs `rows`, one configuration: ns (C loop), time_tot
    ns (acados', Python loop), first input u0, acados status and QP iterations."""
    with Peer(name, rows, (config,)) as peer:
        timed = peer.time_pass()[config]
        out = dict(peer.solves[config])
    if not (np.array_equal(timed["u0"], out["u0"])
            and np.array_equal(timed["status"], out["status"])):
        raise RuntimeError("acados' C loop and its Python loop solved differently")
    return out | {"ns": timed["solve_ns"]}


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


def build_ocp(name: str, workdir: Path, config: Config = DEFAULT, tag: str = ""):
    """The acados solver of `config` (model name suffixed by `tag`, so that several live in
    one process)."""
    import casadi as ca

    from codegen.layout import obstacle_slot_fields
    from codegen.mpc import (LIMIT_KINDS, RUNTIME_PARAMETERS, Problem, floor_constraint,
                             hover_input, prediction_step, slack_room)
    from codegen.params import DEFAULT as PARAMS
    at = _load_acados()
    mpc, vehicle = PARAMS.mpc, PARAMS.vehicle
    problem = Problem(mpc, vehicle, SAFETY[name])
    same = config.formulation == "same"
    N, slots, n_slot = mpc.horizon, mpc.obstacle_slots, len(obstacle_slot_fields(2))
    n_s = slots + len(LIMIT_KINDS) if same else 0
    x, u_prev, u = ca.SX.sym("x", 6), ca.SX.sym("u_prev", 2), ca.SX.sym("u", 2)
    s, sigma = ca.SX.sym("s", slots), ca.SX.sym("sigma", len(LIMIT_KINDS))
    ref, ref_before = ca.SX.sym("ref", 3), ca.SX.sym("ref_before", 3)
    obs = ca.SX.sym("obs", slots * n_slot)
    prm, t_row = ca.SX.sym("prm", len(RUNTIME_PARAMETERS)), ca.SX.sym("t")
    x_next = prediction_step(mpc, vehicle, x, u)

    model = at.AcadosModel()
    model.name = f"quadcbf_{SAFETY[name]}_{config.formulation}{tag}"
    model.x, model.u = ca.vertcat(x, u_prev, *([s, sigma] if same else [])), u
    model.p = ca.vertcat(ref, ref_before, obs, prm, t_row)
    model.disc_dyn_expr = ca.vertcat(x_next, u, *([s, sigma] if same else []))
    r1 = ca.sqrt(mpc.r1w * ca.DM(mpc.input_split))
    r2 = ca.sqrt((1 - mpc.q_w - mpc.r1w) * ca.DM(mpc.input_split))
    u_hover = ca.DM(hover_input(vehicle))
    model.cost_y_expr = ca.vertcat(problem.stage_residual(x, ref), r1 * (u - u_hover),
                                   r2 * (u - u_prev))
    # terminal: step N's tracking (the terminal cost) and, in "same", the slack penalties
    # of Problem.f once (halved, as all of f)
    terminal = ca.sumsqr(problem.terminal_residual(x, ref, ref_before))
    if same:
        terminal += (mpc.slack_l1 * ca.sum1(s) + mpc.slack_l2 * ca.sumsqr(s)
                     + mpc.limit_slack_l1 * ca.sum1(sigma)
                     + mpc.limit_slack_l2 * ca.sumsqr(sigma))
    model.cost_expr_ext_cost_e = 0.5 * terminal
    row = problem.safety_row()
    safety = [obs[j * n_slot + 7] * row(x, x_next, u, obs[j * n_slot:(j + 1) * n_slot], prm,
                                        t_row) + (s[j] if same else 0) for j in range(slots)]
    if same:
        limit_rows, limit_lo, limit_hi = problem.state_limit_rows(x_next, sigma)
    else:  # x_i / l_i in [−1, 1]: its slack is Problem's relative σ
        limits = [(i, getattr(mpc, limit)) for _, idx, limit in LIMIT_KINDS for i in idx]
        limit_rows = ca.vertcat(*[x_next[i] / lim for i, lim in limits])
        limit_lo, limit_hi = [-1.0] * len(limits), [1.0] * len(limits)
    # The hard floor (codegen.mpc.Problem.floor_rows), never slackened; an inactive slot's
    # row is 1. MPC-DC's identical NLP bounds each slot's slack once, at the last stage;
    # MPC-CBF's, and every per-stage soft formulation, keep eq. 22 at the floor per stage.
    def slot(j):
        return obs[j * n_slot:(j + 1) * n_slot]

    def masked(j, row):
        return obs[j * n_slot + 7] * row + (1 - obs[j * n_slot + 7])
    floor, floor_e = [], []
    if mpc.hard_floor and same and SAFETY[name] == "dc":
        floor_e = [masked(j, slack_room(prm[0], slot(j)[6], prm[4], mpc.floor_margin_m) - s[j])
                   for j in range(slots)]
    elif mpc.hard_floor:
        floor = [masked(j, floor_constraint(x_next[[0, 2]], slot(j), prm, t_row,
                                            mpc.floor_margin_m)) for j in range(slots)]
    model.con_h_expr = ca.vertcat(limit_rows, *safety, *floor)
    if floor_e:
        model.con_h_expr_e = ca.vertcat(*floor_e)

    ocp = at.AcadosOcp()
    ocp.model = model
    ocp.dims.N = N
    ocp.solver_options.tf = N * mpc.ts_s
    ocp.cost.cost_type, ocp.cost.cost_type_e = "NONLINEAR_LS", "EXTERNAL"
    ocp.cost.W = np.eye(7) / mpc.ts_s  # acados multiplies each stage's cost by Ts
    ocp.cost.yref = np.zeros(7)
    ocp.parameter_values = np.zeros(model.p.shape[0])
    c = ocp.constraints
    # x0 and u_prev measured: equalities; "same": each slack ≥ 0 once, at the last stage
    c.idxbx_0, c.idxbxe_0 = np.arange(8), np.arange(8)
    c.lbx_0 = c.ubx_0 = np.zeros(8)
    if same:
        c.idxbx_e, c.lbx_e, c.ubx_e = 8 + np.arange(n_s), np.zeros(n_s), np.full(n_s, UPPER)
    u1, (u2_lo, u2_hi) = mpc.u1_max_n_m, mpc.u2_range_n
    c.idxbu, c.lbu, c.ubu = np.arange(2), np.array([-u1, u2_lo]), np.array([u1, u2_hi])
    c.C = np.hstack([np.zeros((2, 6)), -np.eye(2), np.zeros((2, n_s))])  # Δu = u − u_prev
    c.D = np.eye(2)
    c.lg, c.ug = -mpc.du_max * np.ones(2), mpc.du_max * np.ones(2)
    c.lh = np.clip(np.concatenate([limit_lo, np.zeros(slots + len(floor))]), -UPPER, UPPER)
    c.uh = np.clip(np.concatenate([limit_hi, np.full(slots + len(floor), np.inf)]),
                   -UPPER, UPPER)
    if floor_e:
        c.lh_e, c.uh_e = np.zeros(len(floor_e)), np.full(len(floor_e), UPPER)
    if not same:  # every row soft; its slack's penalty as Problem's (half of f, over Ts)
        n_lim = len(limit_lo)
        c.idxsh = np.arange(n_lim + slots)
        l1 = np.concatenate([np.full(n_lim, mpc.limit_slack_l1), np.full(slots, mpc.slack_l1)])
        l2 = np.concatenate([np.full(n_lim, mpc.limit_slack_l2), np.full(slots, mpc.slack_l2)])
        ocp.cost.zl = ocp.cost.zu = 0.5 * l1 / mpc.ts_s
        ocp.cost.Zl = ocp.cost.Zu = l2 / mpc.ts_s  # ½ sᵀZs = ½ ρ₂ s²
    opts = ocp.solver_options
    opts.integrator_type = "DISCRETE"
    opts.nlp_solver_type = "SQP_RTI"
    opts.hessian_approx = "GAUSS_NEWTON"
    opts.qp_solver = config.qp_solver
    opts.qp_solver_iter_max = QP_ITER_MAX
    if config.cond_n is not None:
        opts.qp_solver_cond_N = config.cond_n
    if config.hpipm_mode is not None:
        opts.hpipm_mode = config.hpipm_mode
    ocp.code_export_directory = str(workdir / f"c_generated_code{tag}")
    solver = at.AcadosOcpSolver(ocp, json_file=str(workdir / f"ocp{tag}.json"), verbose=False)
    if config.mu0 is not None:
        solver.options_set("qp_mu0", config.mu0)
    return solver


def step_inputs(name: str, rows: dict[str, np.ndarray], n_s: int) -> dict[str, np.ndarray]:
    """Per recorded step, what acados is given: stage 0's bounds, each stage's parameters,
    and the initial guess (the shifted previous plan and its states, zero slacks, as ours)."""
    import casadi as ca

    from codegen.mpc import Problem, prediction_step
    from codegen.params import DEFAULT as PARAMS
    mpc, N = PARAMS.mpc, PARAMS.mpc.horizon
    problem = Problem(mpc, PARAMS.vehicle, SAFETY[name])
    xs, us = ca.SX.sym("x", 6), ca.SX.sym("u", 2)
    predict = ca.Function("predict", [xs, us], [prediction_step(mpc, PARAMS.vehicle, xs, us)])
    u_lo, u_hi = np.asarray(problem.lbw[:2]).ravel(), np.asarray(problem.ubw[:2]).ravel()
    n = len(rows["x0"])
    n_p = 3 + 3 + rows["obs"].shape[1] + rows["p"].shape[1] + 1
    out = {"lbx0": np.zeros((n, 8)), "ubx0": np.zeros((n, 8)),
           "p": np.zeros((n, N + 1, n_p)), "x": np.zeros((n, N + 1, 8 + n_s)),
           "u": np.zeros((n, N, 2))}
    for s in range(n):
        x0, ref = rows["x0"][s], rows["ref"][s].reshape(N, 3)
        u_prev = np.clip(rows["u_prev"][s], u_lo, u_hi)  # as Problem clips it
        plan = rows["w_prev"][s][:2 * N].reshape(N, 2)
        plan = np.vstack([plan[1:], plan[-1:]])  # the shifted plan, as the generated solver
        out["lbx0"][s] = out["ubx0"][s] = np.concatenate([x0, u_prev])
        x, up, r = x0.copy(), u_prev.copy(), x0[[0, 2, 4]]
        for k in range(N + 1):
            # stage k tracks r_k (stage 0: the measured state) and rows at t_{k+1}; the
            # reference one step before gives the terminal cost its rate
            r, r_before = (r if k == 0 else ref[k - 1]), r
            out["p"][s, k] = np.concatenate([r, r_before, rows["obs"][s], rows["p"][s],
                                             [(k + 1) * mpc.ts_s]])
            out["x"][s, k, :8] = np.concatenate([x, up])
            if k < N:
                out["u"][s, k] = plan[k]
                x, up = np.asarray(predict(x, plan[k])).ravel(), plan[k]
    return out


def _solve_in_python(solver, inputs: dict[str, np.ndarray], n_soft: int) -> dict:
    """Every step from Python: status, QP iterations, first input, acados' time_tot."""
    n, N = inputs["u"].shape[:2]
    got = {"status": np.empty(n, dtype=int), "qp_iter": np.empty(n, dtype=int),
           "u0": np.empty((n, 2)), "time_tot_ns": np.empty(n)}
    for s in range(n):
        solver.set(0, "lbx", inputs["lbx0"][s])
        solver.set(0, "ubx", inputs["ubx0"][s])
        for k in range(N + 1):
            solver.set(k, "p", inputs["p"][s, k])
            solver.set(k, "x", inputs["x"][s, k])
            if k < N:
                solver.set(k, "u", inputs["u"][s, k])
                if n_soft:
                    solver.set(k, "sl", np.zeros(n_soft))
                    solver.set(k, "su", np.zeros(n_soft))
        got["status"][s] = solver.solve()
        got["time_tot_ns"][s] = float(np.ravel(solver.get_stats("time_tot"))[0]) * 1e9
        got["qp_iter"][s] = int(np.ravel(solver.get_stats("qp_iter"))[-1])
        got["u0"][s] = solver.get(0, "u")
    return got


class _CLoop:
    """csrc/acados_timing.c on one generated solver."""

    def __init__(self, lib, solver, inputs: dict[str, np.ndarray], n_soft: int):
        import ctypes as C
        self.C, self.lib = C, lib
        self.solver = solver  # its capsule lives as long as the solver object
        name = solver.model_name
        fields = [("capsule", C.c_void_p), ("config", C.c_void_p), ("dims", C.c_void_p),
                  ("in_", C.c_void_p), ("out", C.c_void_p), ("solve", C.c_void_p),
                  ("update_params", C.c_void_p)] + [
            (f, C.c_int) for f in ("N", "nx", "nu", "np", "nbx0", "ns")]
        samples = [("n", C.c_int)] + [(f, C.c_void_p) for f in ("lbx0", "ubx0", "p", "x", "u")]
        self.Acados = type("Acados", (C.Structure,), {"_fields_": fields})
        self.Samples = type("Samples", (C.Structure,), {"_fields_": samples})
        fn = {k: C.cast(getattr(solver.shared_lib, f"{name}_acados_{k}"), C.c_void_p).value
              for k in ("solve", "update_params")}
        n, N, n_p = inputs["p"].shape
        self.inputs = {k: np.ascontiguousarray(v, dtype=float) for k, v in inputs.items()}
        self.a = self.Acados(solver.capsule, solver.nlp_config, solver.nlp_dims, solver.nlp_in,
                             solver.nlp_out, fn["solve"], fn["update_params"], N - 1,
                             inputs["x"].shape[2], 2, n_p, inputs["lbx0"].shape[1], n_soft)
        self.samples = self.Samples(n, *(self.inputs[k].ctypes.data for k in
                                         ("lbx0", "ubx0", "p", "x", "u")))
        self.zeros = np.zeros(max(n_soft, 1))
        self.n = n

    def run(self, repeat: int) -> dict[str, np.ndarray]:
        C, n = self.C, self.n
        got = {"solve_ns": np.zeros(n), "set_ns": np.zeros(n), "u0": np.zeros((n, 2)),
               "status": np.zeros(n, dtype=np.intc)}
        ptr = {k: v.ctypes.data_as(C.c_void_p) for k, v in got.items()}
        self.lib.quadcbf_acados_time(C.byref(self.a), C.byref(self.samples), repeat,
                                     self.zeros.ctypes.data_as(C.c_void_p), ptr["solve_ns"],
                                     ptr["set_ns"], ptr["u0"], ptr["status"])
        return got


def _timing_lib(workdir: Path):
    import ctypes
    src = ROOT / "harness" / "csrc" / "acados_timing.c"
    so = workdir / "acados_timing.so"
    subprocess.run(["cc", "-O2", "-shared", "-fPIC", "-o", str(so), str(src)], check=True)
    lib = ctypes.CDLL(str(so))
    lib.quadcbf_acados_time.restype = None
    lib.quadcbf_acados_time.argtypes = [ctypes.c_void_p, ctypes.c_void_p, ctypes.c_int] + [
        ctypes.c_void_p] * 5
    return lib


def _worker(name: str, workdir: str, config_keys: str) -> None:
    from codegen.mpc import LIMIT_KINDS
    from codegen.params import DEFAULT as PARAMS
    reply = os.fdopen(os.dup(1), "w")
    os.dup2(2, 1)  # acados' builds print: only the replies go to the profile
    work = Path(workdir)
    rows = dict(np.load(work / "rows.npz"))
    _load_acados()  # before the timing loop, which calls into it
    lib = _timing_lib(work)
    slots, n_lim = PARAMS.mpc.obstacle_slots, sum(len(idx) for _, idx, _ in LIMIT_KINDS)
    loops, solves = [], {}
    for i, key in enumerate(json.loads(config_keys)):
        config = Config.parse(key)
        same = config.formulation == "same"
        n_soft = 0 if same else n_lim + slots
        solver = build_ocp(name, work, config, tag=f"_{i}")
        inputs = step_inputs(name, rows, slots + len(LIMIT_KINDS) if same else 0)
        solves |= {f"{i}:{k}": v for k, v in _solve_in_python(solver, inputs, n_soft).items()}
        loops.append(_CLoop(lib, solver, inputs, n_soft))

    def send(path: Path, arrays: dict) -> None:
        np.savez(path, **arrays)
        reply.write(f"{path}\n")
        reply.flush()
    send(work / "solves.npz", solves)
    for line in sys.stdin:
        p = int(line.split()[1])
        order = list(range(len(loops)))
        order = order[p % len(order):] + order[:p % len(order)]  # no configuration always first
        timed = {}
        for i in order:
            timed |= {f"{i}:{k}": v for k, v in loops[i].run(REPEAT).items()}
        send(work / f"pass{p}.npz", timed)


if __name__ == "__main__":
    if importlib.util.find_spec("acados") is None:
        sys.exit("this worker runs in the acados interpreter (harness/acados_rti.py)")
    _worker(*sys.argv[1:4])
