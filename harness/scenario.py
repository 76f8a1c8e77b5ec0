"""Scenario files (TOML): reference trajectory, obstacles, initial state, duration.

Every scenario is validated on load: unknown keys, vectors of the wrong length,
non-finite numbers and magnitudes outside the bounds below are refused with the file and
the field named. Positions are local NED in metres (z down: an altitude of 2 m is z = −2).
"""

from __future__ import annotations

import math
import tomllib
from functools import cached_property
from pathlib import Path
from typing import Annotated, Literal, Union

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

from codegen.params import (DEFAULT, MAX_ACCEL_M_S2, MAX_ALTITUDE_M, MAX_OBSTACLE_RADIUS_M,
                            MAX_RANGE_M, MAX_SPEED_M_S, MAX_VEHICLE_RADIUS_M)

SCENARIOS = Path(__file__).resolve().parent / "scenarios"

# A scenario stays within the SITL vehicle's flight envelope (codegen.params: range,
# altitude, speed, acceleration, obstacle and vehicle radius), which the vehicle would
# refuse it beyond, except that the offline world has no ground: a position may be as far
# below home as the envelope allows above it. And:
MAX_DURATION_S = 3600.0  # s, a run, a hold or a segment: past a small quadrotor's battery
# a reference sinusoid at most at the Nyquist rate of the fastest controller (the closed
# form's 1 kHz): faster, its samples alias to another motion than the one written
MAX_ANGULAR_RATE_RAD_S = math.pi / DEFAULT.simulation.control_period_s
# Peak speed and acceleration of a rest-to-rest quintic segment, per metre over its
# duration T [s]: 15/8 Δ/T (s' at τ = 1/2) and 10/√3 Δ/T² (s'' at τ = (3 − √3)/6).
QUINTIC_PEAK_SPEED, QUINTIC_PEAK_ACCEL = 15 / 8, 10 / math.sqrt(3)

AXES = {2: ("x", "z"), 3: ("x", "y", "z")}  # the position axes of a scenario, by dim
Vec = list[float]
Positive = Annotated[float, Field(gt=0)]


def ned_index(dim: int) -> list[int]:
    """Where a dim-D position sits in a full NED (x, y, z) vector: [0, 2] or [0, 1, 2]."""
    return ["xyz".index(a) for a in AXES[dim]]


class ScenarioError(ValueError):
    """A scenario file that cannot be flown; the message names the file and the field."""


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", allow_inf_nan=False, frozen=True)


class LineReference(_Strict):
    """p_d(t) = start + velocity·t + amplitude ⊙ sin(angular_rate ⊙ t), analytic derivatives;
    from `hold_s` on (if given) held at p_d(hold_s), velocity and acceleration 0."""

    kind: Literal["line"]
    start_m: Vec
    velocity_m_s: Vec
    amplitude_m: Vec | None = None
    angular_rate_rad_s: Vec | None = None
    hold_s: Positive | None = None

    def vectors(self) -> dict[str, Vec | None]:
        """Each vector field by name, for the length check."""
        return {k: getattr(self, k)
                for k in ("start_m", "velocity_m_s", "amplitude_m", "angular_rate_rad_s")}

    def evaluate(self, t, dim: int):
        """Position, velocity, acceleration at time t [s]: each (dim,), or (n, dim) for an
        array of n times (the same floats, element by element)."""
        t = np.asarray(t, dtype=float)
        held = np.zeros(t.shape, dtype=bool)
        if self.hold_s is not None:
            held, t = t >= self.hold_s, np.minimum(t, self.hold_s)
        s, v = _along_time(self.start_m, t), _along_time(self.velocity_m_s, t)
        if not (self.amplitude_m and any(self.amplitude_m)):  # a straight line: no sin/cos
            p = s + v * t
            out = p, np.where(held, 0.0, v + 0.0 * t), np.zeros_like(p)
        else:
            amp = _along_time(self.amplitude_m, t)
            w = _along_time(self.angular_rate_rad_s or [0.0] * dim, t)
            wt = w * t
            sin, cos = np.sin(wt), np.cos(wt)
            out = (s + v * t + amp * sin, np.where(held, 0.0, v + amp * w * cos),
                   np.where(held, 0.0, -amp * w**2 * sin))
        return tuple(np.moveaxis(a, 0, -1) for a in out)


