"""The closed form's onboard step as a flight controller runs it: `quadcbf profile`'s
onboard entries.

The step (codegen/flight/quadcbf_cbf_step.c: checks, ranking, held point, wall detour, the
generated filter) is replayed over sequences of its input recorded from flights, in order
and through one state, so that held points and detour windows are decided as they were in
flight: a seeded sample of the campaign's families (harness/campaign.py) and the worst
cases (the most obstacles the step takes, QUADCBF_OBSTACLES_MAX, so its ranking runs at
every step; a hold's first step inside a crowd of keep-outs, the held-point search; a
walled clutter, the detour active).

- On an emulated core (harness/embedded.py, step_driver.c): sizes, stack, instructions per
  step exactly, by kind of step (a hold's first step, a detour window's, the rest) and, for
  the slowest of each kind, by function; every output compared with the host build's on
  the same sequence.
- On the host, in C with no Python in the loop (csrc/onboard_timing.c): the step with the
  most obstacles against the generated filter alone on the same inputs, and a closed-form
  flight through the fast offline path against the step path flown from Python.

Targets (TARGETS) are reported beside the measurements, never asserted.

The driver, the leaf marshalling and the host replay (harness/embedded.py) know a step only
as an embedded.OnboardStep: its header, its types' prefix and its init. The MPC's step
joins with its own OnboardStep (quadcbf_mpc_step.h, init quadcbf_mpc_init(s, m, mode)), a
controller shell whose step_input() and param_settings() give its input struct and
parameters (as ClosedFormCBF's do, so record() works unchanged), the counters that mark its
kinds of step, and its sequences (the campaign's flights at 10 Hz).
"""

from __future__ import annotations

import tempfile
from pathlib import Path

import numpy as np

from harness import campaign, embedded, scenario
from harness.controllers import ClosedFormCBF, keep_out_level, rest_keep_out
from harness.generated import GENERATED, library
from harness.scenario import Scenario
from harness.simulate import simulate

# The campaign's families flown as recorded sequences, by dimension
FAMILIES = {2: ("static-2d", "moving-2d", "head-on-2d", "cluttered-2d", "mixed-2d"),
            3: ("static-3d", "cluttered-3d")}
SEED = 0
PER_FAMILY = 2
# Named worst cases of the campaign's own draws (tests/data holds them as files too):
# a hold's first step inside a static keep-out, and the detour through a wall of them
HELD_2D = ("static-2d", 0, 17)  # static-2d-s0-0017
WALLED_2D = ("cluttered-2d", 0, 1)  # cluttered-2d-s0-0001
HELD_3D = ("static-3d", 0, 0)  # held inside its keep-outs (held_inside)
# Counters of quadcbf_cbf_state that mark a step's kind: its decisions beyond the filter
KINDS = {"hold_first_step": "counters.holds_decided", "detour_window": "counters.windows"}
# (what, dim, kind of step or None: every step with the most obstacles but a hold's first,
# target instructions)
TARGETS = (("a step with the most obstacles", 2, None, 20_000),
           ("a step with the most obstacles", 3, None, 40_000),
           ("a hold's first step", 2, "hold_first_step", 200_000),
           ("a hold's first step", 3, "hold_first_step", 200_000))
HOST_TARGETS = {"step_median_s": 1e-6, "flight_s": 50e-3}  # 2D: the step, a 24 s flight
SENTINEL = 1e20  # outputs this large are the filter's "none" (h1 with no barrier: 1e30)
FUNCTIONS_SHOWN = 8  # functions of the slowest call of each kind named in the split
BENCH_PASSES = 5  # replays of the sequence in the host timing loop (per step: the median)
FLIGHT_REPEATS = 5  # fast-path flights timed (the median)


def obstacles_max() -> int:
    """QUADCBF_OBSTACLES_MAX of the flight library."""
    return int(library(GENERATED, "core")[1].QUADCBF_OBSTACLES_MAX)


