"""Controllers the simulator can fly, each a thin shell over a generated function."""

from __future__ import annotations

import math
import time
from pathlib import Path

import numpy as np

from codegen.cbf import inflated_axes
from codegen.layout import boundary_axis_fields
from codegen.params import OPEN_LOW_PARAMETERS, SWITCH_PARAMETERS, runtime_range
from harness.generated import (GENERATED, CompiledFunction, GeneratedCodeError, library,
                               load_manifest)

CONTROLLERS = ("cbf-eb", "cbf-cb", "mpc-dc", "mpc-cbf", "mpc-cbf-cont")
MPC_SOLVERS = ("sqp", "rti", "ipopt-c", "ipopt")  # converged SQP, one QP, IPOPT C, IPOPT Python
PREDICTIONS = ("euler", "rk4")  # the MPC's prediction model: eq. 20 as published, or RK4


class NonFiniteInputError(ValueError):
    """A controller was handed NaN or Inf; it refuses rather than output garbage."""


def controller_config(manifest: dict, name: str, dim: int) -> dict:
    """The manifest's configuration of controller `name` for a dim-D scenario."""
    key = f"{name}/{dim}d"
    if key not in manifest["controllers"]:
        have = ", ".join(sorted(manifest["controllers"]))
        raise ValueError(f"no controller {name!r} for a {dim}D scenario (have: {have})")
    return manifest["controllers"][key]


def runtime_ranges(defaults: dict[str, float]) -> dict[str, tuple[float, float]]:
    """Each runtime parameter's [low, high] from its generated default (the manifest's):
    codegen.params.runtime_range, the SITL vehicle's MAVLink parameter ranges too."""
    return {k: runtime_range(k, v) for k, v in defaults.items()}


def param_refusal(name: str, k: str, v: float, status: int, low: float, high: float) -> str:
    """Why parameter k may not be v: the message of a quadcbf_param_check status."""
    if status == 4:
        return f"{name}: parameter {k} is a switch, 0 (off) or 1 (on), got {v}"
    if status == 2:
        return f"{name}: parameter {k} must be finite, got {v}"
    open_low = k in OPEN_LOW_PARAMETERS and low == 0
    interval = f"{'(' if open_low else '['}{low:g}, {high:g}]"
    return f"{name}: parameter {k} must be in {interval}, got {v!r}"


def _rules(ffi, names, ranges: dict) -> tuple:
    """quadcbf_param_rules of `names` at `ranges` (name → [low, high]; ≥ 0 without one), the
    flags from codegen.params, with the arrays that back it."""
    lows, highs = zip(*(ranges.get(k, (0.0, math.inf)) for k in names))
    flags = [(OPEN_LOW if k in OPEN_LOW_PARAMETERS and lo == 0 else 0)
             | (SWITCH if k in SWITCH_PARAMETERS else 0) for k, lo in zip(names, lows)]
    keep = (ffi.new("double[]", lows), ffi.new("double[]", highs),
            ffi.new("unsigned char[]", flags))
    rules = ffi.new("quadcbf_param_rules*", {"count": len(names), "low": keep[0],
                                             "high": keep[1], "flags": keep[2]})
    return rules, keep


OPEN_LOW, SWITCH = 1, 2  # QUADCBF_PARAM_OPEN_LOW, QUADCBF_PARAM_SWITCH (quadcbf_model.h)


def with_overrides(name: str, defaults: dict[str, float], overrides: dict[str, float] | None,
                   ranges=None) -> dict[str, float]:
    """defaults updated by overrides, each checked by the onboard steps' rule
    (quadcbf_param_check): a known name, finite, within `ranges` (name → [low, high]; ≥ 0
    without one), low excluded where it is 0 for codegen.params.OPEN_LOW_PARAMETERS, 0 or
    1 for SWITCH_PARAMETERS."""
    params = dict(defaults)
    overrides = overrides or {}
    for k in overrides:
        if k not in params:
            raise ValueError(f"{name}: unknown parameter {k!r} (have: {', '.join(params)})")
    if overrides:
        ffi, lib, _ = library(GENERATED, "core")
        names = list(overrides)
        rules, _keep = _rules(ffi, names, ranges or {})
        for i, (k, v) in enumerate(overrides.items()):
            if status := lib.quadcbf_param_check(rules, i, float(v)):
                raise ValueError(param_refusal(name, k, v, status, rules.low[i],
                                               rules.high[i]))
            params[k] = float(v)
    return params


def with_vehicle_radius(controller: str, vehicle_radius_m: float,
                        overrides: dict[str, float] | None) -> dict[str, float]:
    """The overrides a scenario's flight uses: the controller's ``r_vehicle`` [m] (the
    closed form's radius-aware barriers, the MPCs' hard floor) is the scenario's vehicle
    radius unless `overrides` set it."""
    out = dict(overrides or {})
    out.setdefault("r_vehicle", float(vehicle_radius_m))
    return out


