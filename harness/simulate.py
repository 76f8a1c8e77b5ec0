"""Closed-loop simulation: generated controller at control rate, generated plant below it.

Whoever steps the physics owns time: the loop advances in whole physics periods (1 ms),
records every one of them, and calls the controller every control period (an integer
number of physics periods: 1 for the closed form, 100 for the MPCs).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from harness.controllers import NMPC, ClosedFormCBF, controller_config, with_vehicle_radius
from harness.generated import GENERATED, CompiledFunction, load_manifest
from harness.scenario import AXES, Scenario

DIVERGED = 1e6  # |state component| beyond which a run is declared diverged (m, m/s, rad)


def seconds(t_us: int) -> float:
    """Time on the one simulation clock (integer µs), in seconds: the offline loop and the
    SITL vehicle convert it the same way, so both hand controllers the same floats."""
    return t_us * 1e-6


# Physics samples one flight may hold: its arrays (state, reference, outputs) take about
# 0.4 KB per sample, so 4 GB at this bound.
MAX_SAMPLES = 10_000_000


class SimulationError(RuntimeError):
    """The closed loop cannot start or went wrong (diverged, obstacle inside boundary)."""


class Diverged(SimulationError):
    """The plant state left the finite region (non-finite or beyond DIVERGED) at the end
    of physics period `period` (counted from the start of the flight, or of the block
    flown)."""

    def __init__(self, period: int = 0):
        super().__init__(f"plant state non-finite or beyond {DIVERGED:g}")
        self.period = period


def check_states(states: np.ndarray, first_period: int = 0) -> None:
    """Diverged at the first row of `states` (one per physics period) that is non-finite or
    beyond DIVERGED."""
    if np.abs(states).max(initial=0.0) < DIVERGED:  # NaN compares False: checked below
        return
    bad = ~np.all(np.abs(states) < DIVERGED, axis=-1)  # also catches NaN
    if bad.any():
        raise Diverged(first_period + int(np.argmax(bad)))


@dataclass
class SimResult:
    scenario: Scenario
    controller: str
    params: dict[str, float]
    state_fields: tuple[str, ...]
    t: np.ndarray  # (n,) s, one sample per physics period
    state: np.ndarray  # (n, nx)
    ref: np.ndarray  # (n, 3·dim): O_d, Ȯ_d, Ö_d
    obstacles: np.ndarray  # (n, n_obs, dim) obstacle centres
    control_index: np.ndarray  # (n,) the control step in force at each sample
    u: np.ndarray  # (m, nu) plant input commanded at each control step
    # (m,) wall time of each control step; in the generated closed loop (fast path) the
    # call's time per period, controller and plant together
    decision_s: np.ndarray
    execution_s: float  # wall time of the whole closed loop
    info: dict[str, np.ndarray] = field(default_factory=dict)  # per control step
    plant_substep_s: float = 0.0
    solver: str | None = None
    status_names: dict[str, str] | None = None  # solver status code → name (MPCs)
    plant_name: str = ""
    plant_inputs: dict[str, np.ndarray] = field(default_factory=dict)  # (m, size) or constant
    loop_s: float | None = None  # the fast path's C loop alone, wall time (else None)

    @property
    def position(self) -> np.ndarray:
        return self.state[:, [self.state_fields.index(a) for a in AXES[self.scenario.dim]]]


def make_controller(name: str, dim: int, overrides=None, solver: str | None = None,
                    prediction: str | None = None, folder: Path = GENERATED):
    if name.startswith("mpc-"):
        return NMPC(name, dim, overrides, solver or "sqp", prediction or "euler", folder)
    if solver is not None or prediction is not None:
        raise ValueError(f"{name} has no solver or prediction model to choose (MPCs only)")
    return ClosedFormCBF(name, dim, overrides, folder)


def _check_start(scenario: Scenario) -> None:
    """Refuse a run whose vehicle starts in contact with an obstacle. A start inside the
    closed form's safety boundary but clear of the obstacle flies: its recovery term
    pushes the vehicle out (docs/deviations.md, "Closed-form fixes")."""
    if not scenario.obstacles:
        return
    pos, *_ = scenario.obstacles_at(0.0)
    gap = (np.linalg.norm(pos - np.asarray(scenario.initial.position_m), axis=1)
           - scenario.obstacle_radii - scenario.vehicle_radius_m)
    touching = np.flatnonzero(gap < 0)
    if touching.size:
        raise SimulationError(
            f"{scenario.name}: obstacle(s) {touching.tolist()} start in contact with the "
            f"vehicle (clearance {np.round(gap[touching], 4).tolist()} m); move them or the "
            f"initial position")


class Airframe:
    """A generated controller over the generated plant it flies: the one step code path
    of the offline simulator and of the SITL vehicle (firmware_sim), so that the two
    agree to rounding.

    :meth:`decide` runs one control step and latches its command into the plant;
    :meth:`advance` integrates one physics period under the latched command, and
    :meth:`fly_control_period` every period of one control step.
    """

    def __init__(self, controller: str, dim: int, overrides: dict | None = None,
                 solver: str | None = None, prediction: str | None = None,
                 folder: Path = GENERATED):
        self.ctrl = make_controller(controller, dim, overrides, solver, prediction, folder)
        self.plant = CompiledFunction(self.ctrl.plant_name, folder)
        baked = self.plant.meta["baked"]
        self.physics_period_s = baked["substeps"] * baked["h_default_s"]
        per_control = self.ctrl.period_s / self.physics_period_s
        if abs(per_control - round(per_control)) > 1e-9 or round(per_control) < 1:
            raise SimulationError(f"control period {self.ctrl.period_s} s is not a whole "
                                  f"multiple of the physics period {self.physics_period_s} s")
        self.per_control = round(per_control)
        self.physics_period_us = round(self.physics_period_s * 1e6)
        self.state_fields = self.plant.fields["x"]
        self.config = controller_config(load_manifest(folder), controller, dim)
        # The plant over a whole control period in one call (codegen.loop.plant_periods)
        self.plant_periods = (CompiledFunction(self.config["plant_periods"], folder)
                              if self.config.get("plant_periods") else None)
        if self.plant_periods and self.plant_periods.columns["x_next"] != self.per_control:
            raise SimulationError(f"{self.plant_periods.name} flies "
                                  f"{self.plant_periods.columns['x_next']} periods, a control "
                                  f"period has {self.per_control}")
        self.set_substep_division(1)
        # Plant inputs the controller outputs each step (u or an attitude setpoint); the
        # rest (the inner loop's gains) are the controller's runtime parameters.
        self.commanded = [k for k in self.plant.inputs if k in self.ctrl.outputs]
        self.gains = sorted(self.plant.inputs.keys() - {"x", "h", *self.commanded})
        self._latch_gains()

    def _latch_gains(self) -> None:
        for k in self.gains:
            self.plant.inputs[k][:] = [self.ctrl.params[f] for f in self.plant.fields[k]]

    def set_params(self, overrides: dict[str, float]) -> None:
        """Change runtime parameters in flight (validated; nothing changes on error)."""
        self.ctrl.set_params(overrides)
        self._latch_gains()

    def set_substep_division(self, refine: int) -> None:
        self.refine = refine
        self.plant.inputs["h"][0] = self.plant.meta["baked"]["h_default_s"] / refine

    def decide(self, t: float, x: np.ndarray, reference_at, pos, vel, acc, radii) -> int:
        """One control step at time t [s]; returns its decision time [ns]."""
        t0 = time.perf_counter_ns()
        self.ctrl.set_obstacles(pos, vel, acc, radii)
        self.ctrl.step(t, x, reference_at)
        decision = time.perf_counter_ns() - t0
        self.latch(self.ctrl.outputs)
        return decision

    def latch(self, outputs: dict) -> None:
        """Hold a control step's command (`outputs` of the controller) in the plant."""
        for k in self.commanded:
            self.plant.inputs[k][:] = outputs[k]

    def _integrate(self, x: np.ndarray) -> np.ndarray:
        for _ in range(self.refine):
            self.plant.inputs["x"][:] = x
            self.plant.call()
            x = self.plant.outputs["x_next"]
        return x.copy()

    def advance(self, x: np.ndarray) -> np.ndarray:
        """The state one physics period on; Diverged if it is non-finite or beyond DIVERGED."""
        x = self._integrate(x)
        check_states(x)
        return x

    def fly_control_period(self, x: np.ndarray) -> np.ndarray:
        """The state after each physics period of one control step, (per_control, nx), under
        the latched command: one generated call where the plant over a control period is
        generated and the substep is not divided, else one call per period. Diverged at
        the first bad period."""
        if self.plant_periods is None or self.refine != 1:
            states = np.empty((self.per_control, len(x)))
            for j in range(self.per_control):
                x = states[j] = self._integrate(x)
                check_states(x, j)
            return states
        ins = self.plant_periods.inputs
        for k in ins:
            ins[k][:] = self.plant.inputs[k]
        ins["x"][:] = x
        self.plant_periods.call()
        states = self.plant_periods.rows("x_next").copy()
        check_states(states)
        return states