def crowded(dim: int, seed: int = SEED) -> Scenario:
    """The campaign's clutter family of `dim` (cluttered-2d, cluttered-3d) drawn with
    QUADCBF_OBSTACLES_MAX obstacles: the step ranks them into its slots at every step. Not
    judged fair (a crowd may wall the path in): a flight to profile, not to score."""
    n = obstacles_max()
    rng = np.random.default_rng([seed, 7919, dim])
    name = f"crowded-{dim}d-s{seed}"
    draw = campaign.draw_cluttered_2d if dim == 2 else campaign.draw_cluttered_3d
    return Scenario.model_validate(draw(rng, name, count=n))


def held_inside(sc: Scenario, name: str, controller: str = "cbf-eb",
                within: tuple[float, float] | None = None, after_s: float = 1.0) -> Scenario:
    """`sc` with its reference held from where it lies inside the most static rest
    keep-outs (of `controller`; at a time `within` these, default from 1 s to the
    reference's end), the flight ending `after_s` later: a hold's first step inside them,
    the held-point search."""
    dim = sc.dim
    centres, _, _ = sc.obstacles_at(0.0)
    axes = rest_keep_out(controller, dim, sc.vehicle_radius_m, sc.obstacle_radii)
    times = np.arange(*(within or (1.0, sc.reference_end_s())), 0.05)
    inside = (keep_out_level(sc.reference_at(times)[:, :dim], centres, axes) < 1.0).sum(1)
    t_hold = float(times[np.argmax(inside)])
    ref = sc.reference.model_copy(update={"hold_s": t_hold})
    return sc.model_copy(update={"name": name, "reference": ref,
                                 "duration_s": t_hold + after_s})


def held_in_crowd(dim: int, seed: int = SEED) -> Scenario:
    """crowded(dim) held deep in its overlapping keep-outs: the held-point search's worst
    case."""
    return held_inside(crowded(dim, seed), f"held-crowded-{dim}d-s{seed}")


def flights(dim: int, per_family: int = PER_FAMILY, seed: int = SEED) -> list[tuple[str, Scenario]]:
    """(source, scenario) of every sequence of a `dim`-D closed form: the first
    `per_family` scenarios of each campaign family under `seed`, then the worst cases."""
    out = [(f, campaign.generate(f, seed, i)[0]) for f in FAMILIES[dim]
           for i in range(per_family)]
    worst = [("worst: the most obstacles", crowded(dim, seed)),
             ("worst: a hold's first step in a crowd", held_in_crowd(dim, seed))]
    if dim == 2:
        worst += [("worst: a hold's first step inside a keep-out",
                   campaign.generate(*HELD_2D)[0]),
                  ("worst: the detour active", campaign.generate(*WALLED_2D)[0])]
    else:  # no campaign draw holds inside a keep-out in 3D: one made to
        sc = campaign.generate(*HELD_3D)[0]
        worst.append(("worst: a hold's first step inside a keep-out",
                      held_inside(sc, f"held-{sc.name}")))
    names = {sc.name for _, sc in out}
    return out + [(src, sc) for src, sc in worst if sc.name not in names]


def record(sc: Scenario, controller: str, source: str = "") -> tuple[embedded.Sequence, np.ndarray]:
    """The onboard step's input at every control step of `controller` flying `sc` (the
    step path: the flight the fast path flies, bit for bit), and the plant inputs it
    commanded."""
    res = simulate(sc, controller, record_steps=True)
    return (embedded.Sequence(sc.name, res.info["step_in"], res.info["step_params"],
                              source), res.u)


def _model(key: str):
    """(ffi, lib, pointer to the model constant) of closed-form configuration `key`."""
    ffi, lib, _ = library(GENERATED, "core")
    model = next(m for m in lib.quadcbf_cbf_models if ffi.string(m.name).decode() == key)
    return ffi, lib, model


