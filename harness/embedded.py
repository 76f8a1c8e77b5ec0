"""The generated controllers on flight-controller cores: `quadcbf profile --target cortex-m7`.

Each generated function is built freestanding (-Os, hard float, Debian's arm-none-eabi-gcc
and newlib) into a bare-metal image for QEMU's mps2 boards: harness/target/ holds the
start-up code, the linker script, the driver that feeds it recorded inputs over
semihosting, and the instruction-counting QEMU plugin. Every image links the flight
library's own C from generated/ as a static archive, as a firmware would: the
hand-written flight C (the QP step, qp_daqp.c, on its static workspace) and DAQP
(generated/daqp/), of which the linker takes what the function calls (the MPCs' QP step
and DAQP; nothing for the closed form). No heap: the linker script refuses an image that
pulls in the C library's allocator or printf.
Per call the plugin counts retired instructions exactly; these cores retire about one to
two per cycle, so the time implied at the core's usual clock is given for both. The outputs
are compared with the host build's on the same inputs.
"""

from __future__ import annotations

import hashlib
import re
import shutil
import subprocess
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from harness.generated import GENERATED, cache_dir, flight_sources, load_manifest

TARGET_SRC = Path(__file__).resolve().parent / "target"
IPC = (1, 2)  # instructions per cycle bracketing these cores on this code
INSTALL = "apt-get install -y gcc-arm-none-eabi libnewlib-arm-none-eabi qemu-system-arm"
TOOLS = ("arm-none-eabi-gcc", "arm-none-eabi-ar", "arm-none-eabi-size", "arm-none-eabi-nm",
         "qemu-system-arm")
COMMON_FLAGS = ("-Os", "-std=c11", "-mthumb", "-mfloat-abi=hard", "-ffunction-sections",
                "-fdata-sections")
# DAQP and the QP step are most of an MPC step's instructions in little of its code: built
# for speed, loops unrolled (fewer instructions for a little more flash) and zeroing loops
# kept inline rather than made calls of newlib's memset (fewer again), the generated code
# (the bulk of the flash) for size. `quadcbf profile --target cortex-m7` writes each
# image's instructions and .text into results/profile.md.
DAQP_FLAGS = ("-O2", "-funroll-loops", "-fno-tree-loop-distribute-patterns")
QEMU_TIMEOUT_S = 1200  # a whole run; exceeded only by a call that never returns
EXIT_CODES = {2: "fault (CPU exception)", 3: "the generated function returned non-zero (a "
              "step driver: its init or a parameter was refused)",
              4: "a QP did not fit the static QP workspace",
              5: "stack overflow", 6: "semihosting I/O error"}  # harness/target/target.h


@dataclass(frozen=True)
class Target:
    name: str
    cpu_flags: tuple[str, ...]
    machine: str  # QEMU board
    clock_hz: float  # of the flight controllers that use the core


TARGETS = {t.name: t for t in (
    # STM32H7 of Pixhawk 6-class flight controllers
    Target("cortex-m7", ("-mcpu=cortex-m7", "-mfpu=fpv5-d16"), "mps2-an500", 480e6),
    # STM32F4 of Pixhawk 1–4; single-precision FPU: every double operation is a library call
    Target("cortex-m4f", ("-mcpu=cortex-m4", "-mfpu=fpv4-sp-d16"), "mps2-an386", 168e6))}


class ImageFailed(RuntimeError):
    """An image faulted, overran or misbehaved on the emulator; `sample` is the input."""

    def __init__(self, message: str, sample: int):
        super().__init__(message)
        self.sample = sample


def missing_tools() -> str | None:
    """None when the cross toolchain and QEMU are installed, else what to install."""
    missing = [t for t in TOOLS if not shutil.which(t)]
    return f"{', '.join(missing)} not installed: {INSTALL}" if missing else None


def _run(cmd, **kw) -> subprocess.CompletedProcess:
    return subprocess.run([str(c) for c in cmd], check=True, capture_output=True, text=True,
                          **kw)


def _digest(*parts) -> str:
    h = hashlib.sha256()
    for p in parts:
        h.update(p.read_bytes() if isinstance(p, Path) else str(p).encode())
    return h.hexdigest()[:20]


def _cached_object(source: Path, flags: tuple[str, ...], includes: tuple[Path, ...]) -> Path:
    """arm-none-eabi-gcc -c, cached by content: a generated MPC takes about a minute. The
    key covers the headers of the include folders, of the source's own folder and of the
    folders below it (generated/daqp/ for qp_daqp.c's "daqp/…")."""
    folders = {*includes, source.parent, *(d for d in source.parent.iterdir() if d.is_dir())}
    headers = sorted({p for d in folders for p in d.glob("*.h")})
    obj = cache_dir() / "target" / f"{source.stem}-{_digest(source, *headers, *flags)}.o"
    if not obj.exists():
        obj.parent.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryDirectory(dir=obj.parent) as tmp:
            _run(["arm-none-eabi-gcc", *flags, *(f"-I{d}" for d in includes), "-c", source,
                  "-o", Path(tmp) / "o.o"])
            (Path(tmp) / "o.o").rename(obj)  # atomic against a concurrent build
    return obj