STEP_STATUS = {0: "ok", 1: "refused_state", 2: "refused_reference", 3: "refused_obstacles",
               4: "failed"}  # quadcbf_step_status (codegen/flight/quadcbf_onboard.h)
REF_KINDS = {0: "as_given", 1: "held", 2: "held_moved", 3: "held_trapped",
             4: "detoured"}  # quadcbf_ref_kind


class ClosedFormCBF:
    """The closed form's onboard step (codegen/flight/quadcbf_cbf_step.c: input checks,
    obstacle ranking, the held reference, then the generated filter of eqs. 5, 11–15),
    behind cffi. Obstacles are set once per step with :meth:`set_obstacles`; :meth:`step`
    returns the plant input. ``outputs`` holds the last step's diagnostics (h1, active,
    closest, …; views into the step's output, valid until the next step)."""

    switches = SWITCH_PARAMETERS
    validated = staticmethod(with_overrides)  # the step's rule, for a controller not built

    def __init__(self, name: str, dim: int, overrides: dict[str, float] | None = None,
                 folder: Path = GENERATED):
        manifest = load_manifest(folder)
        cfg = controller_config(manifest, name, dim)
        self.name, self.dim, self.period_s = name, dim, cfg["control_period_s"]
        self.plant_name = cfg["plant"]
        self.ffi, self.lib, _ = library(folder, "core")
        ffi = self.ffi
        self.model = next(m for m in self.lib.quadcbf_cbf_models
                          if ffi.string(m.name).decode() == f"{name}/{dim}d")
        self.state = ffi.new("quadcbf_cbf_state*")
        self.lib.quadcbf_cbf_init(self.state, self.model)
        self._in, self._out = ffi.new("quadcbf_cbf_in*"), ffi.new("quadcbf_cbf_out*")
        self.fn = CompiledFunction(cfg["function"], folder)  # the filter the step calls
        self.slots, self.obstacles_max = self.model.slots, self.lib.QUADCBF_OBSTACLES_MAX
        m = self.model
        self.param_names = [ffi.string(m.params.names[i]).decode() for i in range(m.params.count)]
        self.ranges = {n: (m.params.low[i], m.params.high[i])
                       for i, n in enumerate(self.param_names)}
        self._p = self._view(self.state.p, m.params.count)
        self._x = self._view(self._in.x, m.n_x)
        self._ref = self._view(self._in.ref, m.n_ref)
        self._obstacles = np.frombuffer(ffi.buffer(self._in.obstacles), dtype=float).reshape(
            self.obstacles_max, -1)  # quadcbf_obstacle: position, velocity, accel., radius
        sizes = {s["name"]: len(s["fields"]) for s in self.fn.meta["outputs"]}
        self.outputs = {k: self._view(ffi.addressof(self._out, OUT_FIELDS.get(k, k)), sizes[k])
                        for k in sizes}
        self.ref_flown = self._view(self._out.ref_flown, m.n_ref)
        # the filter's inputs are the step's own buffers: fn.call() repeats the last step's
        # filter call (profiling, recording) and fn.inputs shows what it was given
        self.fn.inputs.update(x=self._x, ref=self.ref_flown, p=self._p,
                              obs=self._view(self.state.rows, self.fn.inputs["obs"].size))
        self.fn._bind_inputs()
        self.set_params(overrides or {})
        self.call_ns = 0
        self._window = np.frombuffer(ffi.buffer(self._in.ref_window), dtype=float).reshape(
            -1, 2)  # the wall detour's window (quadcbf_cbf_in.ref_window)

    def _view(self, cdata, n: int) -> np.ndarray:
        return np.frombuffer(self.ffi.buffer(cdata), dtype=float)[:n]

    @property
    def params(self) -> dict[str, float]:
        return dict(zip(self.param_names, self._p.tolist()))

    def set_params(self, overrides: dict[str, float]) -> None:
        """Change parameters between steps, each checked by the step's own rules
        (quadcbf_param_check); on a bad value nothing changes."""
        index = {n: i for i, n in enumerate(self.param_names)}
        saved = self._p.copy()
        for k, v in overrides.items():
            if k not in index:
                raise ValueError(f"{self.name}: unknown parameter {k!r} "
                                 f"(have: {', '.join(self.param_names)})")
            status = self.lib.quadcbf_cbf_set_param(self.state, index[k], float(v))
            if status:
                self._p[:] = saved
                raise ValueError(param_refusal(self.name, k, v, status, *self.ranges[k]))

    def set_obstacles(self, pos, vel, acc, radius) -> None:
        """This step's obstacles, any number up to QUADCBF_OBSTACLES_MAX."""
        _set_obstacles(self, pos, vel, acc, radius)

    def step(self, t: float, x: np.ndarray, reference_at) -> np.ndarray:
        """One control step at time t [s]; reference_at(t) gives [O_d, Ȯ_d, Ö_d], and at
        each of an array of times (the wall detour's window, when the step needs it)."""
        self._in.t_s = t
        if self.lib.quadcbf_cbf_window_due(self.state, t):
            self._window[:] = self.window(self.lib.quadcbf_cbf_detour_period(self.model, t),
                                          reference_at)
        return self._step(x, reference_at(t))

    def window(self, k: int, reference_at) -> np.ndarray:
        """The wall detour's window of detour period k (quadcbf_cbf_in.ref_window): the
        reference's positions at k·T + i·T, i < 3N; zeros where the model has no detour."""
        m = self.model
        if m.detour_margin_m < 0:
            return np.zeros_like(self._window)
        start = k * m.detour_step_s
        return reference_at(start + np.arange(3 * m.detour_horizon) * m.detour_step_s)[:, :2]

    def _step(self, x: np.ndarray, ref: np.ndarray) -> np.ndarray:
        self._x[:], self._ref[:] = x, ref
        t0 = time.perf_counter_ns()
        status = self.lib.quadcbf_cbf_step(self._in, self._out, self.state)
        self.call_ns = time.perf_counter_ns() - t0
        if status:
            raise NonFiniteInputError(self.refusal(status))
        return self.outputs["u"]

    def refusal(self, status: int) -> str:
        """What a refusal status means, naming the offending fields or obstacles."""
        if status == 1:
            return describe_non_finite("state", self._x, self.fn.fields["x"])
        if status == 2:
            if not math.isfinite(self._in.t_s):
                return f"the step's time is not finite ({self._in.t_s})"
            return describe_non_finite("reference", self._ref, self.fn.fields["ref"])
        if status == 3:
            o = self._obstacles[:self._in.n_obstacles]
            bad = np.flatnonzero(~np.isfinite(o).all(axis=1) | (o[:, 9] < 0)).tolist()
            return f"obstacle state is not finite, or a radius negative, for obstacle(s) {bad}"
        return f"{self.name}: the filter's output is not finite ({STEP_STATUS[status]})"

    @property
    def out_dtype(self) -> np.dtype:
        """quadcbf_cbf_out as a numpy record of the filter's outputs (``outputs``' names)."""
        ffi = self.ffi
        names = list(self.outputs)
        return np.dtype({"names": names,
                         "formats": [(float, (len(self.outputs[k]),)) for k in names],
                         "offsets": [ffi.offsetof("quadcbf_cbf_out", OUT_FIELDS.get(k, k))
                                     for k in names],
                         "itemsize": ffi.sizeof("quadcbf_cbf_out")})

    def step_input(self) -> np.ndarray:
        """The last step's input struct (quadcbf_cbf_in) as bytes: a view, valid until the
        next step (copy it to keep it)."""
        return np.frombuffer(self.ffi.buffer(self._in), dtype=np.uint8)

    def param_settings(self) -> list[tuple[int, float]]:
        """The parameters as (index, value) where they differ from the model's defaults:
        what quadcbf_cbf_set_param sets on a fresh state to make this one's."""
        d = self.model.params.defaults
        return [(i, v) for i, v in enumerate(self._p.tolist()) if v != d[i]]

    @property
    def ref_kind(self) -> str:
        """How the last step flew its reference (REF_KINDS)."""
        return REF_KINDS[self._out.ref_kind]

    def step_ref(self, x: np.ndarray, ref: np.ndarray) -> np.ndarray:
        """One onboard step at reference `ref`, flown as given: any hold is forgotten."""
        self.state.have_last = 0
        return self._step(x, ref)

    def h1_each(self, x: np.ndarray, ref: np.ndarray, pos, vel, acc, radius) -> np.ndarray:
        """h1 (eq. 11) of every obstacle alone, by the filter the step calls."""
        out, saved = [], self.ffi.new("quadcbf_cbf_state*", self.state[0])
        for i in range(len(pos)):
            self.set_obstacles(pos[i:i + 1], vel[i:i + 1], acc[i:i + 1], radius[i:i + 1])
            self.step_ref(x, ref)
            out.append(float(self.outputs["h1"][0]))
        self.ffi.memmove(self.state, saved, self.ffi.sizeof("quadcbf_cbf_state"))
        self.set_obstacles(pos, vel, acc, radius)
        return np.array(out)


