"""Every physical and tuning parameter of quadcbf, with units, defaulting to the paper.

Each value is either *baked* into the generated C (and so into the manifest's parameter
hash) or a *runtime* input of a generated function. Vehicle constants, obstacle-slot counts
and integrator substeps are baked; controller gains, boundary axes, δ and μ are runtime
inputs, so EB and CB are one generated function flown with two parameter vectors and a
SITL vehicle can change them as MAVLink parameters.

Frame: local NED (x north, y east, z down); the planar model is the x–z plane
(z̈ = g − T cos φ cos θ / m in eqs. 1–3: z points down).
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import asdict, dataclass, field
from typing import Literal


@dataclass(frozen=True)
class Vehicle:
    """Quadrotor constants (paper §IV-A; only Iy is given: Ix = Iy, Iz = 2 Iy are ours)."""

    mass_kg: float = 0.3
    gravity_m_s2: float = 9.81
    inertia_kg_m2: tuple[float, float, float] = (1e-4, 1e-4, 2e-4)  # Ix, Iy, Iz


AttitudeGainReading = Literal["torque", "inertia_scaled"]


@dataclass(frozen=True)
class ClosedFormCBF:
    """PD tracking law (eq. 5) + projection CBF filter (eqs. 11–15) + attitude cascade.

    Position gains act on acceleration [1/s², 1/s]; attitude gains are read as torque
    gains [N·m/rad, N·m·s/rad] (the reading that flies; docs/deviations.md) unless
    ``attitude_gain_reading`` is ``"inertia_scaled"``, which multiplies them by the axis
    inertia.
    """

    kp: float = 60.0  # 1/s², x (and y)
    kd: float = 10.0  # 1/s
    kzp: float = 5.0  # 1/s², z
    kzd: float = 5.0  # 1/s
    k_att_p: float = 35.0  # N·m/rad, pitch (and roll)
    k_att_d: float = 2.0  # N·m·s/rad
    k_yaw_p: float = 35.0  # N·m/rad, 3D only: yaw held at 0 (the paper gives no yaw law)
    k_yaw_d: float = 2.0  # N·m·s/rad
    att_rate_ff: float = 0.0  # 1, scale of θ̇d in the attitude loop (codegen.attitude)
    tilt_max: float = 0.5236  # rad (30°), thrust-vector tilt limit; ≥ π/2 disables it
    up_min: float = 1.0  # m/s², least upward specific force while the tilt limit is on
    delta: float = 0.2  # level of the dimensionless h1 (not metres, unlike MPC.delta_m)
    mu: float = 0.1  # s, velocity weight in h1 (eq. 11)
    boundaries_m: dict[str, tuple[float, ...]] = field(
        default_factory=lambda: {"eb": (5.0, 3.0), "cb": (5.0, 5.0)}
    )  # semi-axes of M (eq. 10), 2D: (a, c); 3D: (a, b, c)
    # Not in the paper (docs/deviations.md, "Closed-form fixes"). Each obstacle gets its own
    # M_i whose rest boundary h1 = δ has semi-axes a√δ + ρ_i, ρ_i = s (r_i + r_vehicle).
    r_vehicle: float = 0.15  # m, vehicle radius; the harness sets the scenario's
    radius_scale: float = 1.0  # 1 (dimensionless): radius-aware boundary; 0: point obstacles
    kappa: float = 20.0  # m/s², recovery κ(δ − h1)₊ along M d when h1 < δ
    k_escape: float = 0.1  # 1, least tangential command per m/s² the filter blocks
    escape_bias: float = 0.1  # 1, weight of the fixed passing side against the command's own
    v_max: float = 3.0  # m/s, cap on eq. 5's velocity setpoint (chosen on campaign seed 1)
    keep_outward: float = 1.0  # 1: D⊥ also needs the nominal to break eq. 18; 0: h1 < δ alone
    brake_ahead: float = 1.0  # 1 (3D only): closing speed capped so that it can stop in time
    # Hard floor (docs/deviations.md, "A hard floor under δ"): each kept obstacle's contact
    # sphere grown by floor_margin [m] is a barrier of its own whose rows are never given
    # up for δ's; hard_floor = 0 flies δ's command whatever the floors.
    floor_margin: float = 0.05  # m
    hard_floor: float = 1.0  # switch
    # The airframe's limits on what the cascade commands (docs/deviations.md, "Commands
    # within the airframe"; baked, so no input to the generated C exceeds them): thrust at
    # most thrust_max_to_weight · m g, each torque of u at most torque_max_n_m.
    thrust_max_to_weight: float = 4.0  # 1
    torque_max_n_m: float = 200.0  # N·m
    # Held reference (the onboard step, codegen/flight/quadcbf_cbf_step.c; not in the
    # paper): a reference held (Ȯ_d = Ö_d = 0, where it was a step before) inside a static
    # obstacle's rest keep-out, the boundary h1 = δ grown by hold_margin_m [m], is moved to
    # the nearest point outside every one on the vehicle's side, decided at the hold's
    # first step.
    # Left there, the vehicle rests on the boundary where eq. 5's pull has no tangential
    # part, which with k_p = 12 k_zp is not the nearest point it may rest at
    # (docs/deviations.md).
    hold_outside: bool = True
    hold_margin_m: float = 0.02
    # boundary points searched per keep-out for it: 2D angles (1,440: about 1 cm apart on
    # the default keep-outs), 3D a Fibonacci sphere (4,000: 5–8 cm apart)
    hold_samples: int = 1440
    # Wall detour (the onboard step, codegen/flight/quadcbf_detour.c; not in the paper): the MPC's
    # (MPC.wall_detour) on the closed form's rest keep-outs grown by detour_margin_m [m],
    # decided at the MPC's period on its window, the reference flown between its points
    # (2D only). Without it, eq. 5 pulls the vehicle into the notch between two keep-outs
    # that overlap across the reference, where it rests (docs/deviations.md).
    wall_detour: bool = True
    detour_margin_m: float = 0.1
    attitude_gain_reading: AttitudeGainReading = "torque"


def cbf2d_defaults() -> ClosedFormCBF:
    """Paper §IV-A, 2D x–z controller."""
    return ClosedFormCBF()


def cbf3d_defaults() -> ClosedFormCBF:
    """Paper §IV-A, 3D ellipsoid controller: δ = 0.15, roll/pitch gains 100/30, (1, 2, 3)."""
    return ClosedFormCBF(
        k_att_p=100.0,
        k_att_d=30.0,
        k_yaw_p=100.0,
        k_yaw_d=30.0,
        att_rate_ff=1.0,
        delta=0.15,
        r_vehicle=0.1,
        boundaries_m={"eb": (1.0, 2.0, 3.0)},
        hold_samples=4000,
    )


@dataclass(frozen=True)
class Plant:
    """The simulated vehicle: the continuous model (eqs. 1–4) over one physics period.

    Under the attitude loop (the closed form's plant) the attitude is solved exactly and the
    translation by graded Gauss–Legendre quadrature (codegen.models, "exact attitude
    plant"; docs/deviations.md, A): the attitude pole near −k_att_d/I (−2e4 1/s in 2D, −3e5
    1/s in 3D) costs no substeps. With torques held (the MPCs' plant) nothing is stiff and
    eqs. 1–4 are integrated by ``rk4_substeps`` RK4 steps.
    """

    physics_period_s: float = 1e-3
    rk4_substeps: int = 20  # torque-input plant: h = 50 µs
    # Exact attitude plant: gauss_nodes Gauss–Legendre nodes on each interval of the dyadic
    # mesh [0, 2⁻ᴸ h], [2⁻ᴸ h, 2¹⁻ᴸ h], …, [h/2, h], L = graded_levels_2d/3d. 2D grades it:
    # its fast mode, 1/20 of the period, leaves more in the translation than 3D's (1/300),
    # which the control variate alone removes (one-period velocity error ≤ 5e-15 m/s; 2D
    # with L = 0: 8e-11, with L = 4: 3e-15).
    gauss_nodes: int = 3
    graded_levels_2d: int = 4
    graded_levels_3d: int = 0
    # Squarings the matrix exponential may take (codegen.expm), on the balanced matrix
    # (codegen.models: attitude_transition), whose 1-norm is about 2 (√(k_att_p/I) +
    # k_att_d/I) t [t ≤ h]: 40 covers any gains a vehicle has. Each squaring costs accuracy
    # (tests/test_plant.py: ≤ 4e-12 at the shipped gains, 4.4e-10 at k_att_p = 1e6,
    # k_att_d = 1e2 N·m/rad); squarings past the needed number are selects that keep the
    # matrix: they cost time only.
    expm_squarings: int = 40


@dataclass(frozen=True)
class Simulation:
    """Closed-loop rates. The control period is an integer multiple of the physics period."""

    control_period_s: float = 1e-3  # closed-form CBF at 1 kHz (the paper gives no rate)
    obstacle_slots: int = 8  # obstacles one closed-form controller call sees
    # Of those, the barriers its filter keeps, the active ones of least h1 (the "K most
    # relevant"; docs/deviations.md): as many as the vehicle has axes.
    relevant_slots_2d: int = 2
    relevant_slots_3d: int = 3


@dataclass(frozen=True)
class MPC:
    """NMPC of paper §III-B (eqs. 19–23) with our readings of its gaps (docs/deviations.md).

    Baked into the generated solvers, except δ, μ and the CBF decay rates, which are
    runtime parameters (so a SITL vehicle can set them).
    """

    horizon: int = 15  # N
    ts_s: float = 0.1  # T, Euler step of eq. 20 and the control period
    prediction: Literal["euler", "rk4"] = "euler"  # eq. 20 as published, or RK4 (docs/mpc.md)
    # Cost of the predicted end state x_N (not in the paper's eq. 21, which weights x_N as
    # every other step): "lqr" weights ‖x_N − x_r‖² by P, the LQR cost-to-go of the stage
    # weights about hover (codegen.mpc.terminal_weight), so the cost stands for the steps
    # beyond the horizon; "none" is the paper's (docs/deviations.md).
    terminal_cost: Literal["none", "lqr"] = "lqr"
    q_w: float = 0.8024
    r1w: float = 0.1813
    x_w: float = 0.9997
    z_w: float = 0.8708
    theta_w: float = 0.2295
    input_split: tuple[float, float] = (0.4, 0.6)  # (U1, U2) shares of R1 and R2
    v_max_m_s: float = 1.5  # |ẋ|, |ż|
    theta_max_rad: float = 0.5
    theta_dot_max_rad_s: float = 0.1
    u1_max_n_m: float = 0.5  # |U1|, pitch torque
    u2_range_n: tuple[float, float] = (-4.0, 20.0)  # U2, thrust
    du_max: float = 0.1  # |Δu| per step, both inputs
    delta_m: float = 0.4  # m beyond the obstacle radius (the closed form's δ is a level of h1)
    mu_s: float = 0.6  # velocity weight of the CBF barrier
    gamma: float = 0.3  # discrete CBF: h(x_{k+1}) ≥ (1 − γ) h(x_k), per step (eq. 23 corrected)
    alpha_1_s: float = 3.0  # continuous variant: ḣ + α h ≥ 0
    cbf_shape: tuple[float, float] = (5.0 / 3.0, 1.0)  # EB aspect (a/c, 1): M ∝ EB matrix
    obstacle_slots: int = 3
    # Hard floor (not in the paper): under the soft keep-out δ, which a slack may loosen
    # where it cannot be kept (a gap narrower than 2δ), the predicted centre distance to
    # every slot's obstacle never goes below contact (r + the vehicle's radius, runtime
    # parameter r_vehicle) plus floor_margin_m, with no slack (codegen.mpc.Problem.
    # floor_rows). False: the slack is unbounded, as before the floor.
    hard_floor: bool = True
    floor_margin_m: float = 0.05  # m; also covers the chord between two 0.1 s samples
    r_vehicle_m: float = 0.15  # default of r_vehicle: the campaign's 2D vehicles
    slack_l1: float = 1e3  # exact-penalty weight on safety-constraint slack (per m²)
    slack_l2: float = 1e2  # per m⁴
    # Softened state limits (not in the paper, where they are hard and, with the hard Δu
    # rows, can be jointly infeasible): one slack per limit kind, in units of that limit
    # (σ = 0.1 allows 10 % over). Exact penalty: a plan within the limits is unchanged.
    limit_slack_l1: float = 1e3  # per unit of relative excess
    limit_slack_l2: float = 1e2  # per (unit of relative excess)²
    sqp_max_iter: int = 20  # converged mode
    sqp_tol: float = 1e-6  # step ∞-norm and constraint violation for "converged"
    # The Gauss–Newton Hessian of a solve's first iteration, factored once, for all its
    # iterations (True), or rebuilt at each. Either converges to the same KKT point (the
    # gradient and constraints are each iteration's); kept, an iteration after the first
    # skips building and factoring H (docs/mpc.md: the fixed Hessian).
    sqp_fixed_hessian: bool = True
    # Rows of a QP that the QP step holds for DAQP at once, their rows of DAQP's M in the
    # generated work array (the others are checked, not entered; an entered row that is
    # inactive and met makes room; docs/mpc.md; 40 keeps the MPCs within 64 KiB of RAM on
    # the M7, which `quadcbf profile --target cortex-m7` reports as ram_B). A QP
    # whose working set and broken rows need more fails (the generated call returns
    # non-zero) and is counted as refused. The working set holds at most 36.
    qp_rows_entered: int = 40
    ipopt_max_iter: int = 20  # the paper's IPOPT settings
    ipopt_tol: float = 1e-8
    # Fallback (the MPCs' onboard step, codegen/flight/quadcbf_mpc_step.c; not in the
    # paper): failed solves on which the previous plan is flown open loop before a fresh
    # fallback takes over. A short dropout
    # rides on the plan, a long one must not: the whole 15-step plan, flown open loop,
    # carried a vehicle at 1.4 m/s into an obstacle on a head-on campaign scenario.
    stale_plan_steps: int = 2
    # True: a solve that cannot be flown (status infeasible or numerical_failure, or a
    # failed call) is solved again from the cold plan, the last applied input held over
    # the horizon (it meets every hard input and Δu row), and the better of the two kept:
    # flyable before not, then the lower penalised objective (quadcbf_mpc_step.c;
    # docs/mpc.md, "Cold restart"). It recovers the full-step SQP's non-converged solves
    # that need slack where the NLP has a slack-free solution, but with the wall detour it
    # changed no campaign outcome, for a second solve on
    # every failed step: off.
    cold_restart: bool = False
    # Wall detour (codegen/flight/quadcbf_detour.c; not in the paper): the reference points
    # of the horizon that fall in the convex hull of a group of static obstacles whose
    # keep-outs (grown by detour_margin_m) overlap are moved, across the reference's
    # direction, out to the hull's edge on the group's nearer side. The NLP is unchanged;
    # its short horizon and obstacle-blind terminal cost make the notch between two
    # keep-outs a minimum it cannot leave, so it is never asked to aim into one.
    wall_detour: bool = True
    # m, added to each keep-out's semi-axes for the groups; an obstacle moving less than
    # this over the horizon counts as static
    detour_margin_m: float = 0.1
    # Bryson scales of the position-hold fallback's LQR (weights 1/scale²): the largest
    # acceptable excursion of each state [m, m/s, m, m/s, rad, rad/s] and input [N·m, N].
    hold_state_scale: tuple[float, ...] = (0.5, 0.5, 0.5, 0.5, 0.2, 1.0)
    hold_input_scale: tuple[float, float] = (0.01, 1.0)
    # m: the farthest that last resort's point of rest is pushed out of the keep-outs the
    # vehicle is in (quadcbf_mpc_step.c: escape_point), within the LQR's 0.5 m scale
    escape_step_m: float = 0.5


@dataclass(frozen=True)
class Onboard:
    """The flight computer's side of the controllers, beside the generated functions: the
    hand-written C of the flight library (codegen/flight/). Baked into
    generated/quadcbf_config.h, where it sizes that C's static arrays."""

    # obstacles (a count): the most the onboard step holds and ranks, most relevant first,
    # into a controller's K obstacle slots (Simulation.obstacle_slots for the closed form,
    # MPC.obstacle_slots for the MPCs); QUADCBF_OBSTACLES_MAX. At least every K.
    obstacles_max: int = 32


@dataclass(frozen=True)
class Codegen:
    """Options handed to CasADi's code generator; part of the manifest hash."""

    casadi_int: str = "int"
    casadi_real: str = "double"
    symbol_prefix: str = "quadcbf_"


@dataclass(frozen=True)
class Parameters:
    vehicle: Vehicle = field(default_factory=Vehicle)
    cbf2d: ClosedFormCBF = field(default_factory=cbf2d_defaults)
    cbf3d: ClosedFormCBF = field(default_factory=cbf3d_defaults)
    plant: Plant = field(default_factory=Plant)
    simulation: Simulation = field(default_factory=Simulation)
    mpc: MPC = field(default_factory=MPC)
    onboard: Onboard = field(default_factory=Onboard)
    codegen: Codegen = field(default_factory=Codegen)

    def to_dict(self) -> dict:
        return asdict(self)

    def digest(self) -> str:
        """SHA-256 of the sorted JSON of every parameter."""
        text = json.dumps(self.to_dict(), sort_keys=True, separators=(",", ":"))
        return hashlib.sha256(text.encode()).hexdigest()


DEFAULT = Parameters()

# The flight envelope, local NED about home (z down), shared by the SITL vehicle
# (firmware_sim.envelope: setpoints, missions, obstacles) and the offline scenarios
# (harness.scenario). Not baked into the generated C, so not in the manifest's hash.
MAX_RANGE_M = 1000.0  # horizontal distance from home
MAX_ALTITUDE_M = 500.0  # above home; the vehicle refuses below home (NED z > 0)
MAX_SPEED_M_S = 20.0
MAX_ACCEL_M_S2 = 20.0  # about 2 g
MAX_OBSTACLE_RADIUS_M = 100.0
MAX_VEHICLE_RADIUS_M = 2.0  # the shipped scenarios' vehicles: 0.1–0.15 m

# Runtime controller parameters, set by `--set`, by the campaign or as the SITL vehicle's
# MAVLink parameters, are refused outside [0, RANGE_FACTOR × default] (a gain 5× its
# tuned value is already far outside the tuned loop: μ = 1e12 s flew static-2d's CB
# vehicle 923 km away), unless RUNTIME_RANGES gives the parameter its own [low, high].
# harness.controllers further excludes 0 where a parameter is divided by or is a level,
# and allows only 0 or 1 for a switch.
RANGE_FACTOR = 5.0
# v_max [m/s] up to 1e9: the literal reading's eq. 5 without the cap (docs/deviations.md)
# sets it above any speed a flight reaches (the harness ends one as diverged at 1e6).
V_MAX_OFF_M_S = 1e9
# In RUNTIME_RANGES, a low of FLOOR is default / RANGE_FACTOR, as far below the tuned value
# as the ceiling is above it, and a high of None is RANGE_FACTOR × default. The floored
# gains and shapes mean nothing at zero or a denormal, where the open low of "divided by"
# let them through: k_att_d = 0 is an undamped attitude loop (95.7 km below home after 6 s),
# kp or k_att_p = 0 no stiffness, a or δ = 1e-45 a barrier with no extent (the vehicle flew
# 0.05–0.23 m into the obstacle), tilt_max or v_max = 1e-45 a vehicle that cannot move.
# Those that mean something at 0 (radius_scale, kappa, k_escape, escape_bias, up_min, the
# MPCs' alpha) are the paper's readings or ablations, and keep it.
FLOOR = "floor"
RUNTIME_RANGES: dict[str, tuple[float | str, float | None]] = {
    **{name: (FLOOR, None) for name in (
        "kp", "kd", "kzp", "kzd",  # 1/s², 1/s: eq. 5's gains (kd, kzd: divided by)
        "k_att_p", "k_att_d", "k_yaw_p", "k_yaw_d",  # N·m/rad, N·m·s/rad: the inner loop
        "a", "b", "c",  # m, semi-axes of M (eq. 10)
        "delta")},  # closed form: a level of h1; MPCs: m beyond the radius
    # s: the closed form divides by μ (2/μ in eq. 13); a μ of a few control periods or
    # less turns the filter into a bang-bang the plant cannot follow
    "mu": (0.01, None),
    "gamma": (0.0, 1.0),  # 1, the share of h a step may lose (eq. 23)
    "att_rate_ff": (0.0, 1.0),  # 1, the scale of θ̇d (0: the paper's, 1: the exact rate)
    "keep_outward": (0.0, 1.0),  # switches
    "brake_ahead": (0.0, 1.0),
    "hard_floor": (0.0, 1.0),
    # rad, a cone's half-angle about up; ≥ π/2 disables it. 3, not π: a MAVLink REAL32
    # carries π as 3.1415927, above π, so the range's end could not be set
    "tilt_max": (FLOOR, 3.0),
    "r_vehicle": (0.0, MAX_VEHICLE_RADIUS_M),  # m, a scenario's vehicle_radius_m
    "v_max": (FLOOR, V_MAX_OFF_M_S),  # m/s
}


# Runtime parameters whose low end is refused where it is 0: divided by, or a level (the
# closed form's eq. 5 divides by kd and kzd; γ = 0 forbids h to decrease at all, eq. 23;
# an MPC's δ = 0 is a keep-out of the bare radius, on which MPC-CBF's calls fail).
OPEN_LOW_PARAMETERS = frozenset({"a", "b", "c", "delta", "mu", "tilt_max", "v_max", "kd",
                                 "kzd", "gamma"})
SWITCH_PARAMETERS = frozenset({"keep_outward", "brake_ahead", "hard_floor"})  # 0 or 1


def runtime_range(name: str, default: float) -> tuple[float, float]:
    """[low, high] of runtime parameter `name` whose generated default is `default`."""
    low, high = RUNTIME_RANGES.get(name, (0.0, None))
    return (default / RANGE_FACTOR if low == FLOOR else low,
            RANGE_FACTOR * default if high is None else high)