class _ClosedLoop:
    """The closed form's offline flight in C (csrc/closed_loop.c): its onboard step and
    the plant at every physics period with no Python between them, the onboard step
    deciding all it decides on the step path (ranking, held points, the wall detour)."""

    def __init__(self, air: Airframe, folder: Path):
        self.air = air
        self.transition, self.advance = (CompiledFunction(f, folder)
                                         for f in air.config["plant_parts"])

    @staticmethod
    def applies(air: Airframe, scenario: Scenario) -> bool:
        return (isinstance(air.ctrl, ClosedFormCBF) and air.per_control == 1
                and air.refine == 1)

    def fly(self, scenario: Scenario, m: int, refs: np.ndarray, centres: np.ndarray,
            state: np.ndarray, out: dict, decision: np.ndarray) -> None:
        """Fly m periods from state[0]; refs and obstacle centres at each."""
        ctrl, plant, ffi = self.air.ctrl, self.air.plant, self.air.ctrl.ffi
        dim, n = centres.shape[-1], len(scenario.obstacles)
        _, vel, acc = scenario.obstacles_at(0.0)
        moving = bool(np.any(vel) or np.any(acc))  # static: one set of obstacles for all
        obstacles = np.zeros((m if moving else 1, n, 10))  # quadcbf_obstacle
        obstacles[:, :, :dim] = centres[:m] if moving else centres[:1]
        obstacles[:, :, 3:3 + dim] = np.reshape(vel, (-1, dim))
        obstacles[:, :, 6:6 + dim] = np.reshape(acc, (-1, dim))
        obstacles[:, :, 9] = scenario.obstacle_radii
        ctrl.set_obstacles(centres[0], vel, acc, scenario.obstacle_radii)  # ≤ the most
        t = seconds(np.arange(m) * self.air.physics_period_us)
        periods = ctrl.lib.quadcbf_cbf_detour_period(ctrl.model, t[-1]) + 1
        windows = np.stack([ctrl.window(k, scenario.reference_at) for k in range(periods)])
        outs, ns = ffi.new("quadcbf_cbf_out[]", m), np.zeros(m)
        phi = self.transition.evaluate(k_att=plant.inputs["k_att"], h=plant.inputs["h"])["phi"]
        work = self.advance.meta["work"]
        ptr = lambda a, kind="double*": ffi.cast(kind, ffi.from_buffer(a))  # noqa: E731
        flown = np.ascontiguousarray(refs[:m])
        t0 = time.perf_counter()
        flown_to = ctrl.lib.quadcbf_fly_cbf(
            ctrl.state, ffi.cast("quadcbf_generated_fn", self.advance._fn), ptr(phi),
            ffi.new("const double*[]", work["sz_arg"]), ffi.new("double*[]", work["sz_res"]),
            self.advance._iw, self.advance._w, m, ptr(t), ptr(flown), flown.shape[1],
            ptr(windows), ptr(obstacles, "quadcbf_obstacle*"), n, n if moving else 0,
            ptr(state), outs, ptr(ns))
        self.loop_s = time.perf_counter() - t0
        steps = np.frombuffer(ffi.buffer(outs), dtype=ctrl.out_dtype)
        for k, v in out.items():
            v[:m] = steps[k].reshape(m, -1)
        decision[:] = ns * 1e-9
        check_states(state[1:flown_to + 1])
        if flown_to < m:  # refused: the step path's error, from the step's own message
            i = flown_to
            ctrl.set_obstacles(obstacles[i if moving else 0, :, :dim], vel, acc,
                               scenario.obstacle_radii)
            ctrl.step(t[i], state[i], scenario.reference_at)
            raise SimulationError(f"{scenario.name}: the onboard step stopped at period {i}")


