"""Writes the onboard steps' model constants, quadcbf_controllers.h and .c: what the onboard
steps (codegen/flight/quadcbf_onboard.h) know of each generated controller: the closed
form's (quadcbf_cbf_model) and the MPCs' (quadcbf_mpc_model, one per generated SQP: Euler
and RK4 prediction)."""

from __future__ import annotations

import math
import re
from pathlib import Path


from codegen.layout import (boundary_axis_fields, input_fields, obstacle_slot_fields,
                            position_velocity_indices, reference_fields, state_fields)
from codegen.mpc import hold_gain, hover_input
from codegen.params import (OPEN_LOW_PARAMETERS, SWITCH_PARAMETERS, Parameters,
                            runtime_range)
from codegen.problems import controllers

HEADER = "quadcbf_controllers.h"
SOURCE = "quadcbf_controllers.c"
BANNER = "/* Written by `quadcbf generate` from codegen/params.py: never edit by hand. */\n"


def c_name(controller: str) -> str:
    """The C identifier of a controller configuration: "cbf-eb/2d" → quadcbf_cbf_eb2d."""
    return "quadcbf_" + controller.replace("-", "_").replace("/", "")


def _real(v: float) -> str:
    if math.isinf(v):
        return "INFINITY" if v > 0 else "-INFINITY"
    return repr(float(v))


def _array(kind: str, name: str, values) -> str:
    return f"static const {kind} {name}[] = {{{', '.join(values)}}};\n"


def _flags(name: str, low: float) -> str:
    flags = []
    if name in OPEN_LOW_PARAMETERS and low == 0:
        flags.append("QUADCBF_PARAM_OPEN_LOW")
    if name in SWITCH_PARAMETERS:
        flags.append("QUADCBF_PARAM_SWITCH")
    return " | ".join(flags) or "0"


def _rules(c: str, p: dict) -> str:
    """The arrays behind a model's quadcbf_param_rules (name, default, range, flags of each
    runtime parameter, in p's order), named after the model constant c."""
    names = list(p)
    ranges = [runtime_range(n, p[n]) for n in names]
    return (_array("char* const", f"{c}_names", (f'"{n}"' for n in names))
            + _array("double", f"{c}_defaults", (_real(p[n]) for n in names))
            + _array("double", f"{c}_low", (_real(lo) for lo, _ in ranges))
            + _array("double", f"{c}_high", (_real(hi) for _, hi in ranges))
            + _array("unsigned char", f"{c}_flags",
                     (_flags(n, lo) for n, (lo, _) in zip(names, ranges))))


def _size(meta: dict, signal: str) -> int:
    return next(len(s["fields"]) for s in meta["outputs"] + meta["inputs"] if s["name"] == signal)