def plugin() -> Path:
    """The instruction-counting QEMU plugin (harness/target/icount.c), built on first use."""
    src = TARGET_SRC / "icount.c"
    lib = cache_dir() / "target" / f"icount-{_digest(src)}.so"
    if not lib.exists():
        lib.parent.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryDirectory(dir=lib.parent) as tmp:
            _run(["cc", "-O2", "-shared", "-fPIC", src, "-o", Path(tmp) / "p.so"])
            (Path(tmp) / "p.so").rename(lib)
    return lib


def link_image(target: Target, objects: list[Path], elf: Path, wrap_qp: bool = False,
               archives: list[Path] = (), map_file: Path | None = None) -> None:
    """Link objects, then `archives` (only the members they need), with the start-up code
    into a bare-metal image (with `wrap_qp`, DAQP's references to malloc and free onto
    generated/qp_daqp.c's stubs); fails, naming the cause, if the C library's heap or
    printf is pulled in. With `map_file`, the linker's map is written there."""
    flags = (*COMMON_FLAGS, *target.cpu_flags)
    start = _cached_object(TARGET_SRC / "startup.c", flags, (TARGET_SRC,))
    wrap = [f"-Wl,--wrap={s}" for s in ("malloc", "free")] if wrap_qp else []
    _run(["arm-none-eabi-gcc", *flags, "-nostartfiles", f"-T{TARGET_SRC / 'mps2.ld'}",
          "-Wl,--gc-sections", *wrap, *([f"-Wl,-Map={map_file}"] if map_file else []), start,
          *objects, "-Wl,--start-group", *archives, "-Wl,--end-group", "-lm", "-lc",
          "-lgcc", "-o", elf])


def flight_archive(target: Target, folder: Path, out: Path,
                   qp_for: str | None = None) -> Path:
    """The flight library's own C (manifest.json: flight_library.sources "flight" and
    "daqp") for `target` as a static archive at `out`, each object cached by content. Built
    for speed (DAQP_FLAGS) and heap-free (QUADCBF_QP_NO_HEAP). With `qp_for`, the static QP
    workspace is sized for that function's QP alone (its QUADCBF_<NAME>_QP_* of
    quadcbf_config.h), as a firmware with that one MPC would size it; otherwise for the
    largest of the library's."""
    manifest = load_manifest(folder)
    flags = (*COMMON_FLAGS, *target.cpu_flags, *DAQP_FLAGS, "-DQUADCBF_QP_NO_HEAP")
    if qp_for is not None:
        flags += tuple(f"-DQUADCBF_QP_{k}={qp_for.upper()}_QP_{k}" for k in ("N", "M", "ROWS"))
    objects = [_cached_object(folder / f, flags, (folder,)) for f in flight_sources(manifest)]
    out.unlink(missing_ok=True)
    _run(["arm-none-eabi-ar", "rcs", out, *objects])
    return out


def build_image(function: str, target: Target, elf: Path, folder: Path = GENERATED) -> None:
    """The image running generated `function` under harness/target/driver.c, linked with
    the flight library's own C (flight_archive; an MPC's QP workspace sized for its QP)."""
    meta = load_manifest(folder)["functions"][function]
    flags = (*COMMON_FLAGS, *target.cpu_flags)
    sizes = {d: [len(s["fields"]) for s in meta[f"{d}puts"]] for d in ("in", "out")}
    driver_flags = (*flags, f"-DQUADCBF_FN={function}", f"-include{folder / meta['header']}",
                    *(f"-DQUADCBF_{d.upper()}_SIZES={{{','.join(map(str, s))}}}"
                      for d, s in sizes.items()),
                    *(f"-DQUADCBF_N_{d.upper()}={sum(s)}" for d, s in sizes.items()))
    objects = [_cached_object(TARGET_SRC / "driver.c", driver_flags, (TARGET_SRC, folder)),
               _cached_object(folder / meta["source"], flags, (TARGET_SRC, folder))]
    links = meta["baked"].get("links", [])
    if links and links != ["daqp"]:
        raise ValueError(f"{function} links {', '.join(links)}: no bare-metal build of it")
    archive = flight_archive(target, folder, elf.with_name(f"{elf.stem}-flight.a"),
                             qp_for=function if "qp" in meta["baked"] else None)
    link_image(target, objects, elf, wrap_qp=bool(links), archives=[archive])


