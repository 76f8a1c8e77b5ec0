"""The set of functions quadcbf generates, and the runtime defaults the manifest carries."""

from __future__ import annotations

from dataclasses import dataclass, replace

import casadi as ca

from codegen.cbf import airframe_limits, cbf_controller
from codegen.layout import Signal, boundary_axis_fields, cbf_param_fields
from codegen.loop import attitude_plant_parts, plant_periods
from codegen.models import attitude_plant, plant_function
from codegen.mpc import SAFETY_KINDS, Problem, ipopt_solver, sqp_solver
from codegen.params import ClosedFormCBF, Parameters, Vehicle

IPOPT_C_KINDS = ("dc", "cbf")  # IPOPT as C for the two controllers of Table II
RK4_KINDS = ("dc", "cbf")  # RK4-prediction variants beside the paper's Euler


@dataclass(frozen=True)
class Spec:
    function: ca.Function
    inputs: tuple[Signal, ...]
    outputs: tuple[Signal, ...]
    baked: dict  # constants fixed at generation time, reported in the manifest
    glue: str = ""  # C appended to the generated source (codegen/mpc.py: qp_step)
    # In the flight library (codegen/library.py: generated/CMakeLists.txt's `quadcbf`):
    # the controllers a flight computer runs. Not the plants and the offline closed loops
    # (simulation), nor the IPOPT references (IPOPT's heap and C++ runtime).
    flight: bool = False


def specs(params: Parameters) -> list[Spec]:
    pre, v, sim = params.codegen.symbol_prefix, params.vehicle, params.simulation
    plant2d = plant_function(2, v, params.plant, pre + "plant2d", attitude_loop=False)
    plant_att = {dim: plant_function(dim, v, params.plant, f"{pre}plant{dim}d_att",
                                     attitude_loop=True) for dim in (2, 3)}
    relevant = {2: sim.relevant_slots_2d, 3: sim.relevant_slots_3d}
    cbf = {dim: cbf_controller(dim, v, airframe_limits(c, v), sim.obstacle_slots,
                               relevant[dim], f"{pre}cbf{dim}d")
           for dim, c in ((2, params.cbf2d), (3, params.cbf3d))}
    mpc_periods = round(params.mpc.ts_s / params.plant.physics_period_s)
    return [
        Spec(*plant2d),
        *(Spec(*plant_att[dim]) for dim in (2, 3)),
        *(Spec(*cbf[dim], flight=True) for dim in (2, 3)),
        # The fast offline paths (codegen.loop): the closed form's attitude plant in its
        # two pieces, and one MPC control period of the plant per call.
        *(Spec(*part) for dim in (2, 3)
          for part in attitude_plant_parts(attitude_plant(dim, v, params.plant),
                                           plant_att[dim], f"{pre}plant{dim}d")),
        Spec(*plant_periods(plant2d, mpc_periods, pre + "plant2d_periods")),
        *(Spec(*sqp_solver(Problem(params.mpc, v, kind), f"{pre}mpc_{kind}"), flight=True)
          for kind in SAFETY_KINDS),
        *(Spec(*sqp_solver(Problem(replace(params.mpc, prediction="rk4"), v, kind),
                           f"{pre}mpc_{kind}_rk4"), flight=True)
          for kind in RK4_KINDS),
        *(Spec(*ipopt_solver(Problem(params.mpc, v, kind), f"{pre}mpc_{kind}_ipopt"))
          for kind in IPOPT_C_KINDS),
    ]


def cbf_runtime_params(cbf: ClosedFormCBF, vehicle: Vehicle, dim: int,
                       boundary: str) -> dict[str, float]:
    """The runtime vector `p` of the closed-form controller, by field name.

    Attitude gains become torque gains here: as given (the reading that flies), or multiplied
    by the axis inertia under the "inertia_scaled" reading (roll/pitch by Iy, yaw by Iz).
    """
    scaled = cbf.attitude_gain_reading == "inertia_scaled"
    i_rp = vehicle.inertia_kg_m2[1] if scaled else 1.0
    i_yaw = vehicle.inertia_kg_m2[2] if scaled else 1.0
    axes = cbf.boundaries_m[boundary]
    if len(axes) != dim:
        raise ValueError(f"boundary {boundary!r} has {len(axes)} axes, a {dim}D model needs {dim}")
    values = {"kp": cbf.kp, "kd": cbf.kd, "kzp": cbf.kzp, "kzd": cbf.kzd,
              "k_att_p": cbf.k_att_p * i_rp, "k_att_d": cbf.k_att_d * i_rp,
              "k_yaw_p": cbf.k_yaw_p * i_yaw, "k_yaw_d": cbf.k_yaw_d * i_yaw,
              "att_rate_ff": cbf.att_rate_ff, "tilt_max": cbf.tilt_max, "up_min": cbf.up_min,
              "delta": cbf.delta, "mu": cbf.mu, "r_vehicle": cbf.r_vehicle,
              "radius_scale": cbf.radius_scale, "kappa": cbf.kappa,
              "k_escape": cbf.k_escape, "escape_bias": cbf.escape_bias,
              "v_max": cbf.v_max, "keep_outward": cbf.keep_outward,
              "floor_margin": cbf.floor_margin, "hard_floor": cbf.hard_floor,
              "brake_ahead": cbf.brake_ahead}
    values.update(zip(boundary_axis_fields(dim), axes))
    return {f: float(values[f]) for f in cbf_param_fields(dim)}


def controllers(params: Parameters) -> dict[str, dict]:
    """Named controller configurations: generated function + default runtime parameters."""
    pre, v = params.codegen.symbol_prefix, params.vehicle
    out = {}
    for dim, cbf in ((2, params.cbf2d), (3, params.cbf3d)):
        for boundary in cbf.boundaries_m:
            out[f"cbf-{boundary}/{dim}d"] = {
                "dim": dim, "kind": "cbf", "function": f"{pre}cbf{dim}d",
                "plant": f"{pre}plant{dim}d_att",
                "plant_parts": [f"{pre}plant{dim}d_transition", f"{pre}plant{dim}d_advance"],
                "control_period_s": params.simulation.control_period_s,
                "hold_margin_m": cbf.hold_margin_m if cbf.hold_outside else None,
                "detour_margin_m": cbf.detour_margin_m if cbf.wall_detour else None,
                "p": cbf_runtime_params(cbf, v, dim, boundary)}
    m = params.mpc
    for kind in SAFETY_KINDS:
        out[f"mpc-{kind.replace('_', '-')}/2d"] = {
            "dim": 2, "kind": "mpc", "function": f"{pre}mpc_{kind}",
            "rk4_function": f"{pre}mpc_{kind}_rk4" if kind in RK4_KINDS else None,
            "ipopt_function": f"{pre}mpc_{kind}_ipopt" if kind in IPOPT_C_KINDS else None,
            "safety": kind,
            "plant": f"{pre}plant2d", "plant_periods": f"{pre}plant2d_periods",
            "control_period_s": m.ts_s,
            "p": {"delta": m.delta_m, "mu": m.mu_s, "gamma": m.gamma, "alpha": m.alpha_1_s,
                  "r_vehicle": m.r_vehicle_m}}
    return out