def _cbf_model(key: str, cfg: dict, params: Parameters, meta: dict) -> str:
    """The model constant of closed-form configuration `key` (its generated function's
    manifest entry: meta)."""
    dim, p = cfg["dim"], cfg["p"]
    c, names = c_name(key), list(p)
    cbf = params.cbf2d if dim == 2 else params.cbf3d
    pos, vel = position_velocity_indices(dim)
    weight = params.vehicle.mass_kg * params.vehicle.gravity_m_s2
    u_safe = [weight if f == "thrust" else 0.0 for f in input_fields(dim)]
    axes = [names.index(a) for a in boundary_axis_fields(dim)]
    pad = lambda v: (list(v) + [0] * 3)[:3]  # noqa: E731
    mpc = params.mpc
    # the detour's hulls are plane ones: 2D only
    detour_margin = cfg["detour_margin_m"] if dim == 2 and cfg["detour_margin_m"] else -1.0
    every = round(mpc.ts_s / cfg["control_period_s"])
    if abs(every * cfg["control_period_s"] - mpc.ts_s) > 1e-12:
        raise ValueError(f"{key}: the MPC's period {mpc.ts_s} s is not a whole number of "
                         f"control periods ({cfg['control_period_s']} s)")
    out = f"/* {key} */\n" + _rules(c, p)
    out += f"""const quadcbf_cbf_model {c} = {{
    .name = "{key}", .dim = {dim}, .n_x = {len(state_fields(dim))},
    .n_ref = {len(reference_fields(dim))}, .n_u = {len(input_fields(dim))},
    .n_setpoint = {_size(meta, "setpoint")}, .slots = {meta["baked"]["slots"]},
    .i_position = {{{', '.join(map(str, pad(pos)))}}},
    .i_velocity = {{{', '.join(map(str, pad(vel)))}}},
    .call = {cfg["function"]},
    .horizon_s = {_real(mpc.horizon * mpc.ts_s)},
    .period_s = {_real(cfg["control_period_s"])},
    .hold_margin_m = {_real(cfg["hold_margin_m"] if cfg["hold_margin_m"] is not None else -1.0)},
    .hold_samples = {cbf.hold_samples},
    .i_axes = {{{', '.join(map(str, pad(axes)))}}}, .i_delta = {names.index("delta")},
    .i_radius_scale = {names.index("radius_scale")}, .i_r_vehicle = {names.index("r_vehicle")},
    .detour_margin_m = {_real(detour_margin)}, .detour_step_s = {_real(mpc.ts_s)},
    .detour_horizon = {mpc.horizon}, .detour_every = {every},
    .u_safe = {{{', '.join(_real(u) for u in u_safe)}}},
    .params = {{{len(names)}, {c}_names, {c}_defaults, {c}_low, {c}_high, {c}_flags}},
}};
"""
    return out


# The generated MPC solvers' signals, in the order the MPC step hands them over
MPC_INPUTS = ("x0", "u_prev", "ref", "obs", "p", "w_prev", "max_iter", "active_prev")
MPC_OUTPUTS = ("w", "u", "status", "iterations", "step_norm", "violation", "slack",
               "limit_slack", "cost", "active")
_SZ = re.compile(r"#define (\w+)_SZ_(ARG|RES|IW|W) (\d+)$", re.M)


def work_macros(folder: Path, meta: dict) -> dict[str, int]:
    """The generated header's *_SZ_* macros (what its C needs: ARG, RES, IW, W)."""
    return {kind: int(n) for _, kind, n in _SZ.findall((folder / meta["header"]).read_text())}


def mpc_models(params: Parameters, functions: dict) -> dict[str, dict]:
    """The MPC step's model constants to emit: C name → controller key, configuration,
    generated solver and prediction (one per generated SQP: the Euler one of every MPC,
    the RK4 one where generated). Checks that each solver has the signature the step
    calls (MPC_INPUTS, MPC_OUTPUTS)."""
    out = {}
    for key, cfg in sorted(controllers(params).items()):
        if cfg["kind"] != "mpc":
            continue
        for prediction, fn in (("euler", cfg["function"]), ("rk4", cfg["rk4_function"])):
            if fn is None:
                continue
            meta = functions[fn]
            have = (tuple(s["name"] for s in meta["inputs"]),
                    tuple(s["name"] for s in meta["outputs"]))
            if have != (MPC_INPUTS, MPC_OUTPUTS):
                raise ValueError(f"{fn}: the MPC step calls it with {MPC_INPUTS} → "
                                 f"{MPC_OUTPUTS}, it has {have}")
            name = c_name(key) + ("" if prediction == "euler" else "_rk4")
            out[name] = {"key": key, "cfg": cfg, "function": fn, "prediction": prediction}
    return out


