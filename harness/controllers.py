"""Controllers the simulator can fly, each a thin shell over a generated function."""

from __future__ import annotations

import math
import time
from pathlib import Path

import numpy as np
from scipy.spatial import ConvexHull

from codegen.cbf import inflated_axes
from codegen.layout import boundary_axis_fields, position_velocity_indices
from codegen.params import OPEN_LOW_PARAMETERS, SWITCH_PARAMETERS, runtime_range
from harness.generated import GENERATED, CompiledFunction, library, load_manifest

CONTROLLERS = ("cbf-eb", "cbf-cb", "mpc-dc", "mpc-cbf", "mpc-cbf-cont")
MPC_SOLVERS = ("sqp", "rti", "ipopt-c", "ipopt")  # converged SQP, one QP, IPOPT C, IPOPT Python
PREDICTIONS = ("euler", "rk4")  # the MPC's prediction model: eq. 20 as published, or RK4


class NonFiniteInputError(ValueError):
    """A controller was handed NaN or Inf; it refuses rather than output garbage."""


def require_finite(what: str, values: np.ndarray, names) -> None:
    if not np.isfinite(values).all():
        bad = [n for n, v in zip(names, values) if not math.isfinite(v)]
        raise NonFiniteInputError(f"{what} is not finite in {', '.join(bad)}")


def closest_approach(p, v, pos, vel, radius, horizon_s: float) -> np.ndarray:
    """Least clearance [m] (centre distance − obstacle radius) of each obstacle over the
    next horizon_s seconds, vehicle and obstacles held at their present velocities."""
    d, w = np.asarray(pos) - p, np.asarray(vel) - v
    ww = np.einsum("ij,ij->i", w, w)
    tau = np.clip(-np.einsum("ij,ij->i", d, w) / np.where(ww > 0, ww, 1.0), 0.0, horizon_s)
    return np.linalg.norm(d + tau[:, None] * w, axis=1) - np.reshape(radius, -1)


def slot_rows(pos, vel, acc, radius) -> np.ndarray:
    """One slot row per obstacle (layout.obstacle_slot_fields: centre, velocity,
    acceleration, radius, active = 1): (k, fields) for pos (k, dim), or (n, k, fields) for
    pos (n, k, dim) at n times with the rest constant. Refuses non-finite values, naming
    the obstacles."""
    pos = np.asarray(pos, dtype=float)
    dim, lead = pos.shape[-1], pos.shape[:-1]
    block = np.concatenate([pos, *(np.broadcast_to(np.reshape(a, (-1, w)), lead + (w,))
                                   for a, w in ((vel, dim), (acc, dim), (radius, 1))),
                            np.ones(lead + (1,))], axis=-1)
    if not np.isfinite(block).all():
        bad = sorted({int(i) for i in np.argwhere(~np.isfinite(block))[:, -2]})
        raise NonFiniteInputError(f"obstacle state is not finite for obstacle(s) {bad}")
    return block


class ObstacleSlots:
    """The generated controller's K obstacle slots, filled each step from any number of
    obstacles: all of them when they fit, else the K of least :func:`closest_approach`
    over the look-ahead (what the MPC's horizon can reach). The chosen ones keep their
    given order, so an obstacle keeps its slot while the selection is unchanged."""

    def __init__(self, slots: np.ndarray, dim: int, horizon_s: float):
        self.slots, self.horizon_s = slots, horizon_s
        self.p_idx, self.v_idx = position_velocity_indices(dim)
        self._pending = None
        self.every = np.zeros((0, slots.shape[1]))  # every obstacle set, as slot rows

    def set(self, pos, vel, acc, radius) -> None:
        """Obstacles of this step; more than the slots are selected at :meth:`fill`."""
        dim = len(self.p_idx)
        self.every = block = slot_rows(np.reshape(pos, (-1, dim)), vel, acc, radius)
        if len(block) <= len(self.slots):
            self._write(block)
            self._pending = None
        else:
            self._pending = block

    def fill(self, x: np.ndarray) -> None:
        """Select the K most relevant of the pending obstacles for the vehicle state x."""
        if self._pending is None:
            return
        block, dim = self._pending, len(self.p_idx)
        near = closest_approach(x[self.p_idx], x[self.v_idx], block[:, :dim],
                                block[:, dim:2 * dim], block[:, 3 * dim], self.horizon_s)
        keep = np.sort(np.argsort(near, kind="stable")[:len(self.slots)])
        self._write(block[keep])

    def _write(self, block: np.ndarray) -> None:
        self.slots[:len(block)] = block
        self.slots[len(block):] = 0.0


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


