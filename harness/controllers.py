"""Controllers the simulator can fly, each a thin shell over a generated function."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from harness.generated import GENERATED, CompiledFunction, library

CONTROLLERS = ("cbf-eb", "cbf-cb")
_STRICTLY_POSITIVE = {"a", "b", "c", "delta", "mu", "tilt_max"}  # divided by, or a level


class NonFiniteInputError(ValueError):
    """A controller was handed NaN or Inf; it refuses rather than output garbage."""


def require_finite(what: str, values: np.ndarray, names) -> None:
    if not np.isfinite(values).all():
        bad = [n for n, v in zip(names, values) if not math.isfinite(v)]
        raise NonFiniteInputError(f"{what} is not finite in {', '.join(bad)}")


class ClosedFormCBF:
    """Generated PD + projection CBF filter (eqs. 5, 11–15) with its runtime parameters.

    Obstacles are set once per step with :meth:`set_obstacles`; :meth:`step` returns the
    plant input. ``outputs`` holds the last call's diagnostics (h1, active, closest, …).
    """

    def __init__(self, name: str, dim: int, overrides: dict[str, float] | None = None,
                 folder: Path = GENERATED):
        _, _, manifest = library(folder)
        key = f"{name}/{dim}d"
        if key not in manifest["controllers"]:
            have = ", ".join(sorted(manifest["controllers"]))
            raise ValueError(f"no controller {name!r} for a {dim}D scenario (have: {have})")
        cfg = manifest["controllers"][key]
        self.name, self.dim, self.period_s = name, dim, cfg["control_period_s"]
        self.plant_name = cfg["plant"]
        self.fn = CompiledFunction(cfg["function"], folder)
        self.slots = self.fn.meta["baked"]["slots"]
        self.params = dict(cfg["p"])
        for k, v in (overrides or {}).items():
            if k not in self.params:
                raise ValueError(f"{name}: unknown parameter {k!r} (have: {', '.join(self.params)})")
            low = v > 0 if k in _STRICTLY_POSITIVE else v >= 0
            if not (math.isfinite(v) and low):
                sign = "> 0" if k in _STRICTLY_POSITIVE else ">= 0"
                raise ValueError(f"{name}: parameter {k} must be finite and {sign}, got {v}")
            self.params[k] = float(v)
        self.fn.inputs["p"][:] = [self.params[f] for f in self.fn.fields["p"]]
        self.outputs = self.fn.outputs
        self._obs = self.fn.inputs["obs"].reshape(self.slots, -1)

    def set_obstacles(self, pos: np.ndarray, vel: np.ndarray, acc: np.ndarray,
                      radius: np.ndarray) -> None:
        """Fill the obstacle slots; slots beyond len(pos) are inactive (all zero)."""
        n, d = len(pos), self.dim
        if n > self.slots:
            raise ValueError(f"{n} obstacles, but the generated controller has {self.slots} slots")
        block = np.hstack([pos, vel, acc, np.reshape(radius, (-1, 1)), np.ones((n, 1))])
        require_finite("obstacle state", block.ravel(), [f"o{i}" for i in range(n)
                                                         for _ in range(block.shape[1])])
        self._obs[:n] = block
        self._obs[n:] = 0.0
        assert block.shape[1] == 3 * d + 2

    def step(self, x: np.ndarray, ref: np.ndarray) -> np.ndarray:
        require_finite("state", x, self.fn.fields["x"])
        require_finite("reference", ref, self.fn.fields["ref"])
        self.fn.inputs["x"][:] = x
        self.fn.inputs["ref"][:] = ref
        self.fn.call()
        return self.outputs["u"]

    def h1_each(self, x: np.ndarray, ref: np.ndarray, pos, vel, acc, radius) -> np.ndarray:
        """h1 (eq. 11) of every obstacle alone, by calling the generated controller."""
        out = []
        for i in range(len(pos)):
            self.set_obstacles(pos[i:i + 1], vel[i:i + 1], acc[i:i + 1], radius[i:i + 1])
            self.step(x, ref)
            out.append(float(self.outputs["h1"][0]))
        self.set_obstacles(pos, vel, acc, radius)
        return np.array(out)