def _mpc_model(c: str, spec: dict, params: Parameters, meta: dict) -> str:
    """The model constant c of one generated MPC solver (mpc_models' spec; the solver's
    manifest entry: meta). The escape's gain K is computed here, at generation time
    (codegen.mpc.hold_gain, in codegen.fixed_order's arithmetic)."""
    mpc, cfg, fn = params.mpc, spec["cfg"], spec["function"]
    names = list(cfg["p"])
    size = {s["name"]: len(s["fields"]) for s in meta["inputs"]}
    hover = hover_input(params.vehicle)
    low, high = [-mpc.u1_max_n_m, mpc.u2_range_n[0]], [mpc.u1_max_n_m, mpc.u2_range_n[1]]
    safe = [min(max(u, lo), hi) for u, lo, hi in zip(hover, low, high)]
    gain = hold_gain(mpc, params.vehicle)
    shape = (1.0, 1.0) if cfg["safety"] == "dc" else mpc.cbf_shape
    if size["obs"] != mpc.obstacle_slots * len(obstacle_slot_fields(2)):
        raise ValueError(f"{fn}: {size['obs']} obstacle inputs, the step fills "
                         f"{mpc.obstacle_slots} slots of {len(obstacle_slot_fields(2))}")
    reals = lambda v: ", ".join(_real(x) for x in v)  # noqa: E731
    return f"""/* {spec['key']}, {spec['prediction']} prediction */
{_rules(c, cfg["p"])}const quadcbf_mpc_model {c} = {{
    .name = "{spec['key']}", .prediction = "{spec['prediction']}", .call = {fn},
    .sz_arg = {fn}_SZ_ARG, .sz_res = {fn}_SZ_RES, .sz_iw = {fn}_SZ_IW, .sz_w = {fn}_SZ_W,
    .horizon = {mpc.horizon}, .ts_s = {_real(mpc.ts_s)}, .slots = {mpc.obstacle_slots},
    .n_w = {size["w_prev"]}, .n_active = {size["active_prev"]},
    .sqp_max_iter = {mpc.sqp_max_iter}, .stale_plan_steps = {mpc.stale_plan_steps},
    .cold_restart = {int(mpc.cold_restart)},
    .detour_margin_m = {_real(mpc.detour_margin_m if mpc.wall_detour else -1.0)},
    .keep_out_shape = {{{reals(shape)}}},
    .floor_margin_m = {_real(mpc.floor_margin_m if mpc.hard_floor else -1.0)},
    .escape_step_m = {_real(mpc.escape_step_m)},
    .u_hover = {{{reals(hover)}}}, .u_low = {{{reals(low)}}}, .u_high = {{{reals(high)}}},
    .hold_gain = {{{{{reals(gain[0])}}},
                  {{{reals(gain[1])}}}}},
    .u_safe = {{{reals(safe)}}},
    .i_delta = {names.index("delta")}, .i_r_vehicle = {names.index("r_vehicle")},
    .params = {{{len(names)}, {c}_names, {c}_defaults, {c}_low, {c}_high, {c}_flags}},
}};
"""


def _mpc_header(folder: Path, params: Parameters, functions: dict, models: dict) -> str:
    """The MPC step's sizes (each the largest over the generated MPC solvers; a build for
    one controller may set them to its own) and its models' declarations."""
    metas = [functions[s["function"]] for s in models.values()]
    work = [work_macros(folder, m) for m in metas]
    size = lambda sig: max(len(s["fields"]) for m in metas for s in m["inputs"]  # noqa: E731
                           if s["name"] == sig)
    sizes = {"HORIZON_MAX": params.mpc.horizon, "SLOTS_MAX": params.mpc.obstacle_slots,
             "NW_MAX": size("w_prev"), "NACT_MAX": size("active_prev"), "NP_MAX": size("p"),
             "SZ_ARG_MAX": max(w["ARG"] for w in work), "SZ_RES_MAX": max(w["RES"] for w in work),
             "SZ_IW_MAX": max(1, max(w["IW"] for w in work)),
             "SZ_W_MAX": max(1, max(w["W"] for w in work))}
    out = "".join(f"#ifndef QUADCBF_MPC_{k}\n#define QUADCBF_MPC_{k} {v}\n#endif\n"
                  for k, v in sizes.items())
    out += "#define QUADCBF_MPC_PATH_MAX (3 * QUADCBF_MPC_HORIZON_MAX) /* the detour's look-ahead */\n"
    out += "\n" + "".join(f"extern const quadcbf_mpc_model {c};\n" for c in models)
    out += (f"\n#define QUADCBF_MPC_MODELS {len(models)}\n"
            "extern const quadcbf_mpc_model* const quadcbf_mpc_models[QUADCBF_MPC_MODELS];\n")
    return out