class _Generated:
    """A generated controller's runtime parameter vector ``p``, validated on every change,
    and the wall time of its last generated-function call (``call_ns``, through cffi)."""

    call_ns = 0
    switches = SWITCH_PARAMETERS
    validated = staticmethod(with_overrides)

    def _init_params(self, defaults: dict[str, float], overrides) -> None:
        """`defaults`: the manifest's, which also set the ranges (runtime_ranges)."""
        self.ranges = runtime_ranges(defaults)
        self._set(defaults, overrides)

    def _set(self, current: dict[str, float], overrides) -> None:
        params = self.validated(self.name, current, overrides, self.ranges)
        self.check(params)
        self.params = params
        self.fn.inputs["p"][:] = [self.params[f] for f in self.fn.fields["p"]]

    def check(self, params: dict[str, float]) -> None:
        """Rules across parameters, beyond each one's range (none here)."""

    def set_params(self, overrides: dict[str, float]) -> None:
        """Change parameters between steps; on a bad value nothing changes."""
        self._set(self.params, overrides)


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
        pos = np.reshape(pos, (-1, self.dim))
        n = len(pos)
        if n > self.obstacles_max:
            raise ValueError(f"{self.name}: {n} obstacles, the onboard step takes at most "
                             f"{self.obstacles_max}")
        o, d = self._obstacles, self.dim
        o[:n] = 0.0
        o[:n, :d] = pos
        o[:n, 3:3 + d] = np.reshape(vel, (-1, d))
        o[:n, 6:6 + d] = np.reshape(acc, (-1, d))
        o[:n, 9] = np.reshape(radius, -1)
        self._in.n_obstacles = n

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


def look_ahead_s(manifest: dict) -> float:
    """How far ahead obstacle relevance is judged: the MPC's horizon N·T (1.5 s), for the
    closed form too, so both controllers rank obstacles alike."""
    mpc = manifest["parameters"]["mpc"]
    return mpc["horizon"] * mpc["ts_s"]


def manifest_parameters(cls, values: dict):
    """A codegen.params dataclass from the manifest's JSON of it (lists back to tuples)."""
    return cls(**{k: tuple(v) if isinstance(v, list) else v for k, v in values.items()})


def hover_input(manifest: dict) -> np.ndarray:
    """u = [U1, U2] that holds the planar vehicle still (codegen.mpc.hover_input)."""
    from codegen.mpc import hover_input as hover
    from codegen.params import Vehicle
    return np.array(hover(manifest_parameters(Vehicle, manifest["parameters"]["vehicle"])))


def shifted_plan(w: np.ndarray, n_u: int) -> np.ndarray:
    """A plan [u_0 … u_{N−1}, s] advanced one step, its last input repeated, slacks 0:
    the warm start the generated solvers compute themselves (codegen.mpc.Problem.shifted)."""
    u = w[:n_u]
    return np.concatenate([u[2:], u[-2:], np.zeros(len(w) - n_u)])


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

    def call(self) -> None:
        pb, i = self.problem, self.inputs
        P = np.concatenate([i[k] for k in ("x0", "u_prev", "ref", "obs", "p")])
        sol = self.solver(x0=shifted_plan(i["w_prev"], self.n_u), p=P, lbx=pb.lbw,
                          ubx=pb.ubw, lbg=pb.lbg, ubg=pb.ubg)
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


def segments_enter(path, centres, axes) -> bool:
    """Whether the polyline `path` (N, 2) enters any of the ellipses (centres and
    semi-axes, (n, 2)): in each ellipse's unit-circle coordinates, a segment's nearest
    point to the origin lies inside."""
    p = (np.asarray(path, float)[None, :, :] - np.asarray(centres)[:, None, :]) / \
        np.asarray(axes)[:, None, :]
    a, b = p[:, :-1], p[:, 1:]
    ab = b - a
    ll = (ab * ab).sum(-1)
    s = np.clip(-(a * ab).sum(-1) / np.where(ll > 0, ll, 1.0), 0.0, 1.0)
    near = a + s[..., None] * ab
    return bool(((near ** 2).sum(-1) < 1.0).any() or ((p ** 2).sum(-1) < 1.0).any())