# The filter's outputs (the generated function's) where the step's output names them apart
OUT_FIELDS = {"closest": "closest_m"}


def _set_obstacles(ctrl, pos, vel, acc, radius) -> None:
    """An onboard step's obstacles (its input's quadcbf_obstacle array, ctrl._obstacles,
    and count, ctrl._in.n_obstacles), any number up to QUADCBF_OBSTACLES_MAX; checked by
    the step."""
    pos = np.reshape(pos, (-1, ctrl.dim))
    n = len(pos)
    if n > ctrl.obstacles_max:
        raise ValueError(f"{ctrl.name}: {n} obstacles, the onboard step takes at most "
                         f"{ctrl.obstacles_max}")
    o, d = ctrl._obstacles, ctrl.dim
    o[:n] = 0.0
    o[:n, :d] = pos
    o[:n, 3:3 + d] = np.reshape(vel, (-1, d))
    o[:n, 6:6 + d] = np.reshape(acc, (-1, d))
    o[:n, 9] = np.reshape(radius, -1)
    ctrl._in.n_obstacles = n


def describe_non_finite(what: str, values: np.ndarray, names) -> str:
    bad = [n for n, v in zip(names, values) if not math.isfinite(v)]
    return f"{what} is not finite in {', '.join(bad)}"