def _mpc_source(params: Parameters, functions: dict, models: dict) -> str:
    """The MPC models' constants, their solvers' headers first."""
    out = "".join(f'#include "{functions[s["function"]]["header"]}"\n' for s in models.values())
    out += "\n" + "\n".join(_mpc_model(c, s, params, functions[s["function"]])
                             for c, s in models.items())
    out += ("\nconst quadcbf_mpc_model* const quadcbf_mpc_models[QUADCBF_MPC_MODELS] = {"
            + ", ".join(f"&{c}" for c in models) + "};\n")
    return out


def write(folder: Path, params: Parameters, functions: dict) -> list[str]:
    """Writes HEADER and SOURCE into folder; returns their names."""
    cbf = {k: v for k, v in sorted(controllers(params).items()) if v["kind"] == "cbf"}
    mpc = mpc_models(params, functions)
    nx = max(len(state_fields(c["dim"])) for c in cbf.values())
    nref = max(len(reference_fields(c["dim"])) for c in cbf.values())
    nu = max(len(input_fields(c["dim"])) for c in cbf.values())
    n_sp = max(_size(functions[c["function"]], "setpoint") for c in cbf.values())
    n_p = max(len(c["p"]) for c in cbf.values())
    for c in cbf.values():  # what the step gives the closed form's call
        work = functions[c["function"]]["work"]
        if work["sz_iw"] or work["sz_arg"] > 4 or work["sz_res"] > 9:
            raise ValueError(f"{c['function']}: the closed form's onboard step calls it with "
                             f"4 inputs, 9 outputs and no integer work, it needs {work}")
    sz_w = max(functions[c["function"]]["work"]["sz_w"] for c in cbf.values())
    header = BANNER + f"""#ifndef QUADCBF_CONTROLLERS_H
#define QUADCBF_CONTROLLERS_H

#include "quadcbf_config.h" /* QUADCBF_OBSTACLES_MAX */

#define QUADCBF_SLOT_WIDTH_MAX 11 /* a 3D obstacle slot: centre, velocity, accel., r, on */
#define QUADCBF_CBF_SLOTS_MAX {params.simulation.obstacle_slots}
#define QUADCBF_CBF_NX_MAX {nx}
#define QUADCBF_CBF_NREF_MAX {nref}
#define QUADCBF_CBF_NU_MAX {nu}
#define QUADCBF_CBF_NSP_MAX {n_sp}
#define QUADCBF_CBF_NP_MAX {n_p}
#define QUADCBF_CBF_SZ_W_MAX {max(sz_w, 1)} /* the generated call's work array */
#define QUADCBF_CBF_WINDOW_MAX {3 * params.mpc.horizon} /* the detour's window: 3 horizons */

#include "quadcbf_model.h"

""" + "".join(f"extern const quadcbf_cbf_model {c_name(k)};\n" for k in cbf) + f"""
#define QUADCBF_CBF_MODELS {len(cbf)}
extern const quadcbf_cbf_model* const quadcbf_cbf_models[QUADCBF_CBF_MODELS];

""" + _mpc_header(folder, params, functions, mpc) + """
#endif
"""
    source = BANNER + "#include <math.h>\n\n#include \"quadcbf_controllers.h\"\n"
    source += "".join(f'#include "{functions[c["function"]]["header"]}"\n'
                      for c in {c["function"]: c for c in cbf.values()}.values())
    source += "\n" + "\n".join(_cbf_model(k, c, params, functions[c["function"]]) for k, c in cbf.items())
    source += ("\nconst quadcbf_cbf_model* const quadcbf_cbf_models[QUADCBF_CBF_MODELS] = {"
               + ", ".join(f"&{c_name(k)}" for k in cbf) + "};\n")
    source += "\n" + _mpc_source(params, functions, mpc)
    (folder / HEADER).write_text(header)
    (folder / SOURCE).write_text(source)
    return [HEADER, SOURCE]