def compare(target: np.ndarray, host: np.ndarray, leaves: list[embedded.Leaf]) -> dict:
    """How the target's out leaves differ from the host's on one sequence. Reals: the
    largest difference relative to the value or, where it is smaller, to the largest
    magnitude that output takes over the sequence (a value that crosses zero is not
    rounded relative to its own size; the filter's "no barrier" value, 1e30, left out
    of that scale), and the largest absolute one; integers (slots, statuses, counters):
    how many differ at all."""
    real = np.array([lf.kind == embedded.LEAF_REAL for lf in leaves])
    fields = [lf.path for lf in leaves]
    t, h = target[:, real], host[:, real]
    diff = np.abs(t - h)
    mag = np.abs(h)
    scale = np.where(mag < SENTINEL, mag, 0.0).max(axis=0, initial=0.0)
    denom = np.maximum(np.abs(h), scale)
    rel = np.where(diff == 0, 0.0, diff / np.where(denom > 0, denom, 1.0))
    rel[(diff > 0) & (denom == 0)] = np.inf
    worst = np.unravel_index(np.argmax(rel), rel.shape) if rel.size else (0, 0)
    real_fields = [f for f, r in zip(fields, real) if r]
    return {"max_rel_diff": float(rel.max(initial=0.0)),
            "max_rel_diff_field": real_fields[worst[1]] if rel.size and rel.max() > 0 else None,
            "max_abs_diff": float(diff.max(initial=0.0)),
            "integer_mismatches": int((target[:, ~real] != host[:, ~real]).sum()),
            "bit_identical": bool(np.array_equal(t.view(np.int64), h.view(np.int64))
                                  and np.array_equal(target[:, ~real], host[:, ~real]))}


def _spread(calls: np.ndarray) -> dict:
    if not len(calls):
        return {"samples": 0}
    return {"median": float(np.median(calls)), "p99": float(np.percentile(calls, 99)),
            "max": float(calls.max()), "samples": int(len(calls))}


class _Pool:
    """Every measured step of an entry: instructions, kind, obstacles, where it was."""

    def __init__(self):
        self.calls, self.kinds, self.n_obs, self.where, self.split = [], [], [], [], []

    def add(self, seq: str, calls, kinds, n_obs, split) -> None:
        self.calls.append(calls)
        self.kinds.append(kinds)
        self.n_obs.append(n_obs)
        self.where += [(seq, i) for i in range(len(calls))]
        self.split += split

    def arrays(self):
        return (np.concatenate(self.calls), np.concatenate(self.kinds),
                np.concatenate(self.n_obs))


def _kinds(host: np.ndarray, out_leaves: list[embedded.Leaf]) -> np.ndarray:
    """Each step's kind, by the counter it moved (KINDS; "" for none), from the host's
    counters (which the target's equal where they agree)."""
    paths = [lf.path for lf in out_leaves]
    kind = np.full(len(host), "", dtype=object)
    for name, counter in KINDS.items():
        c = host[:, paths.index(counter)]
        kind[np.diff(c, prepend=0.0) > 0] = name
    return kind


def _split(counts: dict[int, int], funcs: list) -> list[dict]:
    total = sum(counts.values())
    top = sorted(counts.items(), key=lambda kv: -kv[1])
    rows = [{"function": funcs[i][2] if i < len(funcs) else "(outside every function)",
             "instructions": c, "share": c / total} for i, c in top[:FUNCTIONS_SHOWN]]
    rest = sum(c for _, c in top[FUNCTIONS_SHOWN:])
    if rest:
        rows.append({"function": f"({len(top) - FUNCTIONS_SHOWN} others)",
                     "instructions": rest, "share": rest / total})
    return rows