def rest_keep_out(controller: str, dim: int, vehicle_radius_m: float, radius,
                  folder: Path = GENERATED) -> np.ndarray:
    """Semi-axes [m], (n, dim), of the ellipse about each obstacle's centre that
    `controller`, at its default parameters, keeps the vehicle's centre out of when
    vehicle and obstacle are at rest: the boundary of its barrier there.
    Closed form dᵀM_i d = δ (codegen.cbf.inflated_axes: axes·√δ + s (r + r_vehicle));
    MPC-DC ‖d‖ = δ + r (eq. 22); MPC-CBF dᵀMd = 1 (codegen.mpc.cbf_barrier: (δ + r)·shape)."""
    radius = np.asarray(radius, dtype=float)
    manifest = load_manifest(folder)
    cfg = controller_config(manifest, controller, dim)
    p = {**cfg["p"], **with_vehicle_radius(controller, vehicle_radius_m, None)}
    if cfg["kind"] == "cbf":
        return cbf_keep_out(p, dim, radius)
    return (p["delta"] + radius[:, None]) * keep_out_shape(
        cfg["safety"], manifest["parameters"]["mpc"], dim)


def cbf_keep_out(p: dict, dim: int, radius) -> np.ndarray:
    """Semi-axes [m], (n, dim), of the closed form's rest boundary dᵀM_i d = δ about
    obstacles of these radii at runtime parameters p: a√δ + s (r + r_vehicle)
    (codegen.cbf.inflated_axes)."""
    axes = np.array([p[k] for k in boundary_axis_fields(dim)])
    rho = p["radius_scale"] * (np.reshape(radius, (-1, 1)) + p["r_vehicle"])
    return np.asarray(inflated_axes(axes, rho, p["delta"])) * math.sqrt(p["delta"])


def ellipse_edges(centres, axes, samples: int | None = None) -> np.ndarray:
    """Points on the boundary of each keep-out ellipse (ellipsoid) of centres and semi-axes
    (n, dim): (n, m, dim). In 2D m = `samples` angles (default 1,440: about 1 cm apart on
    the closed form's keep-outs), in 3D a Fibonacci sphere of m = `samples` points
    (default 4,000: 5–8 cm apart on the 3D closed form's)."""
    centres, axes = np.asarray(centres, float), np.asarray(axes, float)
    if axes.shape[-1] == 2:
        a = np.linspace(0.0, 2 * np.pi, samples or 1440, endpoint=False)
        unit = np.stack([np.cos(a), np.sin(a)], axis=1)
    else:
        m = samples or 4000
        k = np.arange(m) + 0.5
        z, phi = 1 - 2 * k / m, np.pi * (1 + 5**0.5) * k
        rho = np.sqrt(1 - z**2)
        unit = np.stack([rho * np.cos(phi), rho * np.sin(phi), z], axis=1)
    return centres[:, None, :] + axes[:, None, :] * unit


def keep_out_level(points, centres, axes) -> np.ndarray:
    """Σ ((p − c) / a)² of each point p (…, dim) for each keep-out ellipse (centres c and
    semi-axes a, (n, dim)): (…, n), below 1 inside the ellipse."""
    return (((np.asarray(points)[..., None, :] - centres) / axes) ** 2).sum(axis=-1)


def nearest_outside(point, centres, axes, allowed=None) -> np.ndarray | None:
    """The nearest point to `point` (dim,) that lies outside every keep-out ellipse
    (ellipsoid) of centres and semi-axes (n, dim): `point` itself if it does, else the
    nearest of the ellipse_edges of the keep-outs that lie outside all the others and,
    if given, for which allowed(points (m, dim)) is True; None if no sampled point does.
    Keep-outs are searched nearest first, and one whose boundary lies farther than the
    best point found so far is not searched."""
    point = np.asarray(point, dtype=float)
    if not len(centres) or keep_out_level(point, centres, axes).min() >= 1.0:
        return point
    edges = ellipse_edges(centres, axes)
    dists = np.linalg.norm(edges - point, axis=-1)  # (n, m)
    best, best_d = None, math.inf
    for j in np.argsort(dists.min(axis=1), kind="stable"):
        near = dists[j] < best_d
        if not near.any():
            break
        edge, d = edges[j][near], dists[j][near]
        others = np.arange(len(centres)) != j
        ok = keep_out_level(edge, centres[others], axes[others]).min(
            axis=1, initial=np.inf) >= 1.0
        if allowed is not None:
            ok &= allowed(edge)
        if ok.any():
            k = np.flatnonzero(ok)[np.argmin(d[ok])]
            best, best_d = edge[k], d[k]
    return best