def _qp_objects(function: str, flags: tuple[str, ...], folder: Path) -> list[Path]:
    """The QP step (generated/qp_daqp.c, its workspace sized for `function`'s QP by its
    quadcbf_config.h sizes) and DAQP (generated/daqp), for an image, heap-free."""
    sized = tuple(f"-DQUADCBF_QP_{k}={function.upper()}_QP_{k}" for k in ("N", "M", "ROWS"))
    daqp = [f for f in flight_sources(load_manifest(folder)) if f.startswith("daqp/")]
    return ([_cached_object(folder / "qp_daqp.c",
                            (*flags, *DAQP_FLAGS, *sized, "-DQUADCBF_QP_NO_HEAP"), (folder,))]
            + [_cached_object(folder / f, (*flags, *DAQP_FLAGS), (folder,)) for f in daqp])


# The MPC step image's record of one step (harness/target/mpc_step_driver.c), then the
# NLP's reference (3 doubles a horizon step)
STEP_RECORD = ("u0", "u1", "status", "solver_status", "iterations", "fallback", "cost",
               "slack", "limit_slack", "restart", "detour_moved")
# The onboard C an MPC step image compiles besides the generated solver (codegen/flight)
STEP_SOURCES = ("quadcbf_mpc_step.c", "quadcbf_detour.c", "quadcbf_obstacles.c",
                "quadcbf_controllers.c")


def step_sizes(function: str, folder: Path = GENERATED) -> dict[str, int]:
    """The -D an image of `function`'s onboard step alone is built with (the
    QUADCBF_MPC_*_MAX of quadcbf_controllers.h): its own generated header's *_SZ_* and its
    own signal sizes, not the largest of all."""
    from codegen.onboard import work_macros
    meta = load_manifest(folder)["functions"][function]
    work = work_macros(folder, meta)
    size = {s["name"]: len(s["fields"]) for s in meta["inputs"]}
    return {f"QUADCBF_MPC_{k}": v for k, v in (
        ("SZ_ARG_MAX", work["ARG"]), ("SZ_RES_MAX", work["RES"]),
        ("SZ_IW_MAX", max(1, work["IW"])), ("SZ_W_MAX", max(1, work["W"])),
        ("NACT_MAX", size["active_prev"]), ("NW_MAX", size["w_prev"]))}


def build_step_image(model: str, function: str, rti: bool, target: Target, elf: Path,
                     folder: Path = GENERATED, sizes: dict[str, int] | None = None) -> None:
    """The image running the MPCs' onboard step (quadcbf_mpc_step.c, the wall detour, the
    obstacle ranking, the model constants) over generated `function`, the QP step and
    DAQP, under harness/target/mpc_step_driver.c: model constant `model` (e.g.
    quadcbf_mpc_cbf2d), in RTI or SQP mode. `sizes`: the sizes to build with, by macro
    (default step_sizes(function): the state and scratch sized for this solver alone; e.g.
    QUADCBF_OBSTACLES_MAX too, for a vehicle that tracks fewer obstacles)."""
    flags = (*COMMON_FLAGS, *target.cpu_flags, *(
        f"-D{k}={v}" for k, v in (sizes or step_sizes(function, folder)).items()))
    meta = load_manifest(folder)["functions"][function]
    include = (TARGET_SRC, folder)
    objects = [_cached_object(TARGET_SRC / "mpc_step_driver.c",
                              (*flags, f"-DQUADCBF_MODEL={model}", f"-DQUADCBF_MODE={int(rti)}"),
                              include),
               *(_cached_object(folder / s, flags, include) for s in STEP_SOURCES),
               _cached_object(folder / meta["source"], flags, include),
               *_qp_objects(function, flags, folder)]
    link_image(target, objects, elf, wrap_qp=True)


def record_steps(scenario_name: str, controller: str, solver: str = "rti",
                 prediction: str = "euler") -> tuple[bytes, np.ndarray, dict]:
    """One closed-loop flight of an MPC on the host, step by step as the offline simulator
    flies it: every step's input (quadcbf_mpc_in records, in order), the host step's
    record of each (STEP_RECORD, the NLP's reference) and the controller's counters."""
    from harness import scenario
    from harness.controllers import with_vehicle_radius
    from harness.simulate import Airframe, seconds
    sc = scenario.load(scenario_name)
    air = Airframe(controller, sc.dim, with_vehicle_radius(controller, sc.vehicle_radius_m,
                                                           None), solver, prediction)
    ctrl, ffi = air.ctrl, air.ctrl.ffi
    x = sc.initial_state(air.state_fields)
    inputs, records = [], []
    for i in range(round(sc.duration_s / ctrl.period_s)):
        t = seconds(i * air.per_control * air.physics_period_us)
        air.decide(t, x, sc.reference_at, *sc.obstacles_at(t), sc.obstacle_radii)
        inputs.append(bytes(ffi.buffer(ctrl._in)))
        o = ctrl._out
        records.append([o.u[0], o.u[1], o.status, o.solver_status, o.iterations, o.fallback,
                        o.cost, o.slack, o.limit_slack, o.restart, o.detour_moved,
                        *ctrl.nlp_ref.ravel()])
        x = air.fly_control_period(x)[-1]
    return b"".join(inputs), np.array(records), ctrl.counters