def detour_hull(origin, direction, points, side=None, end=None):
    """A group's detour (wall_detour): the convex hull of its keep-out boundary `points`
    (m, 2) and of two points on the line through `origin` along `direction`, as far
    before and after the group as the group reaches across the line on its `side` (±1
    along n ⟂ direction; None: the nearer side), so the ramps are at most 45°; the one
    after comes no further than `end` (a held end on the line, if not before the group's
    back), so a reference that holds there is not moved. Returns (A, b, push, side):
    inside is A p + b < 0, `push` = side·n; None if the group lies to one side of the
    line."""
    d = np.asarray(direction, float) / np.linalg.norm(direction)
    normal = np.array([-d[1], d[0]])
    across, along = (points - origin) @ normal, (points - origin) @ d
    if across.max() <= 0 or across.min() >= 0:
        return None
    if side is None:
        side = 1.0 if across.max() <= -across.min() else -1.0
    reach = (side * across).max()
    after = along.max() + reach
    if end is not None:
        after = max(along.max(), min(after, (end - origin) @ d))
    ramps = origin + np.outer([along.min() - reach, after], d)
    hull = ConvexHull(np.vstack([points, ramps]))
    return hull.equations[:, :2], hull.equations[:, 2], side * normal, side


def push_out(ref, A, b, push) -> np.ndarray:
    """The points of `ref` (N, 2) inside the hull A p + b < 0 moved along `push` to its
    edge; a copy."""
    out = np.array(ref, dtype=float)
    inside = (out @ A.T + b < 0).all(axis=1)
    rate = A @ push
    exits = np.where(rate > 0, -(out[inside] @ A.T + b) / np.where(rate > 0, rate, 1.0),
                     np.inf).min(axis=1)
    out[inside] += exits[:, None] * push
    return out


def wall_detour(ref, centres, axes, direction, passing: dict | None = None,
                ids=None, ahead=None) -> np.ndarray:
    """The horizon's reference positions `ref` (N, 2) taken round each group of
    overlapping keep-out ellipses (overlapping_groups; centres and semi-axes, (n, 2))
    that the reference itself reaches: its polyline, through the horizon's points and
    the reference's positions `ahead` (M, 2) beyond it if given, and so to its held end
    if it holds within them, enters one of the group's keep-outs. The detour is
    detour_hull's, from the line through ref[0] along `direction` (None: a held
    reference, which starts no detour): each point in that hull moves across the line,
    to the hull's edge on the group's nearer side. The edge leaves the line and returns
    to it, so one horizon's detour is continuous; points outside every hull are
    unchanged. `passing` (kept by the caller between steps, updated in place) holds each
    group's hull, keyed by the `ids` (default: indices) of its ellipses, for as long as
    a horizon point is in it: the side and the line are chosen once, when the reference
    first reaches the group, so a group is passed on one side along one edge, and
    consecutive horizons move the same reference point alike. Returns a copy."""
    ref = np.asarray(ref, dtype=float)
    centres, axes = np.asarray(centres, float), np.asarray(axes, float)
    ids = np.arange(len(centres)) if ids is None else np.asarray(ids)
    held = {} if passing is None else passing
    edges = ellipse_edges(centres, axes, DETOUR_EDGE_SAMPLES)
    path = ref if ahead is None else np.vstack([ref, ahead])
    out, still = ref.copy(), {}
    end = path[-1] if (path[-1] == path[-2]).all() else None  # it shows the hold
    for group in overlapping_groups(centres, axes, edges):
        key = tuple(int(i) for i in ids[group])
        line = held.get(key)  # (origin, direction, side) once reached
        if line is None:
            if direction is None or not segments_enter(path, centres[group], axes[group]):
                continue
            line = (ref[0].copy(), np.array(direction, float), None)  # ref may be a view
        hull = detour_hull(line[0], line[1], edges[group].reshape(-1, 2), line[2], end)
        if hull is None:
            continue
        moved = push_out(out, *hull[:3])
        if (moved != out).any():
            still[key] = (line[0], line[1], hull[3])
        out = moved
    held.clear()
    held.update(still)
    return out


CALL_FAILED = -1  # harness status: the generated call itself returned non-zero
FALLBACK_KINDS = {0: "none", 1: "previous_plan", 2: "least_violation", 3: "escape"}


