"""The plant in the pieces the fast offline paths fly.

The step path (harness.simulate.Airframe) calls the controller and the plant once per
period. The offline fast paths fly many periods per call: the closed form's in C
(harness/csrc/closed_loop.c, its onboard step and the attitude plant's advance each
period, the plant's transition once per flight), an MPC's plant over its control period
in a CasADi ``mapaccum``, a loop around the plant function (nested by its ``base``, 10
calls per level), so the C stays small whatever the count. Both compose the same
generated CasADi functions (called, not re-derived, so a change to either flows through).
"""

from __future__ import annotations

import casadi as ca

from codegen.layout import Signal


def _fold_periods(step: ca.Function, periods: int, held: list[int], name: str,
                  signals_in, signals_out, prepare=None) -> ca.Function:
    """`periods` calls of step(x, …) → (x_next, …), x carried from call to call.

    Inputs at indices `held` are the same for every period; they are stacked into one
    column that the call repeats (a copy loop in the C). The others, and every output but
    the carried state, take one column per period. `prepare` maps the call's held inputs
    (by signals_in) to the step's, computed once per call (default: as they are).
    """
    n_in = step.n_in()
    sym = [ca.MX.sym(step.name_in(i), step.size_in(i)) for i in range(n_in)]
    held_col = ca.vertcat(*(sym[i] for i in held))
    offsets = [0]
    for i in held:
        offsets.append(offsets[-1] + step.size1_in(i))
    parts = ca.vertsplit(held_col, offsets)
    inner_args = [parts[held.index(i)] if i in held else sym[i] for i in range(n_in)]
    mapped = [i for i in range(n_in) if i and i not in held]
    inner = ca.Function(f"{name}_step", [sym[0], *(sym[i] for i in mapped), held_col],
                        step.call(inner_args))
    acc = inner.mapaccum(f"{name}_acc", periods)
    outer = [ca.MX.sym(s.name, s.size, s.columns) for s in signals_in]
    held_outer = [outer[i] for i in held]
    col = ca.vertcat(*(prepare(held_outer) if prepare else held_outer))
    res = acc.call([outer[0], *(outer[i] for i in mapped), col])
    return ca.Function(name, outer, res, [s.name for s in signals_in],
                       [s.name for s in signals_out])


def attitude_plant_parts(parts, plant, name: str):
    """The attitude plant (codegen.models.plant_function, attitude_loop=True) as its two
    pieces, for the closed form's offline flight (harness/csrc/closed_loop.c), which
    computes the transition once per flight and advances by it every physics period:
    `name`_transition (k_att, h) → phi, the exponentials of the inner loop's gains, and
    `name`_advance (x, setpoint, phi) → x_next. plant: (function, inputs, outputs, baked)
    of that plant; parts: its codegen.models.AttitudePlant."""
    _, p_in, p_out, _ = plant
    by_name = {s.name: s for s in p_in}
    k_att, h = (ca.MX.sym(by_name[k].name, by_name[k].size) for k in ("k_att", "h"))
    n_phi = parts.transition.size1_out(0)
    phi_signal = Signal("phi", tuple(f"phi{i}" for i in range(n_phi)))
    transition = ca.Function(f"{name}_transition", [k_att, h], [parts.transition(k_att, h)],
                             ["k_att", "h"], ["phi"])
    x, setpoint = (ca.MX.sym(by_name[k].name, by_name[k].size) for k in ("x", "setpoint"))
    phi = ca.MX.sym("phi", n_phi)
    advance = ca.Function(f"{name}_advance", [x, setpoint, phi],
                          [parts.advance(x, setpoint, phi)], ["x", "setpoint", "phi"],
                          [p_out[0].name])
    return [(transition, (by_name["k_att"], by_name["h"]), (phi_signal,), {"plant": name}),
            (advance, (by_name["x"], by_name["setpoint"], phi_signal), p_out,
             {"plant": name})]


def plant_periods(plant, periods: int, name: str):
    """`periods` physics periods of the plant with its input held: one MPC control period
    in one call. Inputs: the plant's; output x_next, the state after each period."""
    p_fn, p_in, p_out, _ = plant
    sym = [ca.MX.sym(s.name, s.size) for s in p_in]
    step = ca.Function(f"{name}_period", sym, [p_fn(*sym)])
    signals_out = (Signal(p_out[0].name, p_out[0].fields, periods),)
    fn = _fold_periods(step, periods, list(range(1, len(p_in))), name, p_in, signals_out)
    return fn, p_in, signals_out, {"periods": periods, "plant": p_fn.name()}
