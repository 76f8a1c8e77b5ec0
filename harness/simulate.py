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

from harness.controllers import ClosedFormCBF, NMPC, with_vehicle_radius
from harness.generated import GENERATED, CompiledFunction
from harness.scenario import AXES, Scenario

DIVERGED = 1e6  # |state component| beyond which a run is declared diverged (m, m/s, rad)


def seconds(t_us: int) -> float:
    """Time on the one simulation clock (integer µs), in seconds: the offline loop and the
    SITL vehicle convert it the same way, so both hand controllers the same floats."""
    return t_us * 1e-6


class SimulationError(RuntimeError):
    """The closed loop cannot start or went wrong (diverged, obstacle inside boundary)."""


class Diverged(SimulationError):
    """The plant state left the finite region (non-finite or beyond DIVERGED)."""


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
    decision_s: np.ndarray  # (m,) wall time of each controller call
    execution_s: float  # wall time of the whole closed loop
    info: dict[str, np.ndarray] = field(default_factory=dict)  # per control step
    plant_substep_s: float = 0.0
    solver: str | None = None
    status_names: dict[str, str] | None = None  # solver status code → name (MPCs)
    plant_name: str = ""
    plant_inputs: dict[str, np.ndarray] = field(default_factory=dict)  # (m, size) or constant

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
    :meth:`advance` integrates one physics period under the latched command.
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

    def advance(self, x: np.ndarray) -> np.ndarray:
        """The state one physics period on; Diverged if it is non-finite or beyond DIVERGED."""
        for _ in range(self.refine):
            self.plant.inputs["x"][:] = x
            self.plant.call()
            x = self.plant.outputs["x_next"]
        if not np.all(np.abs(x) < DIVERGED):  # also catches NaN
            raise Diverged(f"plant state non-finite or beyond {DIVERGED:g}")
        return x.copy()


def simulate(scenario: Scenario, controller: str, *, overrides: dict | None = None,
             solver: str | None = None, prediction: str | None = None, refine: int = 1,
             record_inputs: bool = False, folder: Path = GENERATED) -> SimResult:
    """Fly `scenario` with `controller`; `refine` divides the plant substep (convergence
    check). `record_inputs` keeps every call's generated-function inputs in
    info["in.<name>"] (for timing on realistic warm starts)."""
    overrides = with_vehicle_radius(controller, scenario.vehicle_radius_m, overrides)
    air = Airframe(controller, scenario.dim, overrides, solver, prediction, folder)
    ctrl, plant, per_control = air.ctrl, air.plant, air.per_control
    air.set_substep_division(refine)
    _check_start(scenario)

    m = int(round(scenario.duration_s / ctrl.period_s))  # control steps
    n = m * per_control + 1  # physics samples, both ends included
    sf = air.state_fields
    x = scenario.initial_state(sf)
    radii = scenario.obstacle_radii
    state = np.empty((n, len(sf)))
    ref = np.empty((n, 3 * scenario.dim))
    obstacles = np.empty((n, len(radii), scenario.dim))
    u = np.empty((m, len(ctrl.outputs["u"])))
    decision = np.empty(m)
    info = {k: np.empty((m, len(v))) for k, v in ctrl.outputs.items() if k != "u"}
    recorded = ({k: np.empty((m, len(v))) for k, v in ctrl.fn.inputs.items()}
                if record_inputs else {})

    def record(j: int) -> None:
        t = seconds(j * air.physics_period_us)
        state[j], ref[j], obstacles[j] = x, scenario.reference_at(t), scenario.obstacles_at(t)[0]

    held = {k: np.empty((m, plant.inputs[k].size)) for k in air.commanded}
    t_run = time.perf_counter()
    for i in range(m):
        t = seconds(i * per_control * air.physics_period_us)
        decision[i] = air.decide(t, x, scenario.reference_at, *scenario.obstacles_at(t),
                                 radii) * 1e-9
        u[i] = ctrl.outputs["u"]
        for k in info:
            info[k][i] = ctrl.outputs[k]
        for k in recorded:
            recorded[k][i] = ctrl.fn.inputs[k]
        for k in air.commanded:
            held[k][i] = plant.inputs[k]
        for j in range(i * per_control, (i + 1) * per_control):
            record(j)
            try:
                x = air.advance(x)
            except Diverged as e:
                raise SimulationError(f"{scenario.name}/{controller}: diverged at t = "
                                      f"{(j + 1) * air.physics_period_s:.3f} s ({e})") from None
    record(n - 1)
    execution = time.perf_counter() - t_run
    control_index = np.minimum(np.arange(n) // per_control, m - 1)
    return SimResult(scenario, controller, dict(ctrl.params), sf,
                     np.arange(n) * air.physics_period_us * 1e-6,
                     state, ref, obstacles, control_index, u, decision, execution,
                     {k: v.squeeze(1) if v.shape[1] == 1 else v for k, v in info.items()}
                     | {f"in.{k}": v for k, v in recorded.items()},
                     plant.inputs["h"][0], getattr(ctrl, "solver", None),
                     getattr(ctrl, "status_names", None), ctrl.plant_name,
                     held | {k: plant.inputs[k].copy() for k in air.gains})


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