def escape_point(pos, rows, dim: int, delta: float, step_m: float) -> np.ndarray:
    """Where the MPC's last resort steers from position `pos`: pushed, for each obstacle
    (slot rows, every one set) whose keep-out δ + r it is in, straight away from the
    obstacle's centre by the depth, the sum capped at step_m [m]; `pos` itself when it is
    in none (the LQR then only brakes)."""
    d = pos - rows[:, :dim]
    dist = np.linalg.norm(d, axis=1)
    depth = np.maximum(delta + rows[:, 3 * dim] - dist, 0.0)
    away = d / np.where(dist > 0, dist, 1.0)[:, None]
    away[dist == 0, -1] = -1.0  # at a centre: up (NED), any direction would do
    push = (depth[:, None] * away).sum(axis=0)
    size = np.linalg.norm(push)
    return pos + (push * min(1.0, step_m / size) if size > 0 else push)


def hold_gain(manifest: dict, period_s: float) -> np.ndarray:
    """Discrete LQR gain K (u = u_hover − K (x − x_hold)) of the planar vehicle linearised
    at hover and held for one control period: the position-hold fallback of the MPCs.

    The hover linearisation is a chain of integrators (A⁴ = 0), so one RK4 step of the
    period (codegen.models) is its exact zero-order-hold discretisation.
    """
    import casadi as ca  # the linearisation only, once per controller

    from codegen.models import planar_dynamics, rk4_step
    from codegen.mpc import riccati_fixed_point
    from codegen.params import Vehicle
    vehicle = manifest_parameters(Vehicle, manifest["parameters"]["vehicle"])
    x, u = ca.SX.sym("x", 6), ca.SX.sym("u", 2)
    step = rk4_step(lambda x_, u_: planar_dynamics(x_, u_, vehicle), x, u, period_s)
    jac = ca.Function("hold_jac", [x, u], [ca.jacobian(step, x), ca.jacobian(step, u)])
    A, B = (np.array(m) for m in jac(np.zeros(6), hover_input(manifest)))
    mpc = manifest["parameters"]["mpc"]
    Q = np.diag(1 / np.square(mpc["hold_state_scale"]))
    R = np.diag(1 / np.square(mpc["hold_input_scale"]))
    P = riccati_fixed_point(A, B, Q, R)
    return np.linalg.solve(R + B.T @ P @ B, B.T @ P @ A)