def _along_time(a, t: np.ndarray) -> np.ndarray:
    """An array shaped to broadcast against times t as (*a.shape, *t.shape): time runs
    along the last axes, so numpy's inner loops run over the n times of a flight, not over
    its 2–3 axes (a flight's reference twice as fast)."""
    a = np.asarray(a, dtype=float)
    return a.reshape(*a.shape, *[1] * t.ndim)


class WaypointReference(_Strict):
    """Segments through `points_m`, one duration per segment, held at the last point.

    profile "quintic": rest to rest at every point; "linear": constant speed along each
    segment (a mission flown by the SITL vehicle, or a line reference made into one).
    """

    kind: Literal["waypoints"]
    points_m: list[Vec] = Field(min_length=2)
    segment_duration_s: list[Positive]
    profile: Literal["quintic", "linear"] = "quintic"

    @model_validator(mode="after")
    def _segments(self):
        if len(self.segment_duration_s) != len(self.points_m) - 1:
            raise ValueError(f"segment_duration_s needs {len(self.points_m) - 1} entries "
                             f"(one per segment), has {len(self.segment_duration_s)}")
        return self

    def vectors(self) -> dict[str, Vec | None]:
        """Each vector field by name, for the length check."""
        return {f"points_m[{i}]": p for i, p in enumerate(self.points_m)}

    def evaluate(self, t, dim: int):
        """As LineReference.evaluate: (dim,) each, or (n, dim) for n times."""
        t = np.asarray(t, dtype=float)
        dur = np.asarray(self.segment_duration_s)
        pts = np.asarray(self.points_m, dtype=float)
        ends = np.cumsum(dur)
        k = np.minimum(np.searchsorted(ends, t, side="right"), len(dur) - 1)
        T, t0 = dur[k], ends[k] - dur[k]
        p0, p1 = pts[k], pts[k + 1]
        if self.profile == "linear":  # as a line evaluates: start + velocity · time
            v = (p1 - p0) / T[..., None]
            p, a = p0 + v * (t - t0)[..., None], np.zeros_like(v)
        else:
            tau = np.maximum((t - t0) / T, 0.0)[..., None]
            s = 10 * tau**3 - 15 * tau**4 + 6 * tau**5
            ds = (30 * tau**2 - 60 * tau**3 + 30 * tau**4) / T[..., None]
            dds = (60 * tau - 180 * tau**2 + 120 * tau**3) / T[..., None]**2
            p, v, a = p0 + (p1 - p0) * s, (p1 - p0) * ds, (p1 - p0) * dds
        held = (t >= ends[-1])[..., None]  # held at the last point
        return np.where(held, pts[-1], p), np.where(held, 0.0, v), np.where(held, 0.0, a)


def reference_at(reference: LineReference | WaypointReference, t, dim: int) -> np.ndarray:
    """[O_d, Ȯ_d, Ö_d] of `reference` at time t: (3·dim,), or (n, 3·dim) for n times (the
    reference_at a controller's step is given)."""
    parts = reference.evaluate(t, dim)
    return np.concatenate(parts, axis=-1, out=np.empty((*np.shape(t), 3 * dim)))


class Obstacle(_Strict):
    """A sphere (a disc in 2D) moving at constant velocity: P(t) = position + velocity·t."""

    position_m: Vec
    velocity_m_s: Vec | None = None
    radius_m: Annotated[float, Field(ge=0, le=MAX_OBSTACLE_RADIUS_M)] = 0.0


class Initial(_Strict):
    position_m: Vec
    velocity_m_s: Vec | None = None


