"""`quadcbf campaign`: a seeded Monte Carlo safety campaign over fair random scenarios.

Seven families of scenarios are drawn from seeded generators; each draw is kept only if
it is fair (the start is safe, obstacles stay apart in the first four families, and a
collision-free flight to the reference's end exists, with a margin in the clutter
families, found by a reachability search over the time-expanded free space) and is
redrawn otherwise. Every scenario is written as a TOML file that
`quadcbf simulate` flies again; every (scenario, controller) run is an independent task
for a local process pool or a Dask cluster, appended to the run journal (runs.csv) the
moment it finishes, so an interrupted campaign resumes where it stopped.
"""

from __future__ import annotations

import csv
import io
import json
import math
import os
import tomllib
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import tomli_w
from scipy.stats import binomtest

from harness.scenario import Scenario, ScenarioError, load

FAMILIES = ("static-2d", "moving-2d", "head-on-2d", "static-3d",  # appended only: a family's
            "cluttered-2d", "mixed-2d", "cluttered-3d")  # index seeds its draws
CONTROLLERS = ("cbf-eb", "cbf-cb", "mpc-dc", "mpc-cbf", "mpc-cbf:rti")

# Scenario geometry [m, m/s, s, rad], the ranges.
RADIUS_M = (0.15, 0.4)
SPEED_2D_M_S = (0.5, 1.0)
SPEED_3D_M_S = (0.5, 0.8)
VEHICLE_RADIUS_M = {2: 0.15, 3: 0.1}  # as the shipped scenarios
DURATION_S = {2: 24.0, 3: 25.0}  # the reference moves this long, then holds its end
SETTLE_S = 5.0  # and the flight goes on this long, so that liveness is judged at rest
ALTITUDE_M = 2.0  # a 2D path's lower end (a level one's altitude)
MAX_SLOPE_RAD = 0.14  # the clutter families' 2D paths climb or descend at up to ±8°
# (a reviewer's reproducer climbed at 7.9°); the level families fly at 0
CLUTTER_NEAR_M = 0.8  # a clutter obstacle's centre lies within this of a point of the path
OBSTACLE_SPACING_M = 1.2  # least centre distance between two obstacles, at all times
START_CLEARANCE_M = 2.5  # least centre distance from the start to any obstacle at t = 0:
# outside the paper's closed-form boundary at rest (a·√δ ≤ 2.24 m); the radius-inflated
# one reaches 2.79 m, and a start inside it is flown out by the recovery term
FAIRNESS_MARGIN_M = 0.15  # the clutter families' searched flight keeps this clearance
# beyond every obstacle's surface and the vehicle's radius, in place of OBSTACLE_SPACING_M:
# a flight with room to spare, not one outside the controllers' keep-out δ, which a
# cluttered path may make impossible

# Fairness search: a vehicle whose speed along each axis is at most SEARCH_SPEED (below
# the MPC's 1.5 m/s box limit) moves one grid cell per axis per step.
GRID_M = 0.1
SEARCH_SPEED_M_S = 1.2
GOAL_RADIUS_M = 0.5  # the flight must end this close to the reference's end
MAX_DRAWS = 200

# Outcome thresholds of one run.
STUCK_M = 1.0  # a run farther than this from the reference's end in its last
STUCK_WINDOW_S = 3.0  # seconds is stuck (one still swinging about the end is not there)
MPC_DELTA_TOL_M = 0.01  # an MPC run is "under δ" below δ − 1 cm of clearance (the target)
# a run had its hard floor as the binding limit if its closest surface-to-surface approach
# came within the controller's floor margin + this of contact
FLOOR_TOL_M = 0.01

RUN_FIELDS = ("run_id", "scenario", "family", "controller", "aborted", "error", "collision",
              "collision_samples", "min_clearance_m", "min_clearance_t_s", "msm_m", "min_h1",
              "delta", "under_delta", "at_floor", "end_error_m", "stuck", "mae_m", "fallbacks",
              "least_violation_steps", "escape_steps", "solver_status", "decision_median_s",
              "decision_p99_s", "decision_max_s", "execution_s", "dropped_barrier_steps",
              "end_clearance_m", "narrowest_gap_m", "end_window_max_m", "end_closest_m",
              "end_allowed_m", "reference_walled", "ended_at_wall")
TIMING_FIELDS = ("decision_median_s", "decision_p99_s", "decision_max_s", "execution_s")
OUTCOMES = ("ok", "under δ", "stuck", "collision", "aborted")  # worst last


class CampaignError(ValueError):
    """A campaign that cannot run as asked (unknown family or controller, no scenarios)."""


# ---------------------------------------------------------------------------- generators

def _obstacle(rng, position, velocity=None) -> dict:
    o = {"position_m": [float(v) for v in position],
         "radius_m": float(rng.uniform(*RADIUS_M))}
    if velocity is not None:
        o["velocity_m_s"] = [float(v) for v in velocity]
    return o


def _flight_2d(rng, name: str, description: str, max_slope_rad: float = 0.0) -> dict:
    """A 2D scenario: flight from x = 0 at speed v, level at ALTITUDE_M, or climbing or
    descending at an angle drawn up to max_slope_rad with the path's lower end at
    ALTITUDE_M (the angle is drawn only if max_slope_rad > 0)."""
    speed = float(rng.uniform(*SPEED_2D_M_S))
    # drawn as a descent angle (NED z is down): a level path's sine is 0.0, not −0.0, and
    # its velocity [v, 0.0] as the level families have always written it
    dive = float(rng.uniform(-max_slope_rad, max_slope_rad)) if max_slope_rad else 0.0
    velocity = [speed * math.cos(dive), speed * math.sin(dive)]
    start = [0.0, -ALTITUDE_M - max(0.0, velocity[1] * DURATION_S[2])]
    return {"name": name, "description": description, "dim": 2,
            "duration_s": DURATION_S[2] + SETTLE_S, "vehicle_radius_m": VEHICLE_RADIUS_M[2],
            "initial": {"position_m": start},
            "reference": {"kind": "line", "start_m": start, "velocity_m_s": velocity,
                          "hold_s": DURATION_S[2]},
            "obstacles": []}


@dataclass(frozen=True)
class _Path2D:
    """A 2D line reference's straight path: its start, speed, unit direction u and unit
    normal n (u turned a quarter towards +z: +z itself on a level path)."""

    start: np.ndarray
    speed: float
    u: np.ndarray
    n: np.ndarray

    @classmethod
    def of(cls, sc: dict) -> "_Path2D":
        v = np.asarray(sc["reference"]["velocity_m_s"])
        speed = math.hypot(*v)
        u = v / speed
        return cls(np.asarray(sc["reference"]["start_m"]), speed, u, np.array([-u[1], u[0]]))

    def point(self, along: float, across: float) -> np.ndarray:
        return self.start + along * self.u + across * self.n

    def velocity(self, along: float, across: float) -> np.ndarray:
        return along * self.u + across * self.n


