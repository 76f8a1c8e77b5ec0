"""Writes the onboard steps' model constants, quadcbf_controllers.h and .c: what the onboard
steps (codegen/flight/quadcbf_onboard.h) know of each generated controller."""

from __future__ import annotations

import math
from pathlib import Path

from codegen.layout import (boundary_axis_fields, input_fields, position_velocity_indices,
                            reference_fields, state_fields)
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


def _size(meta: dict, signal: str) -> int:
    return next(len(s["fields"]) for s in meta["outputs"] + meta["inputs"] if s["name"] == signal)


def _cbf_model(key: str, cfg: dict, params: Parameters, meta: dict) -> str:
    """The model constant of closed-form configuration `key` (its generated function's
    manifest entry: meta)."""
    dim, p = cfg["dim"], cfg["p"]
    c, names = c_name(key), list(p)
    cbf = params.cbf2d if dim == 2 else params.cbf3d
    ranges = [runtime_range(n, p[n]) for n in names]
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
    out = f"/* {key} */\n"
    out += _array("char* const", f"{c}_names", (f'"{n}"' for n in names))
    out += _array("double", f"{c}_defaults", (_real(p[n]) for n in names))
    out += _array("double", f"{c}_low", (_real(lo) for lo, _ in ranges))
    out += _array("double", f"{c}_high", (_real(hi) for _, hi in ranges))
    out += _array("unsigned char", f"{c}_flags",
                  (_flags(n, lo) for n, (lo, _) in zip(names, ranges)))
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


def write(folder: Path, params: Parameters, functions: dict) -> list[str]:
    """Writes HEADER and SOURCE into folder; returns their names."""
    cbf = {k: v for k, v in sorted(controllers(params).items()) if v["kind"] == "cbf"}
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

#endif
"""
    source = BANNER + "#include <math.h>\n\n#include \"quadcbf_controllers.h\"\n"
    source += "".join(f'#include "{functions[c["function"]]["header"]}"\n'
                      for c in {c["function"]: c for c in cbf.values()}.values())
    source += "\n" + "\n".join(_cbf_model(k, c, params, functions[c["function"]]) for k, c in cbf.items())
    source += ("\nconst quadcbf_cbf_model* const quadcbf_cbf_models[QUADCBF_CBF_MODELS] = {"
               + ", ".join(f"&{c_name(k)}" for k in cbf) + "};\n")
    (folder / HEADER).write_text(header)
    (folder / SOURCE).write_text(source)
    return [HEADER, SOURCE]