def measure(key: str, target: str = "cortex-m7", per_family: int = PER_FAMILY,
            seed: int = SEED, sequences: list[embedded.Sequence] | None = None,
            folder: Path = GENERATED) -> dict:
    """The onboard entry of closed-form configuration `key` ("cbf-eb/2d") on `target`:
    the step's image (sizes, stack, its state's size), every recorded sequence replayed
    (flights(dim, per_family, seed), or `sequences`), instructions per step overall, by
    kind and with the most obstacles, the slowest step of each kind by function, the
    targets, and the outputs against the host build's. A fault or a step that does not
    return is reported as `failed` with the sequence and step."""
    name, dim = key.split("/")[0], int(key.split("/")[1][0])
    tgt = embedded.TARGETS[target]
    ffi, lib, model = _model(key)
    step = embedded.CBF_STEP
    in_leaves, out_leaves = embedded.step_leaves(step, ffi)
    from codegen.onboard import c_name
    entry: dict = {"scope": "onboard", "mode": "onboard", "controller": name, "dim": dim,
                   "step": f"{step.prefix}_step", "model": c_name(key), "board": tgt.machine,
                   "clock_hz": tgt.clock_hz, "period_s": float(model.period_s),
                   "obstacles_max": obstacles_max(), "slots": int(model.slots)}
    pool, seqs, stats = _Pool(), [], None
    with tempfile.TemporaryDirectory() as tmp:
        elf = Path(tmp) / "step.elf"
        embedded.build_onboard_image(step, c_name(key), ffi, tgt, elf, folder)
        entry |= embedded.section_sizes(elf)
        entry["harness_text_B"] = embedded.harness_text(elf.with_suffix(".map"))
        entry["text_B"] -= entry["harness_text_B"]
        funcs = embedded.function_ranges(elf)
        sources = (flights(dim, per_family, seed) if sequences is None
                   else [(s.source, s) for s in sequences])
        for source, item in sources:
            seq, flown_u = (record(item, name, source) if isinstance(item, Scenario)
                            else (item, None))
            host = embedded.host_replay(step, ffi, lib, model, seq, out_leaves)
            try:
                got = embedded._qemu(elf, tgt, embedded.encode(seq, in_leaves),
                                     len(out_leaves), len(seq.inputs), funcs)
            except embedded.ImageFailed as e:
                entry["failed"] = {"reason": str(e), "sequence": seq.name, "step": e.sample}
                return entry
            stats = got["stats"] if stats is None else np.maximum(stats, got["stats"])
            n_obs = embedded.leaf_values([next(lf for lf in in_leaves
                                               if lf.path == "n_obstacles")], seq.inputs)[:, 0]
            kinds = _kinds(host, out_leaves)
            pool.add(seq.name, got["instructions"], kinds, n_obs, got["functions"])
            u = host[:, :len(flown_u[0])] if flown_u is not None else None
            seqs.append({"name": seq.name, "source": seq.source, "steps": len(seq.inputs),
                         "obstacles": int(n_obs.max(initial=0)),
                         "instructions": _spread(got["instructions"]),
                         **{k: int((kinds == k).sum()) for k in KINDS},
                         "by_kind": {k or "other": _spread(got["instructions"][kinds == k])
                                     for k in ("", *KINDS)},
                         "replays_the_flight": (None if u is None else
                                                bool(np.array_equal(u, flown_u))),
                         **compare(got["outputs"], host, out_leaves)})
    entry["stack_B"], entry["qp_workspace_B"] = int(stats[0]), int(stats[1])
    entry["state_B"], entry["in_B"], entry["out_B"] = (int(v) for v in stats[2:5])
    entry["ram_B"] = entry["data_B"] + entry["bss_B"] + entry["stack_B"]
    calls, kinds, n_obs = pool.arrays()
    entry["samples"] = int(len(calls))
    entry |= embedded._instruction_stats(calls, entry["period_s"], tgt.clock_hz)
    entry["instructions"]["samples"] = int(len(calls))
    most = n_obs == entry["obstacles_max"]
    entry["by_kind"] = {k or "other": _spread(calls[kinds == k]) for k in ("", *KINDS)}
    entry["most_obstacles"] = {
        "obstacles": entry["obstacles_max"], **_spread(calls[most]),
        "by_kind": {k or "other": _spread(calls[most & (kinds == k)]) for k in ("", *KINDS)}}
    entry["hold_first_step"] = {"instructions": _spread(calls[kinds == "hold_first_step"])}
    entry["slowest"] = {}
    for k in ("", *KINDS):
        idx = np.flatnonzero(kinds == k)
        if len(idx):
            i = int(idx[np.argmax(calls[idx])])
            entry["slowest"][k or "other"] = {
                "sequence": pool.where[i][0], "step": pool.where[i][1],
                "instructions": int(calls[i]), "obstacles": int(n_obs[i]),
                "functions": _split(pool.split[i], funcs)}
    entry["sequences"] = seqs
    for f in ("max_rel_diff", "max_abs_diff", "integer_mismatches"):
        entry[f] = max(s[f] for s in seqs) if f != "integer_mismatches" else sum(
            s[f] for s in seqs)
    entry["bit_identical"] = all(s["bit_identical"] for s in seqs)
    entry["targets"] = targets(entry)
    entry["overruns"] = [{"sequence": pool.where[i][0], "step": pool.where[i][1],
                          "instructions": int(calls[i])}
                         for i in np.flatnonzero(calls > entry["period_s"] * tgt.clock_hz)]
    return entry


