"""Closed-loop simulation: generated controller at control rate, generated plant below it."""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from harness.controllers import ClosedFormCBF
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
    t: np.ndarray  # (n,) s, one sample per control step
    state: np.ndarray  # (n, nx)
    ref: np.ndarray  # (n, 3·dim): O_d, Ȯ_d, Ö_d
    u: np.ndarray  # (n, nu)
    obstacles: np.ndarray  # (n, n_obs, dim) obstacle centres
    decision_s: np.ndarray  # (n,) wall time of each controller call
    execution_s: float  # wall time of the whole closed loop
    info: dict[str, np.ndarray] = field(default_factory=dict)  # controller diagnostics
    plant_substep_s: float = 0.0

    @property
    def position(self) -> np.ndarray:
        axes = ("x", "z") if self.scenario.dim == 2 else ("x", "y", "z")
        return self.state[:, [self.state_fields.index(a) for a in axes]]


def make_controller(name: str, dim: int, overrides=None, folder: Path = GENERATED):
    return ClosedFormCBF(name, dim, overrides, folder)


def simulate(scenario: Scenario, controller: str, *, overrides: dict | None = None,
             refine: int = 1, progress=None, folder: Path = GENERATED) -> SimResult:
    """Fly `scenario` with `controller`; `refine` divides the plant substep (convergence check).

    `progress`, if given, is called with the number of control steps done since last call.
    """
    ctrl = make_controller(controller, scenario.dim, overrides, folder)
    plant = CompiledFunction(ctrl.plant_name, folder)
    baked = plant.meta["baked"]
    h = baked["h_default_s"] / refine
    physics_period = baked["substeps"] * baked["h_default_s"]
    per_control = ctrl.period_s / physics_period
    if abs(per_control - round(per_control)) > 1e-9 or round(per_control) < 1:
        raise SimulationError(f"control period {ctrl.period_s} s is not a whole multiple of "
                              f"the physics period {physics_period} s")
    calls = round(per_control) * refine
    n = int(round(scenario.duration_s / ctrl.period_s)) + 1
    sf = plant.fields["x"]
    x = scenario.initial_state(sf)
    radii = scenario.obstacle_radii

    p0, v0, a0 = scenario.obstacles_at(0.0)
    ref0 = scenario.reference_at(0.0)
    h1_start = ctrl.h1_each(x, ref0, p0, v0, a0, radii)
    inside = np.flatnonzero(h1_start < ctrl.params["delta"])
    if inside.size:
        raise SimulationError(
            f"{scenario.name}: obstacle(s) {inside.tolist()} start inside the safety boundary "
            f"of {controller} (h1 = {np.round(h1_start[inside], 4).tolist()} < δ = "
            f"{ctrl.params['delta']}); move them or the initial position")

    state = np.empty((n, len(sf)))
    ref = np.empty((n, 3 * scenario.dim))
    u = np.empty((n, len(ctrl.outputs["u"])))
    obstacles = np.empty((n, len(radii), scenario.dim))
    decision = np.empty(n)
    info = {k: np.empty((n, len(v))) for k, v in ctrl.outputs.items() if k != "u"}
    plant.inputs["h"][0] = h
    # Plant inputs the controller outputs each step (u or an attitude setpoint); the rest
    # (the inner loop's gains) are the controller's runtime parameters, set once.
    commanded = [k for k in plant.inputs if k in ctrl.outputs]
    for k in plant.inputs.keys() - {"x", "h", *commanded}:
        plant.inputs[k][:] = [ctrl.params[f] for f in plant.fields[k]]
    t_run = time.perf_counter()
    for i in range(n):
        t = i * ctrl.period_s
        pos, vel, acc = scenario.obstacles_at(t)
        r = scenario.reference_at(t)
        t0 = time.perf_counter_ns()
        ctrl.set_obstacles(pos, vel, acc, radii)
        ui = ctrl.step(x, r)
        decision[i] = (time.perf_counter_ns() - t0) * 1e-9
        state[i], ref[i], u[i], obstacles[i] = x, r, ui, pos
        for k in info:
            info[k][i] = ctrl.outputs[k]
        for k in commanded:
            plant.inputs[k][:] = ctrl.outputs[k]
        for _ in range(calls):
            plant.inputs["x"][:] = x
            plant.call()
            x = plant.outputs["x_next"]
        if not np.all(np.abs(x) < DIVERGED):  # also catches NaN
            raise SimulationError(f"{scenario.name}/{controller}: diverged at t = {t:.3f} s "
                                  f"(plant state non-finite or beyond {DIVERGED:g})")
        x = x.copy()
        if progress is not None and (i % 500 == 0 or i == n - 1):
            progress(i)
    execution = time.perf_counter() - t_run
    return SimResult(scenario, controller, dict(ctrl.params), sf, np.arange(n) * ctrl.period_s,
                     state, ref, u, obstacles, decision, execution,
                     {k: v.squeeze(1) if v.shape[1] == 1 else v for k, v in info.items()}, h)