def keep_out_shape(safety: str, mpc: dict, dim: int) -> np.ndarray:
    """The aspect of an MPC's keep-out, which scales with δ + r: MPC-DC's circle (eq. 22),
    the CBF variants' ellipse (codegen.mpc.cbf_barrier's shape)."""
    return np.ones(dim) if safety == "dc" else np.asarray(mpc["cbf_shape"], dtype=float)


def manifest_parameters(cls, values: dict):
    """A codegen.params dataclass from the manifest's JSON of it (lists back to tuples)."""
    return cls(**{k: tuple(v) if isinstance(v, list) else v for k, v in values.items()})


def hover_input(manifest: dict) -> np.ndarray:
    """u = [U1, U2] that holds the planar vehicle still (codegen.mpc.hover_input)."""
    from codegen.mpc import hover_input as hover
    from codegen.params import Vehicle
    return np.array(hover(manifest_parameters(Vehicle, manifest["parameters"]["vehicle"])))


class _IpoptFromPython:
    """IPOPT called by CasADi from Python on the same NLP, behind CompiledFunction's API."""

    RETURN_STATUS = {"Solve_Succeeded": 0, "Solved_To_Acceptable_Level": 0,
                     "Maximum_Iterations_Exceeded": 1, "Infeasible_Problem_Detected": 2}

    def __init__(self, like: CompiledFunction, safety: str, parameters: dict):
        """`parameters`: the manifest's, those generated/ was built with, so that the
        reference solves the generated solvers' NLP even where codegen/params.py has been
        edited since (and not regenerated)."""
        from codegen.mpc import Problem, ipopt_nlpsol  # the reference needs CasADi itself
        from codegen.params import MPC, Vehicle
        self.problem = Problem(manifest_parameters(MPC, parameters["mpc"]),
                               manifest_parameters(Vehicle, parameters["vehicle"]), safety)
        self.solver = ipopt_nlpsol(self.problem)
        self.fields, self.meta = like.fields, like.meta
        self.inputs = {k: np.zeros_like(v) for k, v in like.inputs.items()}
        self.outputs = {k: np.zeros_like(v) for k, v in like.outputs.items()}
        self.n_u = 2 * like.meta["baked"]["horizon"]
        self.n_safety = self.n_u + like.meta["baked"]["slots"]  # end of the safety slacks

    def call_on(self, arrays: dict[str, np.ndarray]) -> None:
        """One call on `arrays` (by signal name) in place of the own buffers, as
        CompiledFunction.call_on."""
        own = self.inputs, self.outputs
        self.inputs = {k: arrays.get(k, v) for k, v in own[0].items()}
        self.outputs = {k: arrays.get(k, v) for k, v in own[1].items()}
        try:
            self.call()
        finally:
            self.inputs, self.outputs = own

    def call(self) -> None:
        pb, i = self.problem, self.inputs
        P = np.concatenate([i[k] for k in ("x0", "u_prev", "ref", "obs", "p")])
        sol = self.solver(x0=pb.shifted(i["w_prev"]), p=P, lbx=pb.lbw, ubx=pb.ubw,
                          lbg=pb.lbg, ubg=pb.ubg)
        stats = self.solver.stats()
        w = np.asarray(sol["x"]).ravel()
        g = np.asarray(sol["g"]).ravel()
        lbg, ubg = np.asarray(pb.lbg).ravel(), np.asarray(pb.ubg).ravel()
        viol = float(np.max(np.concatenate([lbg - g, g - ubg, [0.0]])))
        slack = float(w[self.n_u:self.n_safety].max())
        status = self.RETURN_STATUS.get(stats["return_status"], 3)
        if status in (0, 1) and slack > 1e-6:
            status = 2
        o = self.outputs
        o["w"][:], o["u"][:] = w, w[:2]
        o["status"][0], o["iterations"][0] = status, stats["iter_count"]
        o["step_norm"][0], o["violation"][0] = np.nan, viol
        o["slack"][0], o["cost"][0] = slack, float(sol["f"])
        o["limit_slack"][0] = float(w[self.n_safety:].max())


DETOUR_EDGE_SAMPLES = 64  # boundary points of each keep-out for the wall detour's groups