def measure_step(controller: str, solver: str, scenario_name: str, target: str = "cortex-m7",
                 folder: Path = GENERATED, sizes: dict[str, int] | None = None) -> dict:
    """The MPCs' whole onboard step on `target`: its image's sizes (.text, .data, .bss:
    the step's state, its scratch and the QP step's workspace; the stack's high-water mark
    over the flight), instructions per step over one host flight of `scenario_name`
    replayed step by step, and the largest difference from the host step's records."""
    from codegen.onboard import c_name
    tgt = TARGETS[target]
    cfg = load_manifest(folder)["controllers"][f"{controller}/2d"]
    function, model = cfg["function"], c_name(f"{controller}/2d")
    inputs, host, counters = record_steps(scenario_name, controller, solver)
    with tempfile.TemporaryDirectory() as tmp:
        elf = Path(tmp) / "step.elf"
        build_step_image(model, function, solver == "rti", tgt, elf, folder, sizes)
        entry: dict = {"model": model, "function": function, "board": tgt.machine,
                       "clock_hz": tgt.clock_hz, **section_sizes(elf),
                       "samples": len(host), "counters": counters}
        arr = np.frombuffer(inputs, dtype=np.uint8).reshape(len(host), -1)
        try:
            got = run_image(elf, tgt, arr, host.shape[1], raw=True)
        except ImageFailed as e:
            entry["failed"] = {"reason": str(e), "sample": e.sample}
            return entry
    entry["stack_B"], entry["qp_workspace_B"] = got["stack_B"], got["qp_workspace_B"]
    entry["ram_B"] = entry["data_B"] + entry["bss_B"] + entry["stack_B"]
    entry |= _instruction_stats(got["instructions"], cfg["control_period_s"], tgt.clock_hz)
    diff = np.abs(got["outputs"] - host)
    entry["max_abs_diff"] = float(np.nanmax(diff)) if diff.size else 0.0
    entry["bit_identical"] = bool(np.array_equal(got["outputs"].view(np.int64),
                                                 host.view(np.int64)))
    return entry


def section_sizes(elf: Path) -> dict[str, int]:
    """.text (code and constants), .data and .bss of an image [B]; the driver's sample
    buffers and the stack region are sections of their own and not counted."""
    sections = {}
    for line in _run(["arm-none-eabi-size", "-A", elf]).stdout.splitlines()[2:]:
        parts = line.split()
        if len(parts) == 3 and parts[1].isdigit():
            sections[parts[0]] = int(parts[1])
    return {"text_B": sections[".text"] + sections.get(".ARM.exidx", 0),
            "data_B": sections.get(".data", 0), "bss_B": sections.get(".bss", 0)}


def function_ranges(elf: Path) -> list[tuple[int, int, str]]:
    """The image's functions: (start, end, name), by address, not overlapping."""
    rows = []
    for ln in _run(["arm-none-eabi-nm", "-S", "--defined-only", elf]).stdout.splitlines():
        parts = ln.split()
        if len(parts) == 4 and parts[2] in "tTwW" and int(parts[1], 16):
            start = int(parts[0], 16) & ~1  # Thumb: bit 0 set
            rows.append((start, start + int(parts[1], 16), parts[3]))
    rows.sort()
    return [r for i, r in enumerate(rows) if i == 0 or r[0] >= rows[i - 1][1]]


