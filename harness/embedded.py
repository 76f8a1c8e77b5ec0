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
EXIT_CODES = {2: "fault (CPU exception)", 3: "the generated function returned non-zero",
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
               archives: list[Path] = ()) -> None:
    """Link objects, then `archives` (only the members they need), with the start-up code
    into a bare-metal image (with `wrap_qp`, DAQP's references to malloc and free onto
    generated/qp_daqp.c's stubs); fails, naming the cause, if the C library's heap or
    printf is pulled in."""
    flags = (*COMMON_FLAGS, *target.cpu_flags)
    start = _cached_object(TARGET_SRC / "startup.c", flags, (TARGET_SRC,))
    wrap = [f"-Wl,--wrap={s}" for s in ("malloc", "free")] if wrap_qp else []
    _run(["arm-none-eabi-gcc", *flags, "-nostartfiles", f"-T{TARGET_SRC / 'mps2.ld'}",
          "-Wl,--gc-sections", *wrap, start, *objects, *archives, "-lm", "-lc", "-lgcc",
          "-o", elf])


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


def run_image(elf: Path, target: Target, inputs: np.ndarray, n_out: int,
              raw: bool = False) -> dict:
    """Run the image on `inputs` (one row of argument doubles per call; with `raw`, one
    row of bytes: a record as the image reads it): outputs, instructions per call, the
    stack's high-water mark and the QP workspace's size. Raises ImageFailed."""
    nm = _run(["arm-none-eabi-nm", elf]).stdout.split()
    mark = int(nm[nm.index("quadcbf_mark") - 2], 16)
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        np.ascontiguousarray(inputs, dtype=np.uint8 if raw else "<f8").tofile(tmp / "in.bin")
        cmd = ["qemu-system-arm", "-M", target.machine, "-nographic", "-semihosting-config",
               "enable=on,target=native", "-plugin", f"{plugin()},mark={mark:#x}",
               "-d", "plugin", "-D", tmp / "icount.log", "-kernel", elf]
        try:
            run = subprocess.run([str(c) for c in cmd], cwd=tmp, capture_output=True,
                                 text=True, timeout=QEMU_TIMEOUT_S)
            code = run.returncode
        except subprocess.TimeoutExpired:
            code = None
        log = tmp / "icount.log"  # absent if QEMU did not start: its stderr says why
        marks = np.array([int(ln.split()[1]) for ln in (log.read_text() if log.exists() else "")
                          .splitlines() if ln.startswith("mark ")], dtype=np.int64)
        out = np.fromfile(tmp / "out.bin").reshape(-1, n_out) if (tmp / "out.bin").exists() \
            else np.zeros((0, n_out))
        done = len(out)
        if code is None:
            raise ImageFailed(f"overrun: call {len(marks) // 2} did not return within "
                              f"{QEMU_TIMEOUT_S} s of emulation", len(marks) // 2)
        if code != 0 or done != len(inputs):
            why = EXIT_CODES.get(code, f"exit status {code}: {run.stderr.strip()[-300:]}")
            raise ImageFailed(f"{why} on call {done}", done)
        stack_b, qp_b = np.fromfile(tmp / "stats.bin", dtype="<u4")
    calls = marks[1::2] - marks[0::2]
    return {"outputs": out, "instructions": calls, "stack_B": int(stack_b),
            "qp_workspace_B": int(qp_b)}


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
        entry: dict = {"function": function, "board": tgt.machine, "clock_hz": tgt.clock_hz,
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
            sizes = f"{key:<14}{e['text_B']:>9}{e['data_B']:>7}{e['bss_B']:>8}"
            if "failed" in e:
                print(f"{sizes}  FAILED: {e['failed']['reason']}")
                continue
            i, t = e["instructions"], e["implied_s"]
            print(f"{sizes}{e['stack_B']:>7}" + "".join(f"{i[q]:>11.0f}" for q in
                                                        ("median", "p99", "max"))
                  + f"{t['2ipc']['max'] * 1e6:>7.0f}–{t['1ipc']['max'] * 1e6:<7.0f}"
                  + f"  {e['max_abs_diff']:.1e}")