def targets(entry: dict) -> list[dict]:
    """The targets of TARGETS for this entry's dimension, each with what was measured."""
    rows = []
    for what, dim, kind, limit in TARGETS:
        if dim != entry["dim"]:
            continue
        if kind is None:  # every step but a hold's first, then apart: a detour window's
            by, n = entry["most_obstacles"]["by_kind"], entry["obstacles_max"]
            scopes = [(f"every step with {n} obstacles but a hold's first",
                       ("other", "detour_window"))]
            if by["detour_window"].get("samples"):
                scopes += [(f"of which a detour window's ({by['detour_window']['samples']})",
                            ("detour_window",)),
                           (f"of which the others ({by['other'].get('samples', 0)})",
                            ("other",))]
            for scope, kinds in scopes:
                got = max((by[k]["max"] for k in kinds if by[k].get("samples")), default=None)
                rows.append({"what": what, "scope": scope, "target_instructions": limit,
                             "measured_max": got, "met": got is not None and got <= limit})
            continue
        got = entry["hold_first_step"]["instructions"].get("max")
        rows.append({"what": what, "scope": "every hold's first step of every sequence",
                     "target_instructions": limit, "measured_max": got,
                     "met": got is not None and got <= limit})
    return rows


# ----------------------------------------------------------------------------- host bench

