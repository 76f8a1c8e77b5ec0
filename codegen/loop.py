"""Closed loops in generated C: many physics periods per call, for fast offline flights.

The step path (harness.simulate.Airframe) calls the controller and the plant from Python
once per period. The functions here compose the same generated CasADi functions (called,
not re-derived, so a change to either flows through) in a CasADi ``mapaccum``: one call
flies a chunk of periods and returns every state and every controller output. mapaccum
generates a loop around the step function (nested by its ``base``, 10 calls per level),
so the C stays small whatever the chunk.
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


def closed_loop(controller, plant, parts, chunk: int, name: str):
    """`chunk` physics periods of controller then plant, the controller at every period
    (the closed form's control period is the physics period).

    controller, plant: (function, inputs, outputs, baked) as codegen.cbf.cbf_controller
    and codegen.models.plant_function return them; parts: the plant's
    codegen.models.AttitudePlant, whose transition (the exponentials) the call computes
    once, from the gains in p and h, and whose advance runs every period. Inputs: x
    (initial state), each controller input but x and p with one column per period, p (the
    controller's runtime parameters, by its layout) and h (the plant's step). Outputs:
    x_next, the state after each period, and every controller output at each period.
    """
    c_fn, c_in, c_out, _ = controller
    p_fn, p_in, p_out, _ = plant
    by_name = {s.name: s for s in c_in}
    per_period = [s for s in c_in if s.name not in ("x", "p")]
    step_in = [by_name["x"], *per_period, by_name["p"]]
    sym = {s.name: ca.MX.sym(s.name, s.size) for s in c_in}
    phi = ca.MX.sym("phi", parts.transition.size1_out(0))
    out = c_fn.call(sym)
    # The plant's commanded input by name; the rest (the inner loop's gains) are read from
    # the controller's p by field name, as harness.simulate.Airframe latches them.
    commanded = next(s for s in p_in if s.name in out)
    gains = next(s for s in p_in if s.name not in ("x", "h", commanded.name))
    p_fields = by_name["p"].fields
    x_next = parts.advance(sym["x"], out[commanded.name], phi)
    # Every generated signal is dense (codegen.emit refuses others), so the outputs stack
    # into one column per period.
    step = ca.Function(f"{name}_period", [*(sym[s.name] for s in step_in), phi],
                       [x_next, *(out[s.name] for s in c_out)])
    signals_in = (by_name["x"], *(Signal(s.name, s.fields, chunk) for s in per_period),
                  by_name["p"], next(s for s in p_in if s.name == "h"))

    def prepare(held):
        p, h = held
        k_att = ca.vertcat(*(p[p_fields.index(f)] for f in gains.fields))
        return [p, parts.transition(k_att, h)]

    signals_out = (Signal(p_out[0].name, p_out[0].fields, chunk),
                   *(Signal(s.name, s.fields, chunk) for s in c_out))
    fn = _fold_periods(step, chunk, [len(step_in) - 1, len(step_in)], name, signals_in,
                       signals_out, prepare)
    return fn, signals_in, signals_out, {"periods": chunk, "controller": c_fn.name(),
                                         "plant": p_fn.name()}


def plant_periods(plant, periods: int, name: str):
    """`periods` physics periods of the plant with its input held: one MPC control period
    in one call. Inputs: the plant's; output x_next, the state after each period."""
    p_fn, p_in, p_out, _ = plant
    sym = [ca.MX.sym(s.name, s.size) for s in p_in]
    step = ca.Function(f"{name}_period", sym, [p_fn(*sym)])
    signals_out = (Signal(p_out[0].name, p_out[0].fields, periods),)
    fn = _fold_periods(step, periods, list(range(1, len(p_in))), name, p_in, signals_out)
    return fn, p_in, signals_out, {"periods": periods, "plant": p_fn.name()}