def _fly_steps(air: Airframe, scenario: Scenario, state: np.ndarray, out: dict,
               recorded: dict, decision: np.ndarray, steps: np.ndarray | None = None) -> None:
    """The step path: Airframe.decide, then the plant over the control period; `steps`
    (m, its size) gets each control step's onboard input struct."""
    ctrl, per = air.ctrl, air.per_control
    for i in range(len(decision)):
        t, x = seconds(i * per * air.physics_period_us), state[i * per]
        decision[i] = air.decide(t, x, scenario.reference_at, *scenario.obstacles_at(t),
                                 scenario.obstacle_radii) * 1e-9
        for k, v in out.items():
            v[i] = ctrl.outputs[k]
        for k, v in recorded.items():
            v[i] = ctrl.fn.inputs[k]
        if steps is not None:
            steps[i] = ctrl.step_input()
        try:
            state[i * per + 1:(i + 1) * per + 1] = air.fly_control_period(x)
        except Diverged as e:
            raise Diverged(i * per + e.period) from None


def simulate(scenario: Scenario, controller: str, *, overrides: dict | None = None,
             solver: str | None = None, prediction: str | None = None, refine: int = 1,
             record_inputs: bool = False, record_steps: bool = False, fast: bool = True,
             folder: Path = GENERATED) -> SimResult:
    """Fly `scenario` with `controller`; `refine` divides the plant substep (convergence
    check). `record_inputs` keeps every call's generated-function inputs in
    info["in.<name>"] (for timing on realistic warm starts); `record_steps` every control
    step's onboard input struct in info["step_in"] ((m, its size) bytes, for replaying the
    step: harness/onboard.py) and the parameters set on the step in info["step_params"].

    `fast` flies the closed form by its generated closed loop where it applies
    (_ClosedLoop.applies; not with refine or record_inputs) and an MPC's plant one control
    period per call; fast=False flies the step path, one plant call per period, as the
    SITL vehicle does. Both give the same result (tests/test_closed_loop.py).
    """
    overrides = with_vehicle_radius(controller, scenario.vehicle_radius_m, overrides)
    air = Airframe(controller, scenario.dim, overrides, solver, prediction, folder)
    ctrl, plant, per_control = air.ctrl, air.plant, air.per_control
    air.set_substep_division(refine)
    if not fast:  # the SITL vehicle's path: one plant call per physics period
        air.plant_periods = None
    _check_start(scenario)

    m = int(round(scenario.duration_s / ctrl.period_s))  # control steps
    n = m * per_control + 1  # physics samples, both ends included
    if m < 1:
        raise SimulationError(f"{scenario.name}: duration_s = {scenario.duration_s:g} s is "
                              f"less than one control period of {controller} "
                              f"({ctrl.period_s:g} s)")
    if n > MAX_SAMPLES:
        raise SimulationError(f"{scenario.name}: duration_s = {scenario.duration_s:g} s is "
                              f"{n:.3g} physics samples, more than one flight holds "
                              f"({MAX_SAMPLES:.0e}: "
                              f"{MAX_SAMPLES * air.physics_period_s / 3600:.1f} h); split "
                              f"it into shorter scenarios")
    loop = (_ClosedLoop(air, folder) if fast and not (record_inputs or record_steps)
            and _ClosedLoop.applies(air, scenario) else None)
    rows = m  # control steps the arrays hold
    sf = air.state_fields
    t = seconds(np.arange(rows * per_control + 1) * air.physics_period_us)
    state = np.empty((len(t), len(sf)))
    state[0] = scenario.initial_state(sf)
    decision = np.empty(m)
    out = {k: np.empty((rows, len(v))) for k, v in ctrl.outputs.items()}
    recorded = ({k: np.empty((m, len(v))) for k, v in ctrl.fn.inputs.items()}
                if record_inputs else {})
    steps = np.empty((m, ctrl.step_input().size), np.uint8) if record_steps else None
    t_run = time.perf_counter()
    ref, obstacles = scenario.reference_at(t), scenario.obstacles_at(t)[0]
    try:
        if loop:
            loop.fly(scenario, m, ref, obstacles, state, out, decision)
        else:
            _fly_steps(air, scenario, state, out, recorded, decision, steps)
    except Diverged as e:
        raise SimulationError(f"{scenario.name}/{controller}: diverged at t = "
                              f"{(e.period + 1) * air.physics_period_s:.3f} s ({e})") from None
    execution = time.perf_counter() - t_run
    t, state, ref, obstacles = t[:n], state[:n], ref[:n], obstacles[:n]
    out = {k: v[:m] for k, v in out.items()}
    control_index = np.minimum(np.arange(n) // per_control, m - 1)
    u = out.pop("u")
    held = {k: (u if k == "u" else out[k]).copy() for k in air.commanded}  # as latched
    return SimResult(scenario, controller, dict(ctrl.params), sf, t, state, ref, obstacles,
                     control_index, u, decision, execution,
                     {k: v.squeeze(1) if v.shape[1] == 1 else v for k, v in out.items()}
                     | {f"in.{k}": v for k, v in recorded.items()}
                     | ({"step_in": steps, "step_params": ctrl.param_settings()}
                        if record_steps else {}),
                     plant.inputs["h"][0], getattr(ctrl, "solver", None),
                     getattr(ctrl, "status_names", None), ctrl.plant_name,
                     held | {k: plant.inputs[k].copy() for k in air.gains},
                     getattr(loop, "loop_s", None))


def replay(res: SimResult, refine: int, folder: Path = GENERATED) -> np.ndarray:
    """Positions when the recorded plant commands are flown again, open loop, with the
    plant substep divided by `refine`: the integration error alone, with no controller to
    amplify it (a closed loop turns 1e-12 into a different active set or fallback)."""
    plant = CompiledFunction(res.plant_name, folder)
    baked = plant.meta["baked"]
    plant.inputs["h"][0] = baked["h_default_s"] / refine
    per_control = (len(res.t) - 1) // len(res.u)
    x = res.state[0].copy()
    axes = [res.state_fields.index(a) for a in AXES[res.scenario.dim]]
    out = np.empty((len(res.t), len(axes)))
    for i in range(len(res.u)):
        for k, v in res.plant_inputs.items():
            plant.inputs[k][:] = v[i] if v.ndim == 2 else v
        for j in range(i * per_control, (i + 1) * per_control):
            out[j] = x[axes]
            for _ in range(refine):
                plant.inputs["x"][:] = x
                plant.call()
                x = plant.outputs["x_next"].copy()
    out[-1] = x[axes]
    return out