def host_bench(key: str, seed: int = SEED, passes: int = BENCH_PASSES,
               flight: str | None = None, repeats: int = FLIGHT_REPEATS) -> dict:
    """Host timings in C of closed-form configuration `key`: the step over the crowded
    flight (crowded(dim, seed): the most obstacles, ranked at every step), each step timed
    alone and then the generated filter alone on the inputs the step gave it (the
    baseline); and the flight `flight` (default: the profile's scenario of `key`) through
    the fast offline path (the C loop of csrc/closed_loop.c, its wall time; the median of
    `repeats`) against the step path flown from Python (SimResult.execution_s)."""
    name, dim = key.split("/")[0], int(key.split("/")[1][0])
    ffi, lib, model = _model(key)
    sc = crowded(dim, seed)
    seq, _ = record(sc, name, "the most obstacles")
    m = len(seq.inputs)
    ins = ffi.from_buffer("quadcbf_cbf_in[]", np.ascontiguousarray(seq.inputs))
    idx = ffi.new("int[]", [i for i, _ in seq.params] or [0])
    val = ffi.new("double[]", [v for _, v in seq.params] or [0.0])
    step_ns, filter_ns = np.zeros((passes, m)), np.zeros((passes, m))
    timer = ffi.new("double*")
    status = lib.quadcbf_time_cbf_steps(
        model, idx, val, len(seq.params), ins, m, passes,
        ffi.cast("double*", ffi.from_buffer(step_ns)),
        ffi.cast("double*", ffi.from_buffer(filter_ns)), timer)
    if status:
        raise RuntimeError(f"{key}: the timed replay stopped at step {status - 1}")
    step_s, filt_s = np.median(step_ns, axis=0) * 1e-9, np.median(filter_ns, axis=0) * 1e-9
    n_obs = embedded.leaf_values([lf for lf in embedded.struct_leaves(ffi, "quadcbf_cbf_in")
                                  if lf.path == "n_obstacles"], seq.inputs)[:, 0]
    out = {"step": {"scenario": sc.name, "steps": m, "obstacles": int(n_obs.max()),
                    "passes": passes, "timer_overhead_s": timer[0] * 1e-9,
                    "step_s": _seconds(step_s), "filter_alone_s": _seconds(filt_s),
                    "ratio_median": float(np.median(step_s) / np.median(filt_s))}}
    from harness.profile import CASES
    flight = flight or next(c[1] for c in CASES if c[0] == key)
    fsc = scenario.load(flight)
    loops = []
    for _ in range(repeats):
        res = simulate(fsc, name)
        loops.append(res.loop_s)
    slow = simulate(fsc, name, fast=False)
    out["flight"] = {"scenario": fsc.name, "duration_s": fsc.duration_s,
                     "periods": len(res.u), "repeats": repeats,
                     "fast_loop_s": float(np.median(loops)), "fast_loop_min_s": float(min(loops)),
                     "fast_simulate_s": float(res.execution_s),
                     "steps_in_loop_s": float(res.decision_s.sum()),
                     "step_path_s": float(slow.execution_s),
                     "ratio": float(slow.execution_s / np.median(loops)),
                     "same_flight": bool(np.array_equal(slow.state, res.state))}
    if dim == 2:
        out["targets"] = [
            {"what": f"the step with {out['step']['obstacles']} obstacles, median",
             "target_s": HOST_TARGETS["step_median_s"],
             "measured_s": out["step"]["step_s"]["median"],
             "met": out["step"]["step_s"]["median"] <= HOST_TARGETS["step_median_s"]},
            {"what": f"a {fsc.duration_s:g} s flight through the fast path",
             "target_s": HOST_TARGETS["flight_s"], "measured_s": out["flight"]["fast_loop_s"],
             "met": out["flight"]["fast_loop_s"] <= HOST_TARGETS["flight_s"]}]
    return out


def _seconds(s: np.ndarray) -> dict:
    return {"median": float(np.median(s)), "p99": float(np.percentile(s, 99)),
            "max": float(s.max()), "mean": float(s.mean())}



# ------------------------------------------------------------------------------- reports

def _us(s: float) -> str:
    return f"{s * 1e6:.2f}"


def host_rows(results: dict) -> list[list[str]]:
    """One row per closed form of the host bench: the step, the filter alone, the flight."""
    rows = []
    for key, e in results.items():
        st, f = e["step"], e["flight"]
        rows.append([key, f"{st['obstacles']}", _us(st["step_s"]["median"]),
                     _us(st["step_s"]["p99"]), _us(st["step_s"]["max"]),
                     _us(st["filter_alone_s"]["median"]), f"{st['ratio_median']:.1f}",
                     f"{f['scenario']} ({f['duration_s']:g} s)", f"{f['fast_loop_s'] * 1e3:.1f}",
                     f"{f['step_path_s']:.2f}", f"{f['ratio']:.0f}"])
    return rows


HOST_HEADER = ["controller", "obstacles", "step median [µs]", "p99", "max",
               "filter alone median [µs]", "× filter", "flight", "fast path [ms]",
               "step path [s]", "× fast"]


def target_rows(results: dict, embedded_entries: dict | None = None) -> list[list[str]]:
    """Every target beside what was measured: the host bench's and the emulator's."""
    rows = []
    for key, e in results.items():
        for t in e.get("targets", []):
            rows.append([f"host: {key}", t["what"], f"≤ {t['target_s'] * 1e6:g} µs"
                         if t["target_s"] < 1e-3 else f"≤ {t['target_s'] * 1e3:g} ms",
                         f"{t['measured_s'] * 1e6:.2f} µs" if t["target_s"] < 1e-3
                         else f"{t['measured_s'] * 1e3:.1f} ms", "met" if t["met"] else "MISSED"])
    for target, entries in (embedded_entries or {}).items():
        if isinstance(entries, str):
            continue
        for key, e in entries.items():
            for t in e.get("targets", []):
                got = t["measured_max"]
                rows.append([f"{target}: {key}", f"{t['what']} ({t['scope']})",
                             f"≤ {t['target_instructions']:,} instructions",
                             "—" if got is None else f"{got:,.0f}",
                             "met" if t["met"] else "MISSED"])
    return rows


