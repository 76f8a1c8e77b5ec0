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

from harness.controllers import ClosedFormCBF, NMPC
from harness.generated import GENERATED, CompiledFunction
from harness.scenario import Scenario

DIVERGED = 1e6  # |state component| beyond which a run is declared diverged (m, m/s, rad)


class SimulationError(RuntimeError):
    """The closed loop cannot start or went wrong (diverged, obstacle inside boundary)."""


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
        axes = ("x", "z") if self.scenario.dim == 2 else ("x", "y", "z")
        return self.state[:, [self.state_fields.index(a) for a in axes]]


def make_controller(name: str, dim: int, overrides=None, solver: str | None = None,
                    prediction: str | None = None, folder: Path = GENERATED):
    if name.startswith("mpc-"):
        return NMPC(name, dim, overrides, solver or "sqp", prediction or "euler", folder)
    if solver is not None or prediction is not None:
        raise ValueError(f"{name} has no solver or prediction model to choose (MPCs only)")
    return ClosedFormCBF(name, dim, overrides, folder)


def _check_start(scenario: Scenario, ctrl) -> None:
    """Refuse a closed-form run whose obstacle starts inside the safety boundary."""
    if not isinstance(ctrl, ClosedFormCBF) or not scenario.obstacles:
        return
    x = scenario.initial_state(ctrl.fn.fields["x"])
    h1 = ctrl.h1_each(x, scenario.reference_at(0.0), *scenario.obstacles_at(0.0),
                      scenario.obstacle_radii)
    inside = np.flatnonzero(h1 < ctrl.params["delta"])
    if inside.size:
        raise SimulationError(
            f"{scenario.name}: obstacle(s) {inside.tolist()} start inside the safety boundary "
            f"of {ctrl.name} (h1 = {np.round(h1[inside], 4).tolist()} < δ = "
            f"{ctrl.params['delta']}); move them or the initial position")


def simulate(scenario: Scenario, controller: str, *, overrides: dict | None = None,
             solver: str | None = None, prediction: str | None = None, refine: int = 1,
             record_inputs: bool = False, folder: Path = GENERATED) -> SimResult:
    """Fly `scenario` with `controller`; `refine` divides the plant substep (convergence
    check). `record_inputs` keeps every call's generated-function inputs in
    info["in.<name>"] (for timing on realistic warm starts)."""
    ctrl = make_controller(controller, scenario.dim, overrides, solver, prediction, folder)
    plant = CompiledFunction(ctrl.plant_name, folder)
    baked = plant.meta["baked"]
    physics_period = baked["substeps"] * baked["h_default_s"]
    per_control = ctrl.period_s / physics_period
    if abs(per_control - round(per_control)) > 1e-9 or round(per_control) < 1:
        raise SimulationError(f"control period {ctrl.period_s} s is not a whole multiple of "
                              f"the physics period {physics_period} s")
    per_control = round(per_control)
    _check_start(scenario, ctrl)

    m = int(round(scenario.duration_s / ctrl.period_s))  # control steps
    n = m * per_control + 1  # physics samples, both ends included
    sf = plant.fields["x"]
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

    plant.inputs["h"][0] = baked["h_default_s"] / refine
    # Plant inputs the controller outputs each step (u or an attitude setpoint); the rest
    # (the inner loop's gains) are the controller's runtime parameters, set once.
    commanded = [k for k in plant.inputs if k in ctrl.outputs]
    for k in plant.inputs.keys() - {"x", "h", *commanded}:
        plant.inputs[k][:] = [ctrl.params[f] for f in plant.fields[k]]

    def record(j: int) -> None:
        t = j * physics_period
        state[j], ref[j], obstacles[j] = x, scenario.reference_at(t), scenario.obstacles_at(t)[0]

    held = {k: np.empty((m, plant.inputs[k].size)) for k in commanded}
    t_run = time.perf_counter()
    for i in range(m):
        t = i * ctrl.period_s
        pos, vel, acc = scenario.obstacles_at(t)
        t0 = time.perf_counter_ns()
        ctrl.set_obstacles(pos, vel, acc, radii)
        u[i] = ctrl.step(t, x, scenario.reference_at)
        decision[i] = (time.perf_counter_ns() - t0) * 1e-9
        for k in info:
            info[k][i] = ctrl.outputs[k]
        for k in recorded:
            recorded[k][i] = ctrl.fn.inputs[k]
        for k in commanded:
            plant.inputs[k][:] = held[k][i] = ctrl.outputs[k]
        for j in range(i * per_control, (i + 1) * per_control):
            record(j)
            for _ in range(refine):
                plant.inputs["x"][:] = x
                plant.call()
                x = plant.outputs["x_next"]
            if not np.all(np.abs(x) < DIVERGED):  # also catches NaN
                raise SimulationError(f"{scenario.name}/{controller}: diverged at t = "
                                      f"{(j + 1) * physics_period:.3f} s (plant state "
                                      f"non-finite or beyond {DIVERGED:g})")
            x = x.copy()
    record(n - 1)
    execution = time.perf_counter() - t_run
    control_index = np.minimum(np.arange(n) // per_control, m - 1)
    return SimResult(scenario, controller, dict(ctrl.params), sf, np.arange(n) * physics_period,
                     state, ref, obstacles, control_index, u, decision, execution,
                     {k: v.squeeze(1) if v.shape[1] == 1 else v for k, v in info.items()}
                     | {f"in.{k}": v for k, v in recorded.items()},
                     plant.inputs["h"][0], getattr(ctrl, "solver", None),
                     getattr(ctrl, "status_names", None), ctrl.plant_name,
                     held | {k: plant.inputs[k].copy() for k in plant.inputs.keys()
                             - {"x", "h", *commanded}})


def replay(res: SimResult, refine: int, folder: Path = GENERATED) -> np.ndarray:
    """Positions when the recorded plant commands are flown again, open loop, with the
    plant substep divided by `refine`: the integration error alone, with no controller to
    amplify it (a closed loop turns 1e-12 into a different active set or fallback)."""
    plant = CompiledFunction(res.plant_name, folder)
    baked = plant.meta["baked"]
    plant.inputs["h"][0] = baked["h_default_s"] / refine
    per_control = (len(res.t) - 1) // len(res.u)
    x = res.state[0].copy()
    axes = [res.state_fields.index(a) for a in (("x", "z") if res.scenario.dim == 2
                                                else ("x", "y", "z"))]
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