def overlapping_groups(centres, axes, edges) -> list[np.ndarray]:
    """The groups of two or more ellipses (ellipsoids; centres and semi-axes, (n, dim))
    joined by a chain of overlaps, as index arrays. Overlap is judged on `edges`, points
    on each one's boundary (ellipse_edges, (n, m, dim)): a boundary point of one strictly
    inside the other."""
    centres, axes = np.asarray(centres, float), np.asarray(axes, float)
    n = len(centres)
    level = keep_out_level(edges, centres, axes)  # (n, m, n)
    joined = (level < 1.0).any(axis=1) | np.eye(n, dtype=bool)  # (i, j): i's edge in j
    joined |= joined.T
    for _ in range(n):  # the transitive closure
        joined = (joined.astype(int) @ joined.astype(int)) > 0
    return [np.flatnonzero(row) for row in np.unique(joined, axis=0) if row.sum() >= 2]


CALL_FAILED = -1  # QUADCBF_MPC_CALL_FAILED: the generated call returned non-zero
FALLBACK_KINDS = {0: "none", 1: "previous_plan", 2: "least_violation", 3: "escape"}  # quadcbf_mpc_fallback
RESTARTS = {0: "none", 1: "first_kept", 2: "restart_kept"}  # quadcbf_mpc_restart
UNDER_FLOOR = 5  # QUADCBF_PARAM_UNDER_FLOOR