def _discs_near_path(rng, sc: dict, count: int, across_m: float) -> None:
    """`count` static obstacles along a 2D path, from START_CLEARANCE_M along it to 90 %
    of its length, each up to across_m off it."""
    path = _Path2D.of(sc)
    for _ in range(count):
        along = rng.uniform(START_CLEARANCE_M, 0.9 * path.speed * DURATION_S[2])
        sc["obstacles"].append(_obstacle(rng, path.point(along, rng.uniform(-across_m,
                                                                             across_m))))


def _movers(rng, sc: dict, count: int) -> None:
    """`count` obstacles meeting a 2D path's reference at 5–20 s, each crossing the path
    (along its normal) at 0.2–0.5 m/s where the reference then is, within 0.3 m, or
    flying head-on along it at 0.2–0.6 m/s, 5–40 cm off it."""
    path = _Path2D.of(sc)
    for _ in range(count):
        t_meet = rng.uniform(5.0, 20.0)
        if rng.random() < 0.5:  # crossing
            vn = rng.choice([-1, 1]) * rng.uniform(0.2, 0.5)
            along = path.speed * t_meet + rng.uniform(-0.3, 0.3)
            o = _obstacle(rng, path.point(along, -vn * t_meet), path.velocity(0.0, vn))
        else:  # head-on
            speed = rng.uniform(0.2, 0.6)
            across = rng.choice([-1, 1]) * rng.uniform(0.05, 0.4)
            o = _obstacle(rng, path.point((path.speed + speed) * t_meet, across),
                          path.velocity(-speed, 0.0))
        sc["obstacles"].append(o)


def draw_static_2d(rng, name: str) -> dict:
    """1–4 static obstacles within 0.6 m of the level path, anywhere along it."""
    sc = _flight_2d(rng, name, "2D level flight past static obstacles near the path")
    _discs_near_path(rng, sc, rng.integers(1, 5), 0.6)
    return sc


def draw_moving_2d(rng, name: str) -> dict:
    """1–3 obstacles, each crossing the level path vertically as the reference passes it,
    or flying head-on along it, offset by up to 0.4 m."""
    sc = _flight_2d(rng, name, "2D level flight; obstacles cross the path or come head-on")
    _movers(rng, sc, rng.integers(1, 4))
    return sc


def draw_head_on_2d(rng, name: str) -> dict:
    """One static obstacle on the path, offset by 1–8 cm: the projection filter's
    symmetric case."""
    sc = _flight_2d(rng, name, "2D level flight at a static obstacle on the path")
    v = sc["reference"]["velocity_m_s"][0]
    x = rng.uniform(max(4.0, START_CLEARANCE_M), v * 18.0)
    z = -ALTITUDE_M + rng.choice([-1, 1]) * rng.uniform(0.01, 0.08)
    sc["obstacles"].append(_obstacle(rng, [x, z]))
    return sc


def draw_cluttered_2d(rng, name: str, count: int | None = None) -> dict:
    """5–9 static obstacles (`count` if given) within CLUTTER_NEAR_M of a sloped path,
    free to overlap."""
    sc = _flight_2d(rng, name, "2D sloped flight through static clutter", MAX_SLOPE_RAD)
    _discs_near_path(rng, sc, rng.integers(5, 10) if count is None else count, CLUTTER_NEAR_M)
    return sc


def draw_mixed_2d(rng, name: str) -> dict:
    """3–5 static obstacles as cluttered-2d's, then 2–3 movers as moving-2d's, meeting the
    sloped path's reference, with no spacing between any two."""
    sc = _flight_2d(rng, name, "2D sloped flight through static clutter and crossing or "
                    "head-on movers", MAX_SLOPE_RAD)
    _discs_near_path(rng, sc, rng.integers(3, 6), CLUTTER_NEAR_M)
    _movers(rng, sc, rng.integers(2, 4))
    return sc


def _weaving_climb(rng, name: str, description: str) -> dict:
    """A 3D scenario: a weaving climb (as the shipped scenario cluttered-3d) at
    0.5–0.8 m/s along x, ±0.5–1.2 m in y, ±0.2–0.6 m in altitude."""
    ref = {"kind": "line", "start_m": [0.0, 0.0, -2.0],
           "velocity_m_s": [float(rng.uniform(*SPEED_3D_M_S)), 0.0, 0.0],
           "amplitude_m": [0.0, float(rng.uniform(0.5, 1.2)), float(rng.uniform(0.2, 0.6))],
           "angular_rate_rad_s": [0.0, float(rng.uniform(0.25, 0.5)),
                                  float(rng.uniform(0.15, 0.35))], "hold_s": DURATION_S[3]}
    return {"name": name, "description": description, "dim": 3,
            "duration_s": DURATION_S[3] + SETTLE_S, "vehicle_radius_m": VEHICLE_RADIUS_M[3],
            "initial": {"position_m": [0.0, 0.0, -2.0]}, "reference": ref, "obstacles": []}


def _spheres_near_path(rng, sc: dict, count: int, times_s: tuple[float, float],
                       offset_m: float) -> None:
    """`count` static obstacles where the 3D reference is at a time drawn in times_s,
    each offset by up to offset_m on every axis."""
    path = Scenario.model_validate(sc)
    for _ in range(count):
        p = path.reference_at(rng.uniform(*times_s))[:3] + rng.uniform(-offset_m, offset_m, 3)
        sc["obstacles"].append(_obstacle(rng, p))


def draw_static_3d(rng, name: str) -> dict:
    """2–6 static obstacles placed where the weaving climb passes at 4–22 s, each offset
    by up to 0.3 m on every axis."""
    sc = _weaving_climb(rng, name, "3D weaving path through static clutter")
    _spheres_near_path(rng, sc, rng.integers(2, 7), (4.0, 22.0), 0.3)
    return sc


def draw_cluttered_3d(rng, name: str, count: int | None = None) -> dict:
    """6–12 static obstacles (`count` if given) within CLUTTER_NEAR_M of the weaving climb
    (up to CLUTTER_NEAR_M/√3 on every axis), free to overlap; from where every one is
    START_CLEARANCE_M from the start whatever its offset (the path's distance from the
    start is at least its x, speed·t) to 90 % of the climb's time."""
    sc = _weaving_climb(rng, name, "3D weaving path through dense static clutter")
    offset = CLUTTER_NEAR_M / math.sqrt(3)
    speed = sc["reference"]["velocity_m_s"][0]
    _spheres_near_path(rng, sc, rng.integers(6, 13) if count is None else count,
                       ((START_CLEARANCE_M + offset) / speed, 0.9 * DURATION_S[3]), offset)
    return sc