def print_host(results: dict) -> None:
    if not results:
        return
    print("\nonboard step on the host, in C (csrc/onboard_timing.c; the flight: the fast "
          "path's C loop against the step path from Python)")
    _print_rows(HOST_HEADER, host_rows(results))


def print_embedded(embedded_entries: dict) -> None:
    for target, entries in embedded_entries.items():
        if isinstance(entries, str) or not embedded_rows(entries):
            continue
        print(f"\nthe closed forms' onboard step on the {target} (instructions per step)")
        _print_rows(EMBEDDED_HEADER, embedded_rows(entries))
        print("the slowest step of each kind, by function")
        _print_rows(["controller", "kind", "where", "instructions", "obstacles", "functions"],
                    slowest_rows(entries))


def print_targets(results: dict, embedded_entries: dict) -> None:
    rows = target_rows(results, embedded_entries)
    if rows:
        print("\ntargets (reported, not asserted)")
        _print_rows(["where", "what", "target", "measured", ""], rows)


def _print_rows(header: list[str], rows: list[list[str]]) -> None:
    widths = [max(len(str(r[i])) for r in [header, *rows]) for i in range(len(header))]
    for r in [header, *rows]:
        print("  ".join(f"{str(v):<{w}}" for v, w in zip(r, widths)))


def _table(header: list[str], rows: list[list[str]]) -> list[str]:
    return ["| " + " | ".join(header) + " |", "|" + "---|" * len(header),
            *("| " + " | ".join(map(str, r)) + " |" for r in rows)]


def embedded_rows(entries: dict) -> list[list[str]]:
    """One row per onboard entry of an emulated target."""
    rows = []
    for key, e in entries.items():
        if e.get("scope") != "onboard":
            continue
        if "failed" in e:
            f = e["failed"]
            rows.append([key, f"**failed**: {f['reason']} ({f['sequence']}, step {f['step']})",
                         *["—"] * 10])
            continue
        i, k, most = e["instructions"], e["by_kind"], e["most_obstacles"]
        kind_max = lambda name: (f"{k[name]['max']:,.0f} ({k[name]['samples']})"  # noqa: E731
                                 if k[name].get("samples") else "—")
        gen = e.get("generated", {}).get("instructions", {}).get("median")
        rows.append([key, e["text_B"], e["data_B"], e["bss_B"], e["stack_B"], e["state_B"],
                     f"{e['samples']:,} in {len(e['sequences'])}",
                     f"{i['median']:,.0f} / {i['p99']:,.0f} / {i['max']:,.0f}",
                     kind_max("other"), kind_max("detour_window"), kind_max("hold_first_step"),
                     f"{most.get('max', 0):,.0f}",
                     f"{e['implied_s']['1ipc']['max'] * 1e3:.3f}",
                     "—" if gen is None else f"{gen:,.0f}",
                     f"{e['max_rel_diff']:.1e}" + ("" if not e["integer_mismatches"] else
                                                    f", {e['integer_mismatches']} integers"
                                                    " differ")])
    return rows


EMBEDDED_HEADER = ["controller", ".text [B]", ".data [B]", ".bss [B]", "stack [B]",
                   "state [B]", "steps in sequences", "instructions median / p99 / max",
                   "max: other steps (n)", "max: a detour window's (n)",
                   "max: a hold's first (n)", "max with the most obstacles",
                   "slowest step at 1 IPC [ms]", "filter alone median", "max rel. diff vs host"]