class NMPC:
    """MPC-DC / MPC-CBF (paper §III-B): the MPCs' onboard step (codegen/flight/
    quadcbf_mpc_step.c) behind cffi. The step decides everything around the generated
    solve: the input checks, the obstacle ranking into the slots, the wall detour of the
    horizon's reference, the warm start from the last plan and its active set, the cold
    restart, and the fallback chain. A solve whose status is infeasible or
    numerical_failure, whose call fails (call_failed) or whose plan is not finite is not
    flown: the next input of the previous plan (shifted) is, for ``stale_plan_steps``
    steps; then the solve's own plan if it only needed safety slack (the least-violation
    plan), else the escape (the LQR about hover towards a point outside the keep-outs,
    its gain baked in by codegen.mpc.hold_gain). ``outputs["fallback_kind"]`` says which
    (FALLBACK_KINDS). docs/onboard.md.

    Solvers: "sqp" (the generated Gauss–Newton SQP to tolerance) and "rti" (the same, one
    QP a step) are the onboard ones; "ipopt-c" (IPOPT as generated C, a library of its
    own) and "ipopt" (IPOPT from Python) are reference solvers that the same C step calls
    through a cffi callback in place of the generated SQP, so one chain decides for all.
    """

    switches = SWITCH_PARAMETERS
    validated = staticmethod(with_overrides)  # the step's own rules, for one not built

    def __init__(self, name: str, dim: int, overrides: dict[str, float] | None = None,
                 solver: str = "sqp", prediction: str = "euler", folder: Path = GENERATED):
        manifest = load_manifest(folder)
        cfg = controller_config(manifest, name, dim)
        if solver not in MPC_SOLVERS:
            raise ValueError(f"{name}: solver must be one of {', '.join(MPC_SOLVERS)}, "
                             f"got {solver!r}")
        if prediction not in PREDICTIONS:
            raise ValueError(f"{name}: prediction must be euler or rk4, got {prediction!r}")
        if prediction == "rk4" and (solver not in ("sqp", "rti") or not cfg["rk4_function"]):
            raise ValueError(f"{name}: RK4 prediction is generated for the SQP/RTI solvers of "
                             f"mpc-dc and mpc-cbf only")
        if solver == "ipopt-c" and not cfg["ipopt_function"]:
            raise ValueError(f"{name}: no IPOPT C solver generated (only for mpc-dc, mpc-cbf)")
        self.name, self.dim, self.solver, self.prediction = name, dim, solver, prediction
        self.period_s, self.plant_name = cfg["control_period_s"], cfg["plant"]
        self.ffi, self.lib, _ = library(folder, "core")
        ffi, lib = self.ffi, self.lib
        self.model = next(m for m in lib.quadcbf_mpc_models
                          if ffi.string(m.name).decode() == f"{name}/{dim}d"
                          and ffi.string(m.prediction).decode() == prediction)
        self.state = ffi.new("quadcbf_mpc_state*")
        if lib.quadcbf_mpc_init(self.state, self.model,
                                lib.QUADCBF_MPC_RTI if solver == "rti" else lib.QUADCBF_MPC_SQP):
            raise GeneratedCodeError(f"{name}: its solver needs more memory than the onboard "
                                     f"step's build holds")
        self._in, self._out = ffi.new("quadcbf_mpc_in*"), ffi.new("quadcbf_mpc_out*")
        m = self.model
        self.horizon, self.slots, self.stale_plan_steps = m.horizon, m.slots, m.stale_plan_steps
        self.floor_m = m.floor_margin_m if m.floor_margin_m >= 0 else None
        self.obstacles_max = lib.QUADCBF_OBSTACLES_MAX
        self.param_names = [ffi.string(m.params.names[i]).decode() for i in range(m.params.count)]
        self.ranges = {n: (m.params.low[i], m.params.high[i])
                       for i, n in enumerate(self.param_names)}
        s = self.state
        self._p = self._view(s.solver_in.p, m.params.count)
        self._x = self._view(self._in.x, 6)
        self._path = self._view(self._in.path, 6 * m.horizon).reshape(-1, 2)
        self._obstacles = np.frombuffer(ffi.buffer(self._in.obstacles), dtype=float).reshape(
            self.obstacles_max, -1)  # quadcbf_obstacle: position, velocity, accel., radius
        # What the step keeps (views into its state, for tests and tools): the plan it
        # flies on, its active set, the input flown last
        self.plan = self._view(s.plan, m.n_w)
        self.active = self._view(s.plan_active, m.n_active)
        self.u_prev = self._view(s.u_last, 2)
        self.nlp_ref = self._view(self._out.ref, 3 * m.horizon).reshape(m.horizon, 3)
        # The solver, its buffers the step's own: fn.call() repeats the last solve and
        # fn.inputs / fn.outputs show what it was given and what it returned
        function = {"ipopt-c": cfg["ipopt_function"]}.get(
            solver, cfg["rk4_function"] if prediction == "rk4" else cfg["function"])
        compiled = CompiledFunction(function, folder)
        self.fn = (_IpoptFromPython(compiled, cfg["safety"], manifest["parameters"])
                   if solver == "ipopt" else compiled)
        self._bind(self.fn)
        if solver in ("ipopt", "ipopt-c"):  # the reference solvers, through the same step
            self._forward = self._forwarder(self.fn)
            s.call = self._forward
        self.status_names = {**compiled.meta["baked"]["status"], str(CALL_FAILED): "call_failed"}
        self.set_params(overrides or {})
        self.call_ns = 0
        self.outputs = {"u": np.zeros(2), "status": np.zeros(1), "iterations": np.zeros(1),
                        "fallback": np.zeros(1), "fallback_kind": np.zeros(1),
                        "cost": np.zeros(1), "slack": np.zeros(1), "limit_slack": np.zeros(1),
                        "restart": np.zeros(1)}

    def _view(self, cdata, n: int) -> np.ndarray:
        """n doubles at cdata, a field of the step's state, input or output, as a view that
        keeps that struct alive: the solver's buffers may outlive this shell (NMPC(…).fn)."""
        ffi = self.ffi
        at = int(ffi.cast("uintptr_t", cdata))
        for owner in (self.state, self._in, self._out):
            buf = ffi.buffer(owner)
            base = int(ffi.cast("uintptr_t", owner))
            if base <= at < base + len(buf):
                return np.frombuffer(buf, dtype=float, count=n, offset=at - base)
        raise ValueError("not a field of the step's state, input or output")

    def _bind(self, fn) -> None:
        """Point fn's inputs and outputs at the step's solver buffers."""
        si, so, ffi = self.state.solver_in, self.state.solver_out, self.ffi

        def field(struct, k):
            return ffi.addressof(struct, k) if k in ("max_iter", "status", "iterations",
                                                     "step_norm", "violation", "slack",
                                                     "limit_slack", "cost") else getattr(struct, k)
        for k, v in fn.inputs.items():
            fn.inputs[k] = self._view(field(si, k), v.size)
        for k, v in fn.outputs.items():
            fn.outputs[k] = self._view(field(so, k), v.size)
        if isinstance(fn, CompiledFunction):
            fn._bind_inputs()
            for i, r in enumerate(fn.outputs.values()):
                fn._res[i] = fn.ffi.cast("double*", fn.ffi.from_buffer(r))

    def _forwarder(self, fn):
        """A quadcbf_generated_fn that calls fn (a reference solver: IPOPT's generated C
        of the ipopt library, or IPOPT from Python) on the arguments the step hands it,
        with fn's own work memory; returns 1 if fn's call fails."""
        ffi = self.ffi
        ins = [(k, v.size) for k, v in fn.inputs.items()]
        outs = [(k, v.size) for k, v in fn.outputs.items()]

        def forward(arg, res, iw, w, mem):
            arrays = {k: np.frombuffer(ffi.buffer(arg[i], 8 * n), dtype=float)
                      for i, (k, n) in enumerate(ins)}
            arrays |= {k: np.frombuffer(ffi.buffer(res[i], 8 * n), dtype=float)
                       for i, (k, n) in enumerate(outs)}
            try:
                fn.call_on(arrays)
            except RuntimeError:
                return 1
            return 0
        return ffi.callback("quadcbf_generated_fn", forward, error=1)

    @property
    def params(self) -> dict[str, float]:
        return dict(zip(self.param_names, self._p.tolist()))

    def set_params(self, overrides: dict[str, float]) -> None:
        """Change parameters between steps, all at once by the step's own rules
        (quadcbf_mpc_set_params: each by quadcbf_param_check, then δ ≥ r_vehicle + the
        floor margin); on a refusal nothing changes."""
        index = {n: i for i, n in enumerate(self.param_names)}
        for k in overrides:
            if k not in index:
                raise ValueError(f"{self.name}: unknown parameter {k!r} "
                                 f"(have: {', '.join(self.param_names)})")
        keys = list(overrides)
        values = [float(overrides[k]) for k in keys]
        at = self.ffi.new("int*")
        status = self.lib.quadcbf_mpc_set_params(
            self.state, len(keys), self.ffi.new("int[]", [index[k] for k in keys] or [0]),
            self.ffi.new("double[]", values or [0.0]), at)
        if status == UNDER_FLOOR:
            p = {**self.params, **dict(zip(keys, values))}
            raise ValueError(
                f"{self.name}: delta ({p['delta']:g} m) must be at least r_vehicle "
                f"({p['r_vehicle']:g} m) + the floor margin ({self.floor_m:g} m): the soft "
                f"keep-out lies outside the hard floor")
        if status:
            k = keys[at[0]]
            raise ValueError(param_refusal(self.name, k, overrides[k], status, *self.ranges[k]))

    def set_obstacles(self, pos, vel, acc, radius) -> None:
        """This step's obstacles, any number up to QUADCBF_OBSTACLES_MAX (the step ranks
        them into its slots)."""
        _set_obstacles(self, pos, vel, acc, radius)

    @property
    def cold_restart(self) -> bool:
        """Whether a solve that cannot be flown is solved again from the cold plan (the
        model constant the step flies: codegen.params.MPC.cold_restart)."""
        return bool(self.state.model.cold_restart)

    @property
    def detour_margin_m(self) -> float | None:
        """The wall detour's keep-out margin [m], None without the detour (the model's)."""
        margin = self.state.model.detour_margin_m
        return margin if margin >= 0 else None

    @property
    def plan_left(self) -> int:
        """Failed steps the plan may still be flown, + 1 (≤ 0: it is used up)."""
        return int(self.state.plan_left)

    @property
    def rest_at(self) -> np.ndarray | None:
        """The escape's point of rest (x, z), None when the escape is not flying."""
        s = self.state
        return np.array([s.rest_at[0], s.rest_at[1]]) if s.resting else None

    @property
    def counters(self) -> dict[str, int]:
        """The step's counters (quadcbf_mpc_counters), by name."""
        c = self.state.counters
        return {k: int(getattr(c, k)) for k, _ in self.ffi.typeof("quadcbf_mpc_counters").fields}

    @property
    def slot_of(self) -> list[int]:
        """The obstacle (its index among those set) in each slot at the last step, −1: empty."""
        return [int(self._out.slot_of[k]) for k in range(self.slots)]

    @property
    def detour_moved(self) -> int:
        """Horizon points the wall detour moved at the last step."""
        return int(self._out.detour_moved)

    def step(self, t: float, x: np.ndarray, reference_at) -> np.ndarray:
        """One control step at time t from state x; reference_at(times) gives [O_d, Ȯ_d,
        Ö_d] at each of an array of times, (n, 6): the step reads the positions at
        t + (i + 1)·T, i < N (3N with the wall detour, which looks two horizons further)."""
        n = (3 if self.detour_margin_m is not None else 1) * self.horizon
        self._x[:] = x
        self._path[:n] = reference_at(t + np.arange(1, n + 1) * self.period_s)[:, :2]
        t0 = time.perf_counter_ns()
        status = self.lib.quadcbf_mpc_step(self._in, self._out, self.state)
        self.call_ns = time.perf_counter_ns() - t0
        if status:
            raise NonFiniteInputError(self.refusal(status, n))
        out, o = self._out, self.outputs
        o["u"][:] = out.u[0], out.u[1]
        o["status"][0], o["iterations"][0] = out.solver_status, out.iterations
        o["fallback"][0], o["fallback_kind"][0] = out.fallback != 0, out.fallback
        o["cost"][0], o["slack"][0], o["limit_slack"][0] = out.cost, out.slack, out.limit_slack
        o["restart"][0] = out.restart
        return o["u"]

    def refusal(self, status: int, n_path: int) -> str:
        """What a refusal status means, naming the offending fields or obstacles."""
        if status == 1:
            return describe_non_finite("state", self._x, self.fn.fields["x0"])
        if status == 2:
            names = [f"r{k}.{a}" for k in range(1, n_path + 1) for a in ("x", "z")]
            return describe_non_finite("reference", self._path[:n_path].ravel(), names)
        if status == 3:
            o = self._obstacles[:self._in.n_obstacles]
            bad = np.flatnonzero(~np.isfinite(o).all(axis=1) | (o[:, 9] < 0)).tolist()
            return f"obstacle state is not finite, or a radius negative, for obstacle(s) {bad}"
        return f"{self.name}: the step's input is not finite ({STEP_STATUS[status]})"