DRAW: dict[str, Callable] = dict(zip(FAMILIES, (
    draw_static_2d, draw_moving_2d, draw_head_on_2d, draw_static_3d, draw_cluttered_2d,
    draw_mixed_2d, draw_cluttered_3d)))


# ------------------------------------------------------------------------------ fairness

@dataclass(frozen=True)
class Fairness:
    """What a family's draw must meet beyond a safe start (unfair_reason): obstacles
    spacing_m apart (centres, at all times; None: no rule), and a searched flight that
    keeps margin_m of clearance beyond every obstacle's surface and the vehicle's radius."""

    spacing_m: float | None
    margin_m: float

    def __post_init__(self):
        if self.spacing_m is not None and not self.spacing_m > 0:
            raise ValueError(f"Fairness.spacing_m must be > 0 or None, got {self.spacing_m!r}")
        if not 0 <= self.margin_m < math.inf:
            raise ValueError(f"Fairness.margin_m must be a finite number ≥ 0 m, got "
                             f"{self.margin_m!r}")


SPACED = Fairness(spacing_m=OBSTACLE_SPACING_M, margin_m=0.0)  # the first four families
CLUTTERED = Fairness(spacing_m=None, margin_m=FAIRNESS_MARGIN_M)
FAIRNESS = dict(zip(FAMILIES, (SPACED,) * 4 + (CLUTTERED,) * 3))