class NMPC(_Generated):
    """MPC-DC / MPC-CBF (paper §III-B) with a selectable solver and a defined fallback.

    Solvers: "sqp" (generated Gauss–Newton SQP to tolerance), "rti" (the same, one QP per
    step), "ipopt-c" (IPOPT as generated C), "ipopt" (IPOPT from Python). A solve whose
    status is infeasible or numerical_failure, whose generated call fails (call_failed),
    or whose input is not finite, is not applied: the controller flies the next input of
    its previous plan instead (the shifted previous plan) and counts a fallback. After
    ``stale_plan_steps`` (codegen.params.MPC) such steps it flies the solve's own plan if
    the solve only needed safety slack (the exact-penalty, least-violation plan: it steers
    out of the violation of δ, never through the hard floor), and otherwise escapes: the
    LQR of :func:`hold_gain` brakes towards a point pushed out of every keep-out it is
    in (:meth:`escape`).
    ``fallback_kind`` says which (FALLBACK_KINDS).
    """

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
        function = {"ipopt-c": cfg["ipopt_function"]}.get(
            solver, cfg["rk4_function"] if prediction == "rk4" else cfg["function"])
        fn = CompiledFunction(function, folder)
        self.fn = (_IpoptFromPython(fn, cfg["safety"], manifest["parameters"])
                   if solver == "ipopt" else fn)
        mpc = manifest["parameters"]["mpc"]
        self.horizon, self.stale_plan_steps = mpc["horizon"], mpc["stale_plan_steps"]
        self.cold_restart = mpc["cold_restart"]
        # the wall detour's keep-outs: MPC-DC's circle δ + r, the CBF's ellipse (δ + r)·shape
        self.detour_margin_m = mpc["detour_margin_m"] if mpc["wall_detour"] else None
        self.keep_out_shape = keep_out_shape(cfg["safety"], mpc, dim)
        self.status_names = {**fn.meta["baked"]["status"], str(CALL_FAILED): "call_failed"}
        self.floor_m = mpc["floor_margin_m"] if mpc["hard_floor"] else None
        self._init_params(cfg["p"], overrides)
        self.hover = hover_input(manifest)
        self.hold_k = hold_gain(manifest, self.period_s)
        self.escape_step_m = mpc["escape_step_m"]
        self.rest_at = None  # the last resort's point of rest, once no plan can be flown
        self.u_low = np.array([-mpc["u1_max_n_m"], mpc["u2_range_n"][0]])
        self.u_high = np.array([mpc["u1_max_n_m"], mpc["u2_range_n"][1]])
        ins = self.fn.inputs
        ins["max_iter"][0] = 1 if solver == "rti" else mpc["sqp_max_iter"]
        self.plan = np.concatenate([np.tile(self.hover, self.horizon),
                                    np.zeros(len(ins["w_prev"]) - 2 * self.horizon)])
        self.plan_left = 0  # failed steps the plan may still be flown + 1 (≤ 0: hold)
        # the last solve's final QP active set, which the next solve starts from (shifted
        # as the plan is); none after a failed solve, whose plan is not this solve's
        self.active = np.zeros_like(ins["active_prev"])
        self.u_prev = self.hover.copy()
        self.slots = mpc["obstacle_slots"]
        self.passing = {}  # the wall detour's groups being passed, and their hulls
        self.obstacles = ObstacleSlots(ins["obs"].reshape(self.slots, -1), dim,
                                       look_ahead_s(manifest))
        self.outputs = {"u": np.zeros(2), "status": np.zeros(1), "iterations": np.zeros(1),
                        "fallback": np.zeros(1), "fallback_kind": np.zeros(1),
                        "cost": np.zeros(1), "slack": np.zeros(1), "limit_slack": np.zeros(1),
                        "restart": np.zeros(1)}

    def check(self, params: dict[str, float]) -> None:
        if self.floor_m is not None and params["delta"] < params["r_vehicle"] + self.floor_m:
            raise ValueError(
                f"{self.name}: delta ({params['delta']:g} m) must be at least r_vehicle "
                f"({params['r_vehicle']:g} m) + the floor margin ({self.floor_m:g} m): the soft "
                f"keep-out lies outside the hard floor")

    def set_obstacles(self, pos, vel, acc, radius) -> None:
        self.obstacles.set(pos, vel, acc, radius)

    def escape(self, x: np.ndarray) -> np.ndarray:
        """The last resort, when no plan can be flown: the LQR about hover (hold_gain)
        towards rest at a point outside the keep-outs, clipped to the MPC's input bounds.
        The point is the vehicle's position at the first such step, then the point kept,
        each time pushed out of the keep-outs it is in (escape_point): the vehicle brakes
        and steers away from the obstacles around it, not to where it is."""
        self.rest_at = escape_point(x[[0, 2]] if self.rest_at is None else self.rest_at,
                                    self.obstacles.every, 2, self.params["delta"],
                                    self.escape_step_m)
        err = x.copy()
        err[[0, 2]] -= self.rest_at
        return np.clip(self.hover - self.hold_k @ err, self.u_low, self.u_high)

    def step(self, t: float, x: np.ndarray, reference_at) -> np.ndarray:
        """Solve at time t from state x; reference_at(times) gives [O_d, Ȯ_d, Ö_d] at each
        of an array of times, (n, 6)."""
        ins, out = self.fn.inputs, self.fn.outputs
        require_finite("state", x, self.fn.fields["x0"])
        N = self.horizon
        detour = self.detour_margin_m is not None  # it looks two horizons further ahead
        path = reference_at(t + np.arange(1, (3 if detour else 1) * N + 1) * self.period_s)
        ref = ins["ref"].reshape(N, 3)
        ref[:, :2] = path[:N, :2]  # positions along the horizon, θ_ref = 0
        require_finite("reference", ins["ref"], self.fn.fields["ref"])
        ins["x0"][:], ins["u_prev"][:], ins["w_prev"][:] = x, self.u_prev, self.plan
        ins["active_prev"][:] = self.active
        self.obstacles.fill(x)
        if detour:
            self.detour(ref, path[N:, :2])
        t0 = time.perf_counter_ns()
        status = self._call()
        restart = 0
        if self.cold_restart and self._rank(status)[0] > 0:
            status, restart = self._restart(status)
        self.call_ns = time.perf_counter_ns() - t0
        finite = bool(np.isfinite(out["w"]).all())
        ok = status in (0, 1) and finite
        self.active[:] = out["active"] if ok else 0
        if ok:
            self.plan[:] = out["w"]
            self.plan_left = self.stale_plan_steps + 1
            self.rest_at = None
            u, kind = out["w"][:2], 0
        else:  # the shifted previous plan, then the least-violation plan or the escape
            self.plan[:] = shifted_plan(self.plan, 2 * self.horizon)
            self.plan_left -= 1
            if self.plan_left > 0:
                u, kind = self.plan[:2], 1
            elif status == 2 and finite:  # solved, but needs slack
                self.plan[:] = out["w"]
                self.rest_at = None
                u, kind = out["w"][:2], 2
            else:
                u, kind = self.escape(x), 3
        o = self.outputs
        o["u"][:] = u
        o["status"][0] = status
        o["iterations"][0] = out["iterations"][0] if status != CALL_FAILED else 0
        o["fallback"][0], o["fallback_kind"][0] = (not ok), kind
        o["cost"][0], o["slack"][0], o["limit_slack"][0] = (
            (out["cost"][0], out["slack"][0], out["limit_slack"][0])
            if status != CALL_FAILED else (np.nan, np.nan, np.nan))
        o["restart"][0] = restart
        self.u_prev[:] = u
        return o["u"]

    def detour(self, ref: np.ndarray, ahead=None) -> None:
        """Move the horizon's reference positions (ref (N, 3), in place) round the walls of
        the static obstacles among all those set (wall_detour), keep-outs grown by
        detour_margin_m; a group's side and line are held while it is passed
        (self.passing). `ahead` (M, 2): the reference's positions after the horizon, so a
        group is reached, and its ramp begun, before the horizon's points are in it.
        Static: moving less than detour_margin_m over the horizon at the given velocity
        and acceleration; moving obstacles are left out, their groups change as they move.
        A held reference (no travel over the horizon) starts no detour: it is a point to
        reach, not a path."""
        # every obstacle, not only the slots': the groups must not change with the selection
        dim, rows = self.dim, self.obstacles.every  # rows: centre, velocity, acc., r, active
        span = self.horizon * self.period_s
        drift = (np.linalg.norm(rows[:, dim:2 * dim], axis=1) * span
                 + 0.5 * np.linalg.norm(rows[:, 2 * dim:3 * dim], axis=1) * span ** 2)
        static = np.flatnonzero(drift < self.detour_margin_m)
        if len(static) < 2:
            self.passing.clear()
            return
        travel = ref[-1, :2] - ref[0, :2]
        axes = ((self.params["delta"] + rows[static, 3 * dim:3 * dim + 1])
                * self.keep_out_shape + self.detour_margin_m)
        ref[:, :2] = wall_detour(ref[:, :2], rows[static, :dim], axes,
                                 travel if np.linalg.norm(travel) > 1e-6 else None,
                                 self.passing, static, ahead)

    def _call(self) -> int:
        """One generated solve on the inputs as set; its status (CALL_FAILED if the call
        itself failed: its QP solver gave up, and there is no plan)."""
        try:
            self.fn.call()
        except RuntimeError:
            return CALL_FAILED
        return int(self.fn.outputs["status"][0])

    def _rank(self, status: int) -> tuple[int, float]:
        """Which of two solves to keep, the lesser: flyable (converged, iteration limit,
        finite) first, then needing safety slack only, then no usable plan; within a
        class, the lower penalised objective."""
        out = self.fn.outputs
        if status == CALL_FAILED or not np.isfinite(out["w"]).all():
            return 2, math.inf
        cost = float(out["cost"][0])
        return (0 if status in (0, 1) else 1 if status == 2 else 2,
                cost if math.isfinite(cost) else math.inf)

    def _restart(self, status: int) -> tuple[int, int]:
        """Solve again from the cold plan (the last applied input held over the horizon,
        slacks 0, no active set) and keep the better solve (_rank). Returns the kept
        solve's status and the restart's outcome: 1 the first solve kept, 2 the restart."""
        ins, out = self.fn.inputs, self.fn.outputs
        first, first_rank = {k: v.copy() for k, v in out.items()}, self._rank(status)
        ins["w_prev"][:2 * self.horizon] = np.tile(self.u_prev, self.horizon)
        ins["w_prev"][2 * self.horizon:] = 0.0
        ins["active_prev"][:] = 0.0
        second = self._call()
        if self._rank(second) < first_rank:
            return second, 2
        for k, v in first.items():
            out[k][:] = v
        return status, 1