def slowest_rows(entries: dict) -> list[list[str]]:
    rows = []
    for key, e in entries.items():
        for kind, s in e.get("slowest", {}).items():
            top = "; ".join(f"{f['function']} {f['share']:.0%}" for f in s["functions"][:5])
            rows.append([key, kind.replace("_", " "), f"{s['sequence']} step {s['step']}",
                         f"{s['instructions']:,}", s["obstacles"], top])
    return rows


def sequence_rows(entries: dict) -> list[list[str]]:
    rows = []
    for key, e in entries.items():
        for s in e.get("sequences", []):
            i = s["instructions"]
            k = s["by_kind"]

            def most(name: str) -> str:
                return f"{k[name]['max']:,.0f}" if k[name]["samples"] else "—"
            rows.append([key, s["name"], s["source"], f"{s['steps']:,}", s["obstacles"],
                         f"{i['median']:,.0f} / {i['max']:,.0f}", most("other"),
                         f"{s['detour_window']}: {most('detour_window')}",
                         f"{s['hold_first_step']}: {most('hold_first_step')}",
                         f"{s['max_rel_diff']:.1e}",
                         {True: "yes", False: "**no**", None: "—"}[s["replays_the_flight"]]])
    return rows


def markdown(host: dict, embedded_entries: dict) -> list[str]:
    """The onboard sections of profile.md."""
    lines = []
    if host:
        lines += ["", "## The closed forms' onboard step on the host (harness/onboard.py)", "",
                  "In C with no Python in the loop (csrc/onboard_timing.c): the step replayed "
                  f"over a flight with {obstacles_max()} obstacles (its ranking runs at every "
                  f"step), each step timed alone (the median of {BENCH_PASSES} replays), then "
                  "the generated filter alone on the inputs the step gave it, the baseline. "
                  "The flight: the fast offline path's C loop (csrc/closed_loop.c, step and "
                  f"plant; the median of {FLIGHT_REPEATS} flights) against the same flight on "
                  "the step path, one step and one plant period at a time from Python.", "",
                  *_table(HOST_HEADER, host_rows(host))]
    onboard_entries = {t: {k: e for k, e in es.items() if e.get("scope") == "onboard"}
                       for t, es in embedded_entries.items() if not isinstance(es, str)}
    for target, entries in onboard_entries.items():
        if not entries:
            continue
        lines += ["", f"## The closed forms' onboard step on the {target} "
                  f"(`quadcbf profile --target {target}`)", "",
                  "The whole step (checks, ranking, held point, wall detour, filter) in a "
                  "bare-metal image (harness/target/step_driver.c), replayed over sequences of "
                  "its input recorded from flights, in order through one state: the first "
                  f"{PER_FAMILY} scenarios of each campaign family (seed {SEED}) and the worst "
                  "cases. Instructions per step exactly (QEMU plugin); a step's kind is the "
                  "decision it made beyond the filter (a hold's first step: the held-point "
                  "search; a detour window's: the wall detour, once per MPC period). .text is "
                  "the flight code's (the driver's own is left out), .bss includes the state "
                  "(the caller's in a firmware); the input and output structs are the "
                  "caller's and not counted. Every output leaf is compared with the host "
                  "build's on the same sequence (relative to the value, or where smaller to "
                  "the largest magnitude that output takes over the sequence; integers "
                  "exactly).", "",
                  *_table(EMBEDDED_HEADER, embedded_rows(entries)), "",
                  "The slowest step of each kind, by function (each function's own "
                  "instructions):", "",
                  *_table(["controller", "kind", "where", "instructions", "obstacles",
                           "functions"], slowest_rows(entries)), "",
                  "Every sequence:", "",
                  *_table(["controller", "sequence", "from", "steps", "obstacles",
                           "instructions median / max", "max: other steps",
                           "detour windows: max", "holds decided: max", "max rel. diff",
                           "host replay = flight"], sequence_rows(entries))]
    rows = target_rows(host, embedded_entries)
    if rows:
        lines += ["", "## Targets", "", "Reported beside the measurements, never asserted.", "",
                  *_table(["where", "what", "target", "measured", ""], rows)]
    return lines