def _pack(mask: np.ndarray) -> np.ndarray:
    """A boolean grid as 64-bit words along its last axis: cell j of that axis is bit
    j % 64 of word j // 64 (zero beyond the axis), so one word op steps 64 cells."""
    b = np.packbits(mask, axis=-1, bitorder="little")
    out = np.zeros((*b.shape[:-1], -(-b.shape[-1] // 8) * 8), dtype=np.uint8)
    out[..., :b.shape[-1]] = b
    return out.view("<u8")


def _dilate(words: np.ndarray) -> np.ndarray:
    """Cells reachable in one step: at most one cell along each axis (Chebyshev), on a
    _pack'ed grid (bits shifted across words along the packed axis). Bits past the axis's
    end may be set: the free mask, zero there, clears them."""
    out = words | (words << 1) | (words >> 1)
    out[..., 1:] |= words[..., :-1] >> 63
    out[..., :-1] |= words[..., 1:] << 63
    for ax in range(words.ndim - 1):
        grown = out.copy()
        lo, hi = [slice(None)] * words.ndim, [slice(None)] * words.ndim
        lo[ax], hi[ax] = slice(1, None), slice(None, -1)
        grown[tuple(lo)] |= out[tuple(hi)]
        grown[tuple(hi)] |= out[tuple(lo)]
        out = grown
    return out


def _near(axes: list[np.ndarray], centre: np.ndarray, reach: float):
    """The box of grid cells within `reach` of `centre` along every axis, one cell wider
    (no cell outside it is nearer), as slices, and its cells' distances from `centre`:
    the squares summed in axis order, the floats of np.linalg.norm over the grid."""
    box = tuple(slice(np.searchsorted(a, c - reach - GRID_M),
                      np.searchsorted(a, c + reach + GRID_M, side="right"))
                for a, c in zip(axes, centre))
    square = 0.0
    for i, (a, c, s) in enumerate(zip(axes, centre, box)):
        d = a[s] - c
        square = square + (d * d).reshape([-1 if j == i else 1 for j in range(len(axes))])
    return box, np.sqrt(square)


def unfair_reason(sc: Scenario, fairness: Fairness = SPACED) -> str | None:
    """Why `sc` is not a fair test under `fairness` (None if it is): a start inside an
    obstacle's reach, obstacles closer than fairness.spacing_m, or no collision-free
    flight to the end with fairness.margin_m to spare.

    The flight search steps a grid of GRID_M cells every GRID_M / SEARCH_SPEED_M_S
    seconds; a cell is blocked while any obstacle's centre is within radius + vehicle
    radius + margin + the cell's diagonal + the obstacle's travel in one step
    (conservative: a grid path is a continuous flight with that margin). The flight must
    reach the reference's end to within GOAL_RADIUS_M at the scenario's end time.
    """
    dim = sc.dim
    dt = GRID_M / SEARCH_SPEED_M_S
    steps = int(math.ceil(sc.duration_s / dt))
    times = np.minimum(np.arange(steps + 1) * dt, sc.duration_s)
    if not sc.obstacles:
        return None
    start = np.asarray(sc.initial.position_m)
    p0, vel, _ = sc.obstacles_at(0.0)
    radii = sc.obstacle_radii
    tracks = sc.obstacles_at(times)[0]  # (T, n, dim)
    if np.linalg.norm(p0 - start, axis=1).min() < START_CLEARANCE_M:
        return f"an obstacle starts within {START_CLEARANCE_M} m of the vehicle"
    if fairness.spacing_m is not None and len(radii) > 1:
        gaps = np.linalg.norm(tracks[:, :, None] - tracks[:, None, :], axis=3)
        gaps[:, np.arange(len(radii)), np.arange(len(radii))] = np.inf
        if gaps.min() < fairness.spacing_m:
            return f"two obstacles come within {gaps.min():.2f} m of each other"

    ref_path = sc.reference_at(times)[:, :dim]
    lo = np.minimum(ref_path.min(0), start) - 2.0
    hi = np.maximum(ref_path.max(0), start) + 2.0
    axes = [np.arange(lo[i], hi[i] + GRID_M, GRID_M) for i in range(dim)]
    shape = tuple(len(a) for a in axes)
    inflate = (radii + sc.vehicle_radius_m + fairness.margin_m + GRID_M * math.sqrt(dim)
               + np.linalg.norm(vel, axis=1) * dt)
    moving = np.flatnonzero(np.any(vel, axis=1))

    def clear(ok: np.ndarray, k: int, which) -> np.ndarray:
        """ok, with the cells near obstacles `which` at step k blocked."""
        for j in which:
            box, d = _near(axes, tracks[k, j], inflate[j])
            ok[box] &= d >= inflate[j]
        return ok

    fixed = clear(np.ones(shape, dtype=bool), 0, np.flatnonzero(~np.any(vel, axis=1)))
    fixed_words = _pack(fixed)

    def free(k: int) -> np.ndarray:
        return _pack(clear(fixed.copy(), k, moving)) if moving.size else fixed_words

    reach = np.zeros(shape, dtype=bool)
    reach[tuple(np.rint((start - lo) / GRID_M).astype(int))] = True
    reach = _pack(reach) & free(0)
    near_goal = np.zeros(shape, dtype=bool)
    box, d = _near(axes, ref_path[-1], GOAL_RADIUS_M)
    near_goal[box] = d <= GOAL_RADIUS_M
    near_goal = _pack(near_goal)
    for k in range(1, steps + 1):
        reach = _dilate(reach) & free(k)
        if not reach.any():
            return f"no collision-free flight past t = {times[k]:.1f} s"
    if not (reach & near_goal).any():
        return "no collision-free flight reaches the reference's end"
    return None


def scenario_id(family: str, seed: int, index: int) -> str:
    return f"{family}-s{seed}-{index:04d}"


def generate(family: str, seed: int, index: int) -> tuple[Scenario, int]:
    """Scenario `index` of `family` under `seed`, and how many draws were rejected as
    unfair (FAIRNESS[family]) before it. The same (family, seed, index) always gives the
    same scenario."""
    if family not in DRAW:
        raise CampaignError(f"unknown family {family!r} (have: {', '.join(FAMILIES)})")
    rng = np.random.default_rng([seed, FAMILIES.index(family), index])
    name = scenario_id(family, seed, index)
    for rejected in range(MAX_DRAWS):
        sc = Scenario.model_validate(DRAW[family](rng, name))
        if unfair_reason(sc, FAIRNESS[family]) is None:
            return sc, rejected
    raise CampaignError(f"{name}: no fair draw in {MAX_DRAWS} attempts")


def scenario_toml(sc: Scenario) -> str:
    """The TOML text of a scenario, which :func:`harness.scenario.load` reads back equal."""
    return tomli_w.dumps(sc.model_dump(exclude_none=True))


# ----------------------------------------------------------------------------- one run

@dataclass(frozen=True)
class Task:
    scenario: str
    family: str
    controller: str
    text: str  # the scenario's TOML

    @property
    def run_id(self) -> str:
        return f"{self.scenario}__{self.controller}"


def parse_controller(spec: str) -> tuple[str, str | None, str | None]:
    """"name[:solver[:prediction]]" → (name, solver, prediction), e.g. mpc-cbf:rti:rk4."""
    from harness.controllers import CONTROLLERS as NAMES, MPC_SOLVERS, PREDICTIONS
    name, solver, prediction, *rest = spec.split(":") + [None, None]
    if (rest and rest[0] is not None) or name not in NAMES:
        raise CampaignError(f"controller {spec!r}: expected NAME[:SOLVER[:PREDICTION]] with "
                            f"NAME one of {', '.join(NAMES)}")
    if solver is not None and (not name.startswith("mpc-") or solver not in MPC_SOLVERS):
        raise CampaignError(f"controller {spec!r}: solvers ({', '.join(MPC_SOLVERS)}) are "
                            f"for the MPCs only")
    if prediction is not None and prediction not in PREDICTIONS:
        raise CampaignError(f"controller {spec!r}: prediction must be one of "
                            f"{', '.join(PREDICTIONS)}")
    return name, solver, prediction


def flies(spec: str, dim: int) -> bool:
    """Whether controller `spec` is generated for dim-D scenarios."""
    from harness.generated import load_manifest
    return f"{parse_controller(spec)[0]}/{dim}d" in load_manifest()["controllers"]


def liveness_features(sc: Scenario) -> dict:
    """What of a scenario decides whether a controller with a safety margin can finish it
    (a stuck run is read against these, docs/campaign.md), in the MSM's measure [m]:

    end_clearance_m: the MSM the reference's end would have, its distance to the nearest
    obstacle surface there; a controller that keeps a larger MSM cannot reach the end.
    narrowest_gap_m: the narrowest free gap between two obstacle surfaces during the
    flight; a controller that keeps MSM ≥ δ cannot pass a gap under 2δ.
    """
    p_end = sc.obstacles_at(sc.duration_s)[0]
    end = sc.reference_at(sc.duration_s)[:sc.dim]
    r = sc.obstacle_radii
    gap = math.inf
    if len(r) > 1:
        times = np.linspace(0.0, sc.duration_s, int(math.ceil(sc.duration_s / GRID_M)) + 1)
        tracks = sc.obstacles_at(times)[0]  # (T, n, dim)
        i, j = np.triu_indices(len(r), 1)
        gap = float((np.linalg.norm(tracks[:, i] - tracks[:, j], axis=2) - r[i] - r[j]).min())
    return {"end_clearance_m": float((np.linalg.norm(p_end - end, axis=1) - r).min())
            if r.size else math.inf, "narrowest_gap_m": gap}


def end_allowed_m(sc: Scenario, controller: str) -> float:
    """How far from the reference's end the nearest point lies that `controller` can rest
    at and keep its own margin: outside every obstacle's rest keep-out
    (controllers.rest_keep_out), the obstacles where they are at the end; 0 if the end
    itself is. A stuck run that ended within STUCK_M beyond that is the margin doing its
    job, not a failure to arrive."""
    from harness.controllers import nearest_outside, rest_keep_out
    if not sc.obstacles:
        return 0.0
    axes = rest_keep_out(controller, sc.dim, sc.vehicle_radius_m, sc.obstacle_radii)
    end = sc.reference_at(sc.duration_s)[:sc.dim]
    nearest = nearest_outside(end, sc.obstacles_at(sc.duration_s)[0], axes)
    return math.inf if nearest is None else float(np.linalg.norm(nearest - end))


def walls(sc: Scenario, controller: str) -> np.ndarray | None:
    """Indices of the obstacles that wall the reference in: the groups of obstacles whose
    rest keep-outs (controllers.rest_keep_out) overlap, directly or through a chain of
    them (controllers.overlapping_groups, the MPC's wall detour's too), so that the gaps
    between them are narrower than the controller's margin, and whose keep-outs the
    reference enters. Empty if there is no such group, None for moving obstacles, whose
    groups change with time. Overlap is judged on boundary points about 1 cm apart
    (controllers.ellipse_edges), the reference at 10 ms steps."""
    from harness.controllers import (ellipse_edges, keep_out_level, overlapping_groups,
                                     rest_keep_out)
    if not sc.obstacles or np.any(sc.obstacles_at(0.0)[1]):
        return None
    centres = sc.obstacles_at(0.0)[0]
    axes = rest_keep_out(controller, sc.dim, sc.vehicle_radius_m, sc.obstacle_radii)
    edges = ellipse_edges(centres, axes)
    t = np.arange(0.0, sc.duration_s, 0.01)
    ref = np.stack([sc.reference_at(x)[:sc.dim] for x in t])
    entered = (keep_out_level(ref, centres, axes) < 1.0).any(axis=0)
    walled = [g for g in overlapping_groups(centres, axes, edges) if entered[g].any()]
    return np.concatenate(walled) if walled else np.array([], int)


def ended_at_wall(sc: Scenario, controller: str, idx, position) -> bool | None:
    """Whether `position`, where the flight ended, lies within STUCK_M of the keep-out of
    an obstacle of `idx` (walls; the keep-out's semi-axes grown by STUCK_M): stopped in
    front of the wall. None where walls are not judged (idx None)."""
    from harness.controllers import keep_out_level, rest_keep_out
    if idx is None:
        return None
    centres = sc.obstacles_at(0.0)[0][idx]
    axes = rest_keep_out(controller, sc.dim, sc.vehicle_radius_m, sc.obstacle_radii)[idx]
    return bool((keep_out_level(position, centres, axes + STUCK_M) <= 1.0).any())


def run_one(scenario_text: str, spec: str) -> dict:
    """Fly one scenario (TOML text) with one controller spec; the run's record. Any
    exception of the flight is caught and recorded: the run is aborted, not lost."""
    from harness.simulate import simulate
    sc = Scenario.model_validate(tomllib.loads(scenario_text))
    name, solver, prediction = parse_controller(spec)
    rec = dict.fromkeys(RUN_FIELDS, "")
    rec.update(run_id=f"{sc.name}__{spec}", scenario=sc.name, controller=spec,
               aborted=False, collision=False, **liveness_features(sc))
    try:  # the metrics too: a flight they cannot judge is an aborted run, not a lost one
        res = simulate(sc, name, solver=solver, prediction=prediction)
        rec.update(_outcome(sc, name, res), end_allowed_m=end_allowed_m(sc, name))
    except Exception as e:  # every failure of a flight is a result
        rec.update(aborted=True, error=f"{type(e).__name__}: {e}".replace("\n", " "))
    return rec


def floor_margin_m(name: str, flown: dict[str, float]) -> float | None:
    """How far above contact controller `name`'s hard floor lies [m], at the runtime
    parameters it flew (`flown`); None if it has none (the MPCs' is generated, the closed
    form's runtime parameters floor_margin and hard_floor)."""
    from harness.generated import load_manifest
    if name.startswith("mpc-"):
        mpc = load_manifest()["parameters"]["mpc"]
        return mpc["floor_margin_m"] if mpc["hard_floor"] else None
    return flown["floor_margin"] if flown.get("hard_floor") else None


def _outcome(sc: Scenario, name: str, res) -> dict:
    """A flown run's columns of RUN_FIELDS (run_one)."""
    from harness import metrics
    m = metrics.summary(res)
    clear = metrics.clearance(res) - sc.vehicle_radius_m  # surface to surface
    k = int(np.argmin(clear.min(axis=1))) if clear.size else 0
    delta = res.params["delta"]
    error = metrics.tracking_error(res)
    end_error = float(error[-1])
    # The largest tracking error in the flight's last STUCK_WINDOW_S (the distance to the
    # held end, where the reference holds that long), and the closest the vehicle came to
    # the end once the reference was there (at least the last sample).
    window_max = float(error[res.t >= res.t[-1] - STUCK_WINDOW_S].max())
    to_end = np.linalg.norm(res.position - res.ref[-1, :sc.dim], axis=1)
    closest = float(to_end[res.t >= min(sc.reference_end_s(), res.t[-1])].min())
    wall = walls(sc, name)
    at_wall = ended_at_wall(sc, name, wall, res.position[-1])
    floor = floor_margin_m(name, res.params)
    at_floor = "" if floor is None or not clear.size else bool(
        clear.min() < floor + FLOOR_TOL_M)
    if "h1" in res.info:  # closed form: the certificate h1 against its level δ
        under = m["h1_min"] < delta
    else:  # MPC: clearance beyond the radius against δ [m]
        under = m["msm"] < delta - MPC_DELTA_TOL_M
    return dict(
        collision=metrics.collisions(res) > 0, collision_samples=metrics.collisions(res),
        min_clearance_m=float(clear.min()) if clear.size else math.inf,
        min_clearance_t_s=float(res.t[k]), msm_m=m["msm"], min_h1=m.get("h1_min", ""),
        delta=delta, under_delta=bool(under), at_floor=at_floor, end_error_m=end_error,
        stuck=window_max > STUCK_M, end_window_max_m=window_max, end_closest_m=closest,
        reference_walled="" if wall is None else bool(len(wall)),
        ended_at_wall="" if at_wall is None else at_wall,
        mae_m=m["mae"], fallbacks=m.get("fallbacks", 0),
        least_violation_steps=_kind_steps(res, "least_violation"),
        escape_steps=_kind_steps(res, "escape"),
        solver_status=json.dumps(m.get("solver_status", {}), sort_keys=True),
        decision_median_s=m["decision_time_s"]["median"],
        decision_p99_s=m["decision_time_s"]["p99"],
        decision_max_s=m["decision_time_s"]["max"], execution_s=m["execution_time_s"],
        dropped_barrier_steps=m.get("dropped_barrier_steps", ""))


def _kind_steps(res, kind: str) -> int:
    """MPC steps on which fallback `kind` (controllers.FALLBACK_KINDS) flew."""
    from harness.controllers import FALLBACK_KINDS
    if "fallback_kind" not in res.info:
        return 0
    code = next(k for k, v in FALLBACK_KINDS.items() if v == kind)
    return int((res.info["fallback_kind"] == code).sum())


def failed_record(task: Task, why: str) -> dict:
    """The record of a run whose worker died on it twice: aborted, with the reason."""
    rec = dict.fromkeys(RUN_FIELDS, "")
    rec.update(run_id=task.run_id, scenario=task.scenario, family=task.family,
               controller=task.controller, aborted=True, collision=False, error=why)
    return rec


# ------------------------------------------------------------------------------ engines

def _local(tasks: list[Task], fn, workers: int) -> Iterator[tuple[Task, dict]]:
    """A concurrent.futures process pool. A dying worker breaks the whole pool, so the
    runs it took down are run again in a fresh pool; those that break it again are run
    one at a time, and a run that kills its own one-worker pool is counted as failed."""
    from concurrent.futures import ProcessPoolExecutor, as_completed
    from concurrent.futures.process import BrokenProcessPool
    from multiprocessing import get_context

    def rounds(todo: list[Task], width: int) -> Iterator[tuple[Task, dict | None]]:
        with ProcessPoolExecutor(width, mp_context=get_context("spawn")) as pool:
            futures = {pool.submit(fn, t.text, t.controller): t for t in todo}
            try:
                for f in as_completed(futures):
                    try:
                        yield futures[f], f.result()
                    except BrokenProcessPool:
                        yield futures[f], None
            finally:  # Ctrl-C or the caller stopped: drop what has not started
                pool.shutdown(wait=False, cancel_futures=True)

    broken = tasks
    for width in (workers, workers):  # the first round, then the retry of what broke
        todo, broken = broken, []
        for t, rec in rounds(todo, width) if todo else ():
            if rec is None:
                broken.append(t)
            else:
                yield t, rec
    for t in broken:  # broke twice: alone, to tell the run that kills from its neighbours
        [(_, rec)] = list(rounds([t], 1))
        yield t, rec or failed_record(t, "worker process died on this run, twice")


def _dask(tasks: list[Task], fn, scheduler) -> Iterator[tuple[Task, dict]]:
    """A Dask distributed cluster (an address, or a Client). A task lost with its worker
    (after the scheduler's own retries) is retried once at the end, alone on the cluster,
    so that a run that kills its worker cannot take a neighbour down twice; a second loss
    is counted."""
    from distributed import Client, as_completed
    client = scheduler if isinstance(scheduler, Client) else Client(scheduler)
    futures = {client.submit(fn, t.text, t.controller, pure=False): t for t in tasks}
    lost = []
    try:
        for f in as_completed(list(futures)):
            t = futures.pop(f)
            try:
                yield t, f.result()
            except Exception:  # run_one catches the flight's own errors: the worker died
                lost.append(t)
        for t in lost:
            f = client.submit(fn, t.text, t.controller, pure=False)
            futures[f] = t
            try:
                rec = f.result()
            except Exception as e:
                rec = failed_record(t, f"worker lost twice: {type(e).__name__}: {e}")
            del futures[f]
            yield t, rec
    finally:
        for f in futures:
            f.cancel()
        if client is not scheduler:
            client.close()


def execute(tasks: list[Task], fn=run_one, workers: int = 1,
            scheduler=None) -> Iterator[tuple[Task, dict]]:
    """Run every task with fn(text, controller) → record; yield each as it finishes."""
    if not tasks:
        return iter(())
    if scheduler is not None:
        return _dask(tasks, fn, scheduler)
    return _local(tasks, fn, max(1, workers))


# ---------------------------------------------------------------------------- the journal

class Journal:
    """runs.csv: one row per finished run, appended and flushed as each finishes, so an
    interrupted campaign keeps every finished run and resumes after the last."""

    def __init__(self, path: Path):
        self.path = path
        if path.exists():
            text = path.read_bytes()
            header = text.split(b"\n", 1)[0].decode(errors="replace").strip()
            if b"\n" in text and header != ",".join(RUN_FIELDS):  # rows would misalign
                raise CampaignError(
                    f"{path}: its columns are not this version's (another quadcbf wrote it); "
                    f"resume it with that version, or give a new --out")
            if text and not text.endswith(b"\n"):  # a row cut by a kill: drop it
                path.write_bytes(text[:text.rfind(b"\n") + 1])
        self.rows = self.read()
        self._file = None

    def read(self) -> list[dict]:
        """The finished rows on disk (a last row cut short is not one)."""
        if not self.path.exists():
            return []
        text = self.path.read_text()
        return list(csv.DictReader(io.StringIO(text[:text.rfind("\n") + 1])))

    @property
    def done(self) -> set[str]:
        return {r["run_id"] for r in self.rows}

    def append(self, rec: dict) -> None:
        if self._file is None:
            new = not self.path.exists() or self.path.stat().st_size == 0
            self._file = self.path.open("a", newline="")
            self._writer = csv.DictWriter(self._file, RUN_FIELDS)
            if new:
                self._writer.writeheader()
        row = {k: rec.get(k, "") for k in RUN_FIELDS}
        self._writer.writerow(row)
        self._file.flush()
        os.fsync(self._file.fileno())
        self.rows.append({k: str(v) for k, v in row.items()})

    def close(self) -> None:
        if self._file is not None:
            self._file.close()
            self._file = None


# ---------------------------------------------------------------------------- summaries

def wilson(k: int, n: int) -> tuple[float, float]:
    """95 % Wilson score interval of a binomial proportion k/n (scipy's)."""
    if n == 0:
        return (0.0, 1.0)
    ci = binomtest(k, n).proportion_ci(confidence_level=0.95, method="wilson")
    return (float(ci.low), float(ci.high))


def _flag(row: dict, key: str) -> bool:
    return row[key] == "True"


def _number(row: dict, key: str) -> float:
    return float(row[key]) if row[key] not in ("", None) else math.nan


def outcome(row: dict) -> int:
    """Index into OUTCOMES of a run's worst outcome."""
    for i, key in reversed(list(enumerate(("", "under_delta", "stuck", "collision",
                                            "aborted")))):
        if key and _flag(row, key):
            return i
    return 0


STUCK_REASONS = ("at_margin", "arrived_then_left", "walled", "never_arrived")


def stuck_reason(row: dict) -> str:
    """A stuck run was forced by its margin (the nearest point the margin allows lies more
    than STUCK_M from the end, end_allowed_m, and the run ended within STUCK_M beyond it),
    or came within STUCK_M of the end and left it, or never came that close: stopped in
    front of a wall of keep-outs that the reference runs into (ended_at_wall), or elsewhere.
    A run that rests on its margin farther from the end than STUCK_M where the nearest
    allowed point is not is not excused: another point of the margin would have done."""
    allowed = _number(row, "end_allowed_m")
    if allowed > STUCK_M and _number(row, "end_error_m") <= allowed + STUCK_M:
        return "at_margin"
    if _number(row, "end_closest_m") <= STUCK_M:
        return "arrived_then_left"
    return "walled" if _flag(row, "ended_at_wall") else "never_arrived"


def summarise(rows: list[dict]) -> dict:
    """controllers.<controller>.<family | all>.{runs, collision_runs, aborted_runs,
    under_delta_runs, at_floor_runs, stuck_runs, fallback_runs, min_clearance_m, …} with
    95 % Wilson intervals of every rate."""
    out: dict = {}
    groups: dict = {}
    for r in rows:
        for fam in (r["family"], "all"):
            groups.setdefault(r["controller"], {}).setdefault(fam, []).append(r)
    for ctrl, fams in sorted(groups.items()):
        for fam, rs in sorted(fams.items()):
            n = len(rs)
            flown = [r for r in rs if not _flag(r, "aborted")]
            s = {"runs": n, "flown_runs": len(flown)}
            for key in ("collision", "aborted", "under_delta", "at_floor", "stuck"):
                k = sum(_flag(r, key) for r in rs)
                lo, hi = wilson(k, n)
                s[f"{key}_runs"] = k
                s[f"{key}_rate"] = {"rate": k / n, "ci95": [lo, hi]}
            # Why each stuck run is stuck, one reason each (stuck_reason), and the rate of
            # those that are not the controller's own margin.
            why = [stuck_reason(r) for r in rs if _flag(r, "stuck")]
            for reason in STUCK_REASONS:
                s[f"stuck_{reason}_runs"] = why.count(reason)
            k = s["stuck_runs"] - s["stuck_at_margin_runs"]
            lo, hi = wilson(k, n)
            s["stuck_not_at_margin_rate"] = {"rate": k / n, "ci95": [lo, hi]}
            s["floor_judged"] = any(r["at_floor"] != "" for r in flown)
            s["fallback_runs"] = sum(_number(r, "fallbacks") > 0 for r in flown)
            clear = [_number(r, "min_clearance_m") for r in flown]
            s["min_clearance_m"] = min(clear) if clear else None
            s["clearance_p01_m"] = float(np.percentile(clear, 1)) if clear else None
            s["mae_median_m"] = float(np.median([_number(r, "mae_m") for r in flown])) \
                if flown else None
            s["decision_p99_max_s"] = max((_number(r, "decision_p99_s") for r in flown),
                                          default=None)
            s["errors"] = sorted({r["error"].split(":")[0] for r in rs if r["error"]})
            out.setdefault(ctrl, {})[fam] = s
    return {"controllers": out}


def summary_markdown(summary: dict, meta: dict) -> str:
    def share(r):
        return f"{100 * r['rate']:.1f} %, {100 * r['ci95'][0]:.1f}–{100 * r['ci95'][1]:.1f}"

    def rate(s, key):
        return f"{s[f'{key}_runs']} ({share(s[f'{key}_rate'])})"

    def not_at_margin(s):
        k = s["stuck_runs"] - s["stuck_at_margin_runs"]
        return f"{k} ({share(s['stuck_not_at_margin_rate'])})"
    unfinished = summary["runs_total"] - summary["runs_finished"]
    L = ["# quadcbf campaign", "",
         f"Seed {meta['seed']}, {meta['per_family']} scenarios per family "
         f"({', '.join(meta['families'])}), controllers {', '.join(meta['controllers'])}.",
         *([f"**Interrupted: {summary['runs_finished']} of {summary['runs_total']} runs "
            f"finished** ({unfinished} to go: run the same command again to resume)."]
           if unfinished else []),
         "Counts with the rate and its 95 % Wilson interval. Clearance is surface to surface "
         "(centre distance − obstacle radius − vehicle radius; < 0 is a collision). "
         f"Under δ: closed form h1 < δ, MPC clearance beyond the radius < δ − "
         f"{MPC_DELTA_TOL_M * 100:.0f} cm. At the floor: the run's worst clearance came "
         f"within the controller's hard floor margin + {FLOOR_TOL_M * 100:.0f} cm of contact "
         "(the floor, not δ, was the binding limit; — where the controller has no floor). "
         f"Stuck: > {STUCK_M} m from the reference's end at "
         f"some time in the flight's last {STUCK_WINDOW_S:.0f} s (generated references hold "
         "their end for the last seconds); of those, at margin (forced by it): the nearest "
         f"point the controller's own rest margin allows lies more than {STUCK_M} m from the "
         f"end and the run ended within {STUCK_M} m beyond it; arrived: came within {STUCK_M} m "
         "of the end, then left it; walled: never came that close, and stopped within "
         f"{STUCK_M} m of a group of obstacles whose keep-outs overlap and which the "
         "reference runs into (static obstacles only); never: the rest. Not at margin: "
         "all stuck runs but those at margin, of all runs.",
         "", "| controller | family | runs | collisions | aborted | under δ | at the floor | "
         "stuck | at margin / arrived / walled / never | stuck, not at margin | "
         "worst clearance (m) | median MAE (m) | fallback runs |", "|---" * 13 + "|"]
    for ctrl, fams in summary["controllers"].items():
        for fam, s in fams.items():
            worst = "—" if s["min_clearance_m"] is None else f"{s['min_clearance_m']:.3f}"
            mae = "—" if s["mae_median_m"] is None else f"{s['mae_median_m']:.3f}"
            L.append(f"| {ctrl} | {fam} | {s['runs']} | {rate(s, 'collision')} | "
                     f"{rate(s, 'aborted')} | {rate(s, 'under_delta')} | "
                     f"{rate(s, 'at_floor') if s['floor_judged'] else '—'} | {rate(s, 'stuck')} "
                     f"| {' / '.join(str(s[f'stuck_{w}_runs']) for w in STUCK_REASONS)} "
                     f"| {not_at_margin(s)} "
                     f"| {worst} | {mae} | {s['fallback_runs']} |")
    if meta.get("skipped_files"):
        L += ["", "Skipped scenario files:", ""]
        L += [f"- `{k}`: {v}" for k, v in meta["skipped_files"].items()]
    L += ["", "Figures: `clearance.png` (distribution of each run's worst clearance), "
          "`failures.png` (each run's outcome, scenario by controller).", ""]
    return "\n".join(L)


def plot_figures(rows: list[dict], out: Path) -> None:
    """clearance.png: the ECDF of each run's worst clearance per family and controller;
    failures.png: each run's worst outcome, controllers × scenarios, per family."""
    import harness.report  # noqa: F401 (it selects the Agg backend)
    import matplotlib.pyplot as plt
    from matplotlib.colors import ListedColormap
    fams = sorted({r["family"] for r in rows})
    ctrls = sorted({r["controller"] for r in rows})
    colour = {c: f"C{i}" for i, c in enumerate(ctrls)}  # one colour per controller
    fig, axes = plt.subplots(1, len(fams), figsize=(4.5 * len(fams), 3.6), squeeze=False)
    for ax, fam in zip(axes[0], fams):
        for c in ctrls:
            v = np.sort([_number(r, "min_clearance_m") for r in rows
                         if r["family"] == fam and r["controller"] == c
                         and not _flag(r, "aborted")])
            if v.size:
                ax.step(v, np.arange(1, v.size + 1) / v.size, where="post", color=colour[c])
        ax.axvline(0, color="tab:red", lw=1, ls="--")
        ax.set_title(fam)
        ax.set_xlabel("worst clearance [m]")
        ax.grid(alpha=0.3)
    axes[0][0].set_ylabel("fraction of runs ≤")
    fig.legend([plt.Line2D([], [], color=colour[c]) for c in ctrls], ctrls, fontsize=8,
               loc="lower center", ncol=len(ctrls))
    fig.tight_layout(rect=(0, 0.1, 1, 1))
    fig.savefig(out / "clearance.png", dpi=120)
    plt.close(fig)

    cmap = ListedColormap(["#d9f0d3", "#fee08b", "#fdae61", "#d73027", "#542788"])
    fig, axes = plt.subplots(len(fams), 1, figsize=(11, 1.2 + 0.45 * len(ctrls) * len(fams)),
                             squeeze=False)
    for ax, fam in zip(axes[:, 0], fams):
        mine = [r for r in rows if r["family"] == fam]
        scen = sorted({r["scenario"] for r in mine})
        flown = sorted({r["controller"] for r in mine})
        grid = np.full((len(flown), len(scen)), np.nan)
        for r in mine:
            grid[flown.index(r["controller"]), scen.index(r["scenario"])] = outcome(r)
        ax.imshow(np.ma.masked_invalid(grid), cmap=cmap, vmin=-0.5, vmax=len(OUTCOMES) - 0.5,
                  aspect="auto", interpolation="nearest")
        ax.set_yticks(range(len(flown)), flown, fontsize=7)
        ax.set_xticks([])
        ax.set_title(f"{fam}: {len(scen)} scenarios", fontsize=9)
    handles = [plt.Rectangle((0, 0), 1, 1, color=cmap(i)) for i in range(len(OUTCOMES))]
    fig.legend(handles, OUTCOMES, loc="lower center", ncol=len(OUTCOMES), fontsize=8)
    fig.tight_layout(rect=(0, 0.06, 1, 1))
    fig.savefig(out / "failures.png", dpi=120)
    plt.close(fig)


# ---------------------------------------------------------------------------- campaign

def user_scenarios(folder: Path) -> tuple[list[Scenario], dict[str, str]]:
    """Every valid *.toml in folder, and {file name: why} for the invalid ones."""
    if not folder.is_dir():
        raise CampaignError(f"{folder}: not a folder of scenario files")
    good, bad = [], {}
    for path in sorted(folder.glob("*.toml")):
        try:
            sc = load(path)
        except ScenarioError as e:
            bad[path.name] = str(e).replace("\n", " ")
            continue
        if any(g.name == sc.name for g in good):  # runs are named by their scenario
            bad[path.name] = f"a scenario named {sc.name!r} is already in {folder}"
        else:
            good.append(sc)
    if not good:
        raise CampaignError(f"{folder}: no valid scenario file"
                            + (f" ({len(bad)} invalid)" if bad else ""))
    return good, bad


def campaign(out: Path, *, per_family: int = 20, families: Iterable[str] = FAMILIES,
             controllers: Iterable[str] = CONTROLLERS, seed: int = 0,
             scenarios: Path | None = None, workers: int = 1, scheduler=None,
             fn=run_one, progress: bool = True, log=print) -> dict:
    """Draw (or read) the scenarios, fly every applicable (scenario, controller) pair not
    yet in out/runs.csv, and write summary.json, summary.md and the figures."""
    from tqdm import tqdm
    out = Path(out)
    families, controllers = list(families), list(controllers)
    if per_family < 1 or workers < 1:
        raise CampaignError(f"--per-family and --workers must be ≥ 1, got {per_family} and "
                            f"{workers}")
    for c in controllers:
        parse_controller(c)
    unknown = set(families) - set(FAMILIES)
    if unknown and scenarios is None:
        raise CampaignError(f"unknown family {sorted(unknown)} (have: {', '.join(FAMILIES)})")
    (out / "scenarios").mkdir(parents=True, exist_ok=True)
    skipped: dict[str, str] = {}
    chosen: list[tuple[str, Scenario]] = []
    if scenarios is not None:
        found, skipped = user_scenarios(Path(scenarios))
        for name, why in skipped.items():
            log(f"skipped {name}: {why}")
        chosen = [("user", s) for s in found]
        families = ["user"]
    else:
        for fam in families:
            for i in range(per_family):
                path = out / "scenarios" / fam / f"{scenario_id(fam, seed, i)}.toml"
                chosen.append((fam, load(path) if path.exists() else generate(fam, seed, i)[0]))
    tasks = []
    for fam, sc in chosen:
        path = out / "scenarios" / fam / f"{sc.name}.toml"
        text = scenario_toml(sc)
        if not path.exists():
            path.parent.mkdir(parents=True, exist_ok=True)
            path.write_text(text)
        tasks += [Task(sc.name, fam, c, text) for c in controllers if flies(c, sc.dim)]
    journal = Journal(out / "runs.csv")
    done = journal.done
    todo = [t for t in tasks if t.run_id not in done]
    meta = {"seed": seed, "per_family": per_family if scenarios is None else len(chosen),
            "families": families, "controllers": controllers, "skipped_files": skipped}
    bar = tqdm(total=len(tasks), initial=len(tasks) - len(todo), disable=not progress,
               unit="run", desc="campaign")
    try:
        for t, rec in execute(todo, fn, workers, scheduler):
            journal.append({**rec, "family": t.family})
            bar.update()
    finally:  # also on Ctrl-C: what finished is in runs.csv; summarise it
        bar.close()
        journal.close()
        wanted = {t.run_id for t in tasks}
        # From the file, not journal.rows: a Ctrl-C between a row's write and its append
        # to journal.rows would leave the summary one run short of runs.csv.
        rows = [r for r in journal.read() if r["run_id"] in wanted]
        summary = {**summarise(rows), "meta": meta, "runs_total": len(tasks),
                   "runs_finished": len(rows)}
        from harness.report import write_json
        write_json(summary, out / "summary.json")
        (out / "summary.md").write_text(summary_markdown(summary, meta))
        if rows:
            plot_figures(rows, out)
    return summary


def same_results(a: list[dict], b: list[dict]) -> list[str]:
    """Run ids whose records differ in anything but wall-clock timings."""
    key = lambda rows: {r["run_id"]: {k: v for k, v in r.items() if k not in TIMING_FIELDS}  # noqa: E731
                        for r in rows}
    ka, kb = key(a), key(b)
    return sorted(i for i in ka.keys() | kb.keys() if ka.get(i) != kb.get(i))