def _qemu(elf: Path, target: Target, records: bytes, n_out: int, calls: int,
          funcs: list | None = None) -> dict:
    """Run an image (driver.c or step_driver.c) on in.bin = `records`, expecting `calls`
    measured calls of n_out output doubles each: outputs, instructions per call, with
    `funcs` (function_ranges) each call's instructions by function ({index: count}; index
    len(funcs): outside them), and stats.bin's values. Raises ImageFailed."""
    nm = _run(["arm-none-eabi-nm", elf]).stdout.split()
    mark = int(nm[nm.index("quadcbf_mark") - 2], 16)
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        (tmp / "in.bin").write_bytes(records)
        opts = f"{plugin()},mark={mark:#x}"
        if funcs is not None:
            (tmp / "funcs.txt").write_text("".join(f"{a:x} {b:x}\n" for a, b, _ in funcs))
            opts += f",funcs={tmp / 'funcs.txt'}"
        cmd = ["qemu-system-arm", "-M", target.machine, "-nographic", "-semihosting-config",
               "enable=on,target=native", "-plugin", opts,
               "-d", "plugin", "-D", tmp / "icount.log", "-kernel", elf]
        try:
            run = subprocess.run([str(c) for c in cmd], cwd=tmp, capture_output=True,
                                 text=True, timeout=QEMU_TIMEOUT_S)
            code = run.returncode
        except subprocess.TimeoutExpired:
            code = None
        log = tmp / "icount.log"  # absent if QEMU did not start: its stderr says why
        lines = (log.read_text() if log.exists() else "").splitlines()
        marks = np.array([int(ln.split()[1]) for ln in lines if ln.startswith("mark ")],
                         dtype=np.int64)
        out = np.fromfile(tmp / "out.bin").reshape(-1, n_out) if (tmp / "out.bin").exists() \
            else np.zeros((0, n_out))
        done = len(out)
        if code is None:
            raise ImageFailed(f"overrun: call {len(marks) // 2} did not return within "
                              f"{QEMU_TIMEOUT_S} s of emulation", len(marks) // 2)
        if code != 0 or done != calls:
            why = EXIT_CODES.get(code, f"exit status {code}: {run.stderr.strip()[-300:]}")
            raise ImageFailed(f"{why} on call {done}", done)
        stats = np.fromfile(tmp / "stats.bin", dtype="<u4")
    split = None
    if funcs is not None:
        split = [dict((int(i), int(c)) for i, c in (t.split(":") for t in ln.split()[1:]))
                 for ln in lines if ln.startswith("funcs")]
    return {"outputs": out, "instructions": marks[1::2] - marks[0::2], "stats": stats,
            "functions": split}


def run_image(elf: Path, target: Target, inputs: np.ndarray, n_out: int,
              raw: bool = False) -> dict:
    """Run the image on `inputs` (one row of argument doubles per call; with `raw`, one
    row of bytes: a record as the image reads it): outputs, instructions per call, the
    stack's high-water mark and the QP workspace's size. Raises ImageFailed."""
    got = _qemu(elf, target, np.ascontiguousarray(inputs, dtype=np.uint8 if raw else "<f8")
                .tobytes(), n_out, len(inputs))
    stack_b, qp_b = got["stats"][:2]
    return {"outputs": got["outputs"], "instructions": got["instructions"],
            "stack_B": int(stack_b), "qp_workspace_B": int(qp_b)}


def _instruction_stats(calls: np.ndarray, period_s: float, clock_hz: float) -> dict:
    st = {q: float(v) for q, v in (("median", np.median(calls)), ("p99",
                                                                   np.percentile(calls, 99)),
                                   ("max", calls.max()))}
    implied = {f"{ipc}ipc": {q: v / (ipc * clock_hz) for q, v in st.items()} for ipc in IPC}
    for t in implied.values():
        t["margin_s"] = period_s - t["max"]  # of the slowest call, against the period
    return {"instructions": st, "implied_s": implied}


def _overruns(calls: np.ndarray, period_s: float, clock_hz: float, rows, names) -> list:
    """The calls that would overrun the control period at 1 instruction per cycle, with
    their inputs."""
    return [{"sample": int(s), "instructions": int(calls[s]),
             "input": {k: np.asarray(rows[k][s]).tolist() for k in names}}
            for s in np.flatnonzero(calls > period_s * clock_hz)]


def measure(function: str, target: str, rows: dict[str, np.ndarray], period_s: float,
            host_fn, folder: Path = GENERATED) -> dict:
    """Build `function` for `target`, run it over the recorded `rows` (the host profile's
    inputs), and report sizes, stack, instructions per call, implied times against the
    control period and the largest difference from the host build `host_fn`'s outputs.
    A fault, or a call that does not return, is reported as `failed` with its input and no
    time; a call that would overrun the period at 1 instruction per cycle is listed in
    `overruns` with its input."""
    tgt = TARGETS[target]
    names = list(host_fn.inputs)
    inputs = np.hstack([np.asarray(rows[k], dtype=float).reshape(len(rows[k]), -1)
                        for k in names])
    host = np.array([np.concatenate(list(host_fn.evaluate(
        **{k: rows[k][s] for k in names}).values())) for s in range(len(inputs))])
    with tempfile.TemporaryDirectory() as tmp:
        elf = Path(tmp) / "image.elf"
        build_image(function, tgt, elf, folder)
        entry: dict = {"scope": "function", "function": function, "board": tgt.machine,
                       "clock_hz": tgt.clock_hz,
                       **section_sizes(elf),
                       "samples": len(inputs)}
        try:
            got = run_image(elf, tgt, inputs, host.shape[1])
        except ImageFailed as e:
            entry["failed"] = {"reason": str(e), "sample": e.sample,
                               "input": {k: np.asarray(rows[k][e.sample]).tolist()
                                         for k in names}}
            return entry
    entry["stack_B"], entry["qp_workspace_B"] = got["stack_B"], got["qp_workspace_B"]
    entry["ram_B"] = entry["data_B"] + entry["bss_B"] + entry["stack_B"]
    entry |= _instruction_stats(got["instructions"], period_s, tgt.clock_hz)
    entry["overruns"] = _overruns(got["instructions"], period_s, tgt.clock_hz, rows, names)
    diff = np.abs(got["outputs"] - host)
    entry["max_abs_diff"] = float(np.nanmax(diff)) if diff.size else 0.0
    entry["bit_identical"] = bool(np.array_equal(got["outputs"].view(np.int64),
                                                 host.view(np.int64)))
    return entry


def print_table(embedded: dict) -> None:
    for target, entries in embedded.items():
        if isinstance(entries, str):
            print(f"\n{target}: not measured: {entries}")
            continue
        print(f"\n{target} (QEMU, instructions per call; µs at "
              f"{TARGETS[target].clock_hz / 1e6:.0f} MHz, 2–1 IPC)")
        print(f"{'controller':<14}{'.text':>9}{'.data':>7}{'.bss':>8}{'stack':>7}"
              f"{'median':>11}{'p99':>11}{'max':>11}{'max µs':>15}  max |Δ| vs host")
        for key, e in entries.items():
            if e.get("scope") == "onboard":  # its generated filter here; the step: onboard.py
                key, e = f"{key} filter", e["generated"]
            sizes = f"{key:<14}{e['text_B']:>9}{e['data_B']:>7}{e['bss_B']:>8}"
            if "failed" in e:
                print(f"{sizes}  FAILED: {e['failed']['reason']}")
                continue
            i, t = e["instructions"], e["implied_s"]
            print(f"{sizes}{e['stack_B']:>7}" + "".join(f"{i[q]:>11.0f}" for q in
                                                        ("median", "p99", "max"))
                  + f"{t['2ipc']['max'] * 1e6:>7.0f}–{t['1ipc']['max'] * 1e6:<7.0f}"
                  + f"  {e['max_abs_diff']:.1e}")


# ---------------------------------------------------------------------- onboard steps
#
# An onboard step (quadcbf_cbf_step, and the MPCs' once theirs is in C) is run over
# recorded sequences of its input struct by harness/target/step_driver.c, through one
# state as in flight. The structs cross between host and target as "leaves": every scalar
# field in the order cffi gives them, each written to the target's own offset, size and
# signedness (an enum is a byte there: arm-none-eabi's short enums), so no layout is
# assumed alike.

LEAF_REAL, LEAF_SIGNED, LEAF_UNSIGNED = 0, 1, 2  # harness/target/target.h
STEP_RECORD, INIT_RECORD, PARAM_RECORD = 0, 1, 2  # harness/target/step_driver.c
MERGE_GAP = 2  # unchanged leaves a step record sends rather than start a new run


@dataclass(frozen=True)
class Leaf:
    path: str  # C member designator, e.g. "obstacles[3].radius_m"
    offset: int  # on the host [B]
    size: int  # on the host [B]
    kind: int  # LEAF_REAL, LEAF_SIGNED, LEAF_UNSIGNED


def struct_leaves(ffi, ctype, prefix: str = "") -> list[Leaf]:
    """Every scalar of a struct type (a cffi type or its name) in declaration order,
    arrays element by element. Doubles, integers and enums only (an enum with a negative
    value is signed)."""
    leaves: list[Leaf] = []

    def walk(t, path: str, off: int) -> None:
        if t.kind == "struct":
            for name, f in t.fields:
                walk(f.type, f"{path}.{name}" if path else name, off + f.offset)
        elif t.kind == "array":
            size = ffi.sizeof(t.item)
            for i in range(t.length):
                walk(t.item, f"{path}[{i}]", off + i * size)
        elif t.kind == "primitive" and t.cname == "double":
            leaves.append(Leaf(path, off, 8, LEAF_REAL))
        elif t.kind == "primitive" and t.cname not in ("float", "long double", "char"):
            signed = int(ffi.cast(t, -1)) < 0
            leaves.append(Leaf(path, off, ffi.sizeof(t), LEAF_SIGNED if signed else
                               LEAF_UNSIGNED))
        elif t.kind == "enum":
            signed = min(t.elements, default=0) < 0
            leaves.append(Leaf(path, off, ffi.sizeof(t), LEAF_SIGNED if signed else
                               LEAF_UNSIGNED))
        else:
            raise ValueError(f"{path}: a {t.kind} {t.cname} is not a recordable leaf")

    walk(ffi.typeof(ctype) if isinstance(ctype, str) else ctype, prefix, 0)
    return leaves


def leaf_values(leaves: list[Leaf], raw: np.ndarray) -> np.ndarray:
    """The leaves of each of m host structs (raw: (m, sizeof) bytes) as doubles, (m, L)."""
    raw = np.ascontiguousarray(raw, dtype=np.uint8)
    out = np.empty((len(raw), len(leaves)))
    types = {(LEAF_REAL, 8): "<f8", (LEAF_SIGNED, 4): "<i4", (LEAF_UNSIGNED, 4): "<u4",
             (LEAF_SIGNED, 2): "<i2", (LEAF_UNSIGNED, 2): "<u2", (LEAF_SIGNED, 1): "i1",
             (LEAF_UNSIGNED, 1): "u1", (LEAF_SIGNED, 8): "<i8", (LEAF_UNSIGNED, 8): "<u8"}
    for j, lf in enumerate(leaves):
        dt = np.dtype(types[lf.kind, lf.size])
        out[:, j] = np.ndarray((len(raw),), dt, raw, lf.offset, (raw.shape[1],))
    return out


@dataclass(frozen=True)
class OnboardStep:
    """What the step driver needs of one kind of onboard step: its header, its types and
    functions' prefix (<prefix>_state, _in, _out, _step, _set_param, and the state's
    `counters`), and how a state is made at a model, in C (`init_c`, a statement on
    `s` and `m` returning 0 on success) and on the host (`init_host(lib, s, m)`)."""

    prefix: str
    header: str
    init_c: str
    init_host: object  # Callable[[lib, state, model], int]

    def types(self) -> tuple[str, str, str]:
        return tuple(f"{self.prefix}_{k}" for k in ("state", "in", "out"))


CBF_STEP = OnboardStep("quadcbf_cbf", "quadcbf_cbf_step.h",
                       "quadcbf_cbf_init(s, m); return 0;",
                       lambda lib, s, m: lib.quadcbf_cbf_init(s, m) or 0)


def step_leaves(step: OnboardStep, ffi) -> tuple[list[Leaf], list[Leaf]]:
    """The input leaves, and the leaves written per step: the output's, then the state's
    counters (prefixed "counters.")."""
    state, in_t, out_t = step.types()
    counters = dict(ffi.typeof(state).fields)["counters"].type
    return struct_leaves(ffi, in_t), struct_leaves(ffi, out_t) + struct_leaves(
        ffi, counters, "counters")


def step_glue(step: OnboardStep, model: str, ffi) -> str:
    """The glue header step_driver.c is built with: the step's model constant `model`
    (its C name) and the leaf tables."""
    state, in_t, out_t = step.types()
    ins, outs = step_leaves(step, ffi)

    def table(leaves: list[Leaf], typ: str, base: int) -> str:
        return ",\n".join(f"  {{offsetof({typ}, {lf.path}), sizeof((({typ}*)0)->{lf.path}), "
                           f"{lf.kind}, {base}}}" for lf in leaves)
    n_out = sum(not lf.path.startswith("counters.") for lf in outs)
    return (f"/* Written by harness/embedded.py: {model} under step_driver.c. */\n"
            f"#include <stddef.h>\n#include \"target.h\"\n#include \"{step.header}\"\n"
            f"typedef {state} step_state;\ntypedef {in_t} step_in;\ntypedef {out_t} step_out;\n"
            f"static int step_init(step_state* s) {{\n  const __typeof__({model})* m = "
            f"&{model};\n  {step.init_c}\n}}\n"
            f"static int step_set_param(step_state* s, int i, double v) {{\n  return "
            f"(int){step.prefix}_set_param(s, i, v);\n}}\n"
            f"static int step_call(const step_in* in, step_out* out, step_state* s) {{\n"
            f"  return (int){step.prefix}_step(in, out, s);\n}}\n"
            f"#define IN_LEAVES {len(ins)}\n#define OUT_LEAVES {len(outs)}\n"
            f"static const leaf in_leaves[IN_LEAVES] = {{\n{table(ins, 'step_in', 0)}}};\n"
            f"static const leaf out_leaves[OUT_LEAVES] = {{\n"
            f"{table(outs[:n_out], 'step_out', 0)},\n"
            f"{table(outs[n_out:], 'step_state', 1)}}};\n")


@dataclass
class Sequence:
    """A recorded sequence of one onboard step's inputs, replayed from a fresh state:
    `inputs` (m, sizeof <prefix>_in) host bytes, in order, and the parameters set after
    init, (index, value) pairs."""

    name: str
    inputs: np.ndarray
    params: list[tuple[int, float]]
    source: str = ""  # where it was recorded: a campaign family, a worst case


def encode(sequence: Sequence, in_leaves: list[Leaf]) -> bytes:
    """The step driver's records of one sequence: init, the parameters, then each step as
    the runs of leaves that changed (all-zeros before the first: the driver's input
    struct starts zeroed, and each sequence starts from the last)."""
    values = leaf_values(in_leaves, sequence.inputs)
    bits = values.view(np.int64)
    parts = [np.array([INIT_RECORD, 0.0])]
    if sequence.params:
        parts.append(np.array([PARAM_RECORD, 2 * len(sequence.params),
                               *np.ravel(sequence.params)], dtype=float))
    changed = bits != np.vstack([np.zeros((1, bits.shape[1]), np.int64), bits[:-1]])
    changed[0] = True  # the first step sends every leaf (the previous sequence's are there)
    for row, mask in zip(values, changed):
        idx = np.flatnonzero(mask)
        if not len(idx):
            parts.append(np.array([STEP_RECORD, 0.0]))
            continue
        starts = np.concatenate([[0], np.flatnonzero(np.diff(idx) > MERGE_GAP + 1) + 1])
        ends = np.concatenate([starts[1:], [len(idx)]])
        runs = [np.concatenate([[idx[a], idx[b - 1] - idx[a] + 1],
                                row[idx[a]:idx[b - 1] + 1]]) for a, b in zip(starts, ends)]
        body = np.concatenate(runs)
        parts.append(np.concatenate([[STEP_RECORD, len(body)], body]))
    return np.concatenate(parts).astype("<f8").tobytes()


def host_replay(step: OnboardStep, ffi, lib, model, sequence: Sequence,
                out_leaves: list[Leaf]) -> np.ndarray:
    """The host build's out leaves (outputs, then counters) of every step of a sequence,
    replayed in order through one state from `model` (a pointer to its constant)."""
    state_t, in_t, out_t = step.types()
    s = ffi.new(f"{state_t}*")
    if step.init_host(lib, s, model):
        raise RuntimeError(f"{sequence.name}: the host's {state_t} did not init")
    set_param, call = getattr(lib, f"{step.prefix}_set_param"), getattr(lib, f"{step.prefix}_step")
    for i, v in sequence.params:
        if set_param(s, int(i), float(v)):
            raise RuntimeError(f"{sequence.name}: parameter {i} = {v} refused")
    m = len(sequence.inputs)
    ins = ffi.from_buffer(f"{in_t}[]", np.ascontiguousarray(sequence.inputs))
    outs = ffi.new(f"{out_t}[]", m)
    counters = ffi.addressof(s, "counters")
    size = ffi.sizeof(counters[0])
    kept = np.empty((m, size), np.uint8)
    buf = ffi.buffer(counters)
    for i in range(m):
        call(ins + i, outs + i, s)
        kept[i] = np.frombuffer(buf, np.uint8)
    n_out = sum(not lf.path.startswith("counters.") for lf in out_leaves)
    raw = np.frombuffer(ffi.buffer(outs), np.uint8).reshape(m, -1)
    shifted = [Leaf(lf.path, lf.offset, lf.size, lf.kind) for lf in out_leaves[n_out:]]
    return np.hstack([leaf_values(out_leaves[:n_out], raw), leaf_values(shifted, kept)])


def build_onboard_image(step: OnboardStep, model: str, ffi, target: Target, elf: Path,
                     folder: Path = GENERATED) -> None:
    """The image running `step` at `model` under harness/target/step_driver.c, linked with
    the flight library (generated/: every generated function and its flight C, as an
    archive of which the linker takes what the step calls), and a link map beside it."""
    manifest = load_manifest(folder)
    flags = (*COMMON_FLAGS, *target.cpu_flags)
    glue = cache_dir() / "target" / f"glue-{_digest(step_glue(step, model, ffi))}.h"
    if not glue.exists():
        glue.parent.mkdir(parents=True, exist_ok=True)
        glue.write_text(step_glue(step, model, ffi))
    driver = _cached_object(TARGET_SRC / "step_driver.c", (*flags, f"-include{glue}"),
                            (TARGET_SRC, folder))
    # the generated functions the model constants call: those whose headers their source
    # includes (quadcbf_controllers.c)
    models = manifest["flight_library"]["sources"]["models"]
    included = {h for f in models for h in re.findall(r'#include "([^"]+)"',
                                                      (folder / f).read_text())}
    generated = [_cached_object(folder / m["source"], flags, (folder,))
                 for m in manifest["functions"].values() if m["header"] in included]
    archive = flight_archive(target, folder, elf.with_name(f"{elf.stem}-flight.a"))
    gen = elf.with_name(f"{elf.stem}-generated.a")
    gen.unlink(missing_ok=True)
    _run(["arm-none-eabi-ar", "rcs", gen, *generated])
    link_image(target, [driver], elf, wrap_qp=True, archives=[archive, gen],
               map_file=elf.with_suffix(".map"))


def harness_text(map_file: Path) -> int:
    """Bytes of .text (code and constants) that the harness's own objects (the driver and
    the start-up code of harness/target/) put in an image, from its link map: not the
    flight code's."""
    total, name = 0, None
    for ln in map_file.read_text().splitlines():
        m = re.match(r"^ (\.(?:text|rodata)\S*)(?:\s+0x([0-9a-f]+)\s+0x([0-9a-f]+)\s+(\S+))?$", ln)
        if m and m[2] is None:
            name = m[1]  # a long section name: its address, size and file follow
            continue
        m2 = m or (re.match(r"^\s+0x([0-9a-f]+)\s+0x([0-9a-f]+)\s+(\S+)$", ln) if name else None)
        if m2 is not None:
            size, obj = (int(m2[3], 16), m2[4]) if m else (int(m2[2], 16), m2[3])
            if Path(obj).parent == cache_dir() / "target" and Path(obj).stem.split("-")[0] in (
                    "step_driver", "driver", "startup"):
                total += size
        name = None
    return total