class Scenario(_Strict):
    name: str
    description: str = ""
    dim: Literal[2, 3]
    duration_s: Annotated[float, Field(gt=0, le=MAX_DURATION_S)]
    vehicle_radius_m: Annotated[float, Field(ge=0, le=MAX_VEHICLE_RADIUS_M)]
    initial: Initial
    reference: Annotated[Union[LineReference, WaypointReference], Field(discriminator="kind")]
    obstacles: list[Obstacle] = []

    @model_validator(mode="after")
    def _shapes(self):
        def check(where: str, vec):
            if vec is not None and len(vec) != self.dim:
                raise ValueError(f"{where} has {len(vec)} components, a {self.dim}D scenario "
                                 f"needs {self.dim}")
        check("initial.position_m", self.initial.position_m)
        check("initial.velocity_m_s", self.initial.velocity_m_s)
        for name, v in self.reference.vectors().items():
            check(f"reference.{name}", v)
        for i, o in enumerate(self.obstacles):
            check(f"obstacles[{i}].position_m", o.position_m)
            check(f"obstacles[{i}].velocity_m_s", o.velocity_m_s)
        return self

    @model_validator(mode="after")
    def _bounded(self):
        """Every magnitude within the bounds above; the first one beyond is named. Speeds
        are checked before the positions they move, so that no product overflows."""
        def at_most(where: str, value: float, limit: float, unit: str):
            if not value <= limit:
                raise ValueError(f"{where} is {value!r} {unit}, more than {limit:g} {unit}")

        def magnitude(where: str, v, limit=MAX_SPEED_M_S, unit="m/s"):
            at_most(where, math.hypot(*v or []), limit, unit)

        def position(where: str, p, what=("distance from home", "height above or below home"),
                     spread=None):
            """p, or (spread: a sinusoid's amplitude about p) the farthest it reaches."""
            reach = [abs(x) + abs(a) for x, a in zip(p, spread or [0.0] * len(p))]
            at_most(f"{where}: the horizontal {what[0]}", math.hypot(*reach[:-1]), MAX_RANGE_M,
                    "m")
            at_most(f"{where}: the {what[1]}", reach[-1], MAX_ALTITUDE_M, "m")

        position("initial.position_m", self.initial.position_m)
        magnitude("initial.velocity_m_s: the speed", self.initial.velocity_m_s)
        for i, o in enumerate(self.obstacles):
            position(f"obstacles[{i}].position_m", o.position_m)
            magnitude(f"obstacles[{i}].velocity_m_s: the speed", o.velocity_m_s)
            position(f"obstacles[{i}]: the position at duration_s",
                     [p + v * self.duration_s
                      for p, v in zip(o.position_m, o.velocity_m_s or [0.0] * self.dim)])
        ref = self.reference
        if isinstance(ref, WaypointReference):
            quintic = ref.profile == "quintic"
            for i, p0 in enumerate(ref.points_m):
                position(f"reference.points_m[{i}]", p0)
            for i, T in enumerate(ref.segment_duration_s):
                at_most(f"reference.segment_duration_s[{i}]", T, MAX_DURATION_S, "s")
                length, where = math.dist(ref.points_m[i], ref.points_m[i + 1]), f"segment {i}"
                at_most(f"reference {where}: the peak speed",
                        (QUINTIC_PEAK_SPEED if quintic else 1.0) * length / T, MAX_SPEED_M_S,
                        "m/s")
                at_most(f"reference {where}: the peak acceleration",
                        QUINTIC_PEAK_ACCEL * length / T / T if quintic else 0.0,
                        MAX_ACCEL_M_S2, "m/s²")
            return self
        amp = ref.amplitude_m or [0.0] * self.dim
        rate = [abs(w) for w in ref.angular_rate_rad_s or [0.0] * self.dim]
        at_most("reference.hold_s", ref.hold_s or 0.0, MAX_DURATION_S, "s")
        at_most("reference.angular_rate_rad_s: the fastest", max(rate), MAX_ANGULAR_RATE_RAD_S,
                "rad/s")
        position("reference.amplitude_m", amp, ("amplitude", "vertical amplitude"))
        swing = [a * w for a, w in zip(amp, rate)]  # m/s, the sinusoid's peak velocity
        at_most("reference: the speed bound ‖velocity_m_s‖ + ‖amplitude_m ⊙ angular_rate_rad_s‖",
                math.hypot(*ref.velocity_m_s) + math.hypot(*swing), MAX_SPEED_M_S, "m/s")
        magnitude("reference: the acceleration bound ‖amplitude_m ⊙ angular_rate_rad_s²‖",
                  [s * w for s, w in zip(swing, rate)], MAX_ACCEL_M_S2, "m/s²")
        position("reference.start_m (with amplitude_m)", ref.start_m, spread=amp)
        t_end = self.reference_end_s()
        position("reference.start_m + velocity_m_s · the reference's end time (with "
                 "amplitude_m)", [p + v * t_end for p, v in zip(ref.start_m, ref.velocity_m_s)],
                 spread=amp)
        return self

    def reference_end_s(self) -> float:
        """When the reference reaches its end, the point it holds from then on (a line's
        hold_s, the last waypoint's time), or the run's end if later or never."""
        ref = self.reference
        if isinstance(ref, WaypointReference):
            return min(sum(ref.segment_duration_s), self.duration_s)
        return self.duration_s if ref.hold_s is None else min(ref.hold_s, self.duration_s)

    def reference_at(self, t) -> np.ndarray:
        """[O_d, Ȯ_d, Ö_d] at time t, NED: (3·dim,), or (n, 3·dim) for n times."""
        return reference_at(self.reference, t, self.dim)

    @cached_property
    def _obstacle_arrays(self):
        zero = [0.0] * self.dim
        p0 = np.array([o.position_m for o in self.obstacles]).reshape(-1, self.dim)
        v = np.array([o.velocity_m_s or zero for o in self.obstacles]).reshape(-1, self.dim)
        r = np.array([o.radius_m for o in self.obstacles])
        return p0, v, r

    @property
    def obstacle_radii(self) -> np.ndarray:
        return self._obstacle_arrays[2]

    def obstacles_at(self, t) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Positions, velocities and accelerations of every obstacle, each (k, dim); for
        n times the positions are (n, k, dim), the constant others still (k, dim)."""
        p0, v, _ = self._obstacle_arrays
        return p0 + v * np.asarray(t, dtype=float)[..., None, None], v, np.zeros_like(v)

    def as_waypoints(self, beyond_s: float = 0.0) -> WaypointReference | None:
        """The reference as waypoint segments (what a mission can carry), or None when it
        has none: a line with a sinusoid is not piecewise linear. A line is carried
        `beyond_s` past the run's end, as far as a predictive controller looks ahead, or to
        its hold."""
        ref = self.reference
        if isinstance(ref, WaypointReference):
            return ref
        if ref.amplitude_m and any(ref.amplitude_m):
            return None
        span = self.duration_s + beyond_s
        if ref.hold_s is not None:
            span = min(span, ref.hold_s)
        end = np.asarray(ref.start_m) + np.asarray(ref.velocity_m_s) * span
        return WaypointReference(kind="waypoints", points_m=[ref.start_m, end.tolist()],
                                 segment_duration_s=[span], profile="linear")

    def initial_state(self, state_fields: tuple[str, ...]) -> np.ndarray:
        """Hover at the initial position: zero attitude and rates."""
        x = dict.fromkeys(state_fields, 0.0)
        vel = self.initial.velocity_m_s or [0.0] * self.dim
        for a, p, v in zip(AXES[self.dim], self.initial.position_m, vel):
            x[a], x[f"v{a}"] = p, v
        return np.array([x[f] for f in state_fields])


def _describe(err: ValidationError) -> str:
    lines = []
    for e in err.errors():
        loc = ".".join(str(p) for p in e["loc"]) or "(top level)"
        lines.append(f"  {loc}: {e['msg']}")
    return "\n".join(lines)


def load(path: str | Path) -> Scenario:
    """Read and validate a scenario; a bare name looks in the shipped scenarios folder."""
    path = Path(path)
    if not path.exists() and (SCENARIOS / f"{path.name}.toml").exists():
        path = SCENARIOS / f"{path.name}.toml"
    try:
        data = tomllib.loads(path.read_text())
    except FileNotFoundError:
        shipped = ", ".join(sorted(p.stem for p in SCENARIOS.glob("*.toml")))
        raise ScenarioError(f"{path}: no such scenario file (shipped: {shipped})") from None
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as e:
        raise ScenarioError(f"{path}: not valid TOML: {e}") from None
    try:
        return Scenario.model_validate(data)
    except ValidationError as e:
        raise ScenarioError(f"{path}: invalid scenario:\n{_describe(e)}") from None


def shipped() -> list[Path]:
    return sorted(SCENARIOS.glob("*.toml"))
