"""The flight library in generated/: the files `quadcbf generate` writes beside the
generated functions so that generated/ builds on its own, for a host or a flight computer.

- the hand-written flight C of codegen/flight/ (the QP step, and any file added there),
  copied unchanged into generated/;
- DAQP 0.5.1, vendored in codegen/vendor/daqp/ in its upstream layout, copied unchanged
  into generated/daqp/, headers and sources in one folder (so its sources need no include
  path: each includes its headers by name, beside it);
- quadcbf_config.h: every size a build needs;
- CMakeLists.txt and cmake/: a static library `quadcbf`, an example and, on bare metal, a
  link check, written from the manifest's file list (its "flight_library" record);
- example/main.c: one closed-form step and one MPC real-time iteration on fixed inputs.

Everything is written from sorted lists and parameters: no dates, no paths outside
generated/ (docs/flight-library.md).
"""

from __future__ import annotations

import re
from pathlib import Path

from codegen.layout import (input_fields, obstacle_slot_fields, reference_fields,
                            state_fields)
from codegen.params import Parameters

HERE = Path(__file__).resolve().parent
FLIGHT_DIR = HERE / "flight"  # hand-written flight C, copied into generated/ as it is
DAQP_DIR = HERE / "vendor" / "daqp"  # DAQP 0.5.1 as vendored: headers, src/*.c, LICENSE
DAQP_OUT = "daqp"  # its folder in generated/
CONFIG_HEADER = "quadcbf_config.h"
CMAKE_LISTS = "CMakeLists.txt"
TOOLCHAIN = "cmake/arm-none-eabi.cmake"
NO_HEAP_SCRIPT = "cmake/no-heap.ld"
EXAMPLE = "example/main.c"
FREESTANDING = "example/freestanding.c"
LIBRARY = "quadcbf"  # the CMake target and the library's name
# What the emitter itself writes at generated/'s top level: no flight file may take a name
# of these (nor a generated function's source or header).
RESERVED = ("manifest.json", "__init__.py", CONFIG_HEADER, CMAKE_LISTS, "cmake", "example",
            DAQP_OUT, "mavlink")

_IDENTIFIER = re.compile(r"[A-Za-z_][A-Za-z0-9_]*$")


def _listing(folder: Path) -> list[Path]:
    """The files of a source folder, sorted, less Python's bytecode caches."""
    return sorted(p for p in folder.rglob("*")
                  if p.is_file() and "__pycache__" not in p.parts)


def copy_sources(out: Path, generated_names: set[str]) -> dict:
    """Copy codegen/flight/ into out/ and DAQP's files into out/daqp/, byte for byte.

    Returns {"flight": [...], "daqp": [...]}: the copies' paths relative to out, sorted.
    codegen/flight/ is flat (every file is a top-level file of generated/); a name that a
    generated file already has is refused."""
    copied: dict[str, list[str]] = {"flight": [], "daqp": []}
    for src in _listing(FLIGHT_DIR):
        rel = src.relative_to(FLIGHT_DIR)
        if len(rel.parts) > 1:
            raise ValueError(f"codegen/flight/{rel.as_posix()}: codegen/flight/ is flat (its "
                             "files are copied to generated/'s top level)")
        if rel.name in RESERVED or rel.name in generated_names:
            raise ValueError(f"codegen/flight/{rel.name}: generated/ writes a file of that name")
        (out / rel.name).write_bytes(src.read_bytes())
        copied["flight"].append(rel.name)
    names: dict[str, Path] = {}
    for src in _listing(DAQP_DIR):
        if src.name in names:
            raise ValueError(f"DAQP's {src} and {names[src.name]} share a name in generated/"
                             f"{DAQP_OUT}/")
        names[src.name] = src
    (out / DAQP_OUT).mkdir()
    for name, src in sorted(names.items()):
        (out / DAQP_OUT / name).write_bytes(src.read_bytes())
        copied["daqp"].append(f"{DAQP_OUT}/{name}")
    return copied


def _by_ext(files: list[str], ext: str) -> list[str]:
    return sorted(f for f in files if f.endswith(ext))


def describe(functions: dict, flight: list[str], copied: dict, models: list[str]) -> dict:
    """The manifest's "flight_library" record: which files the library is built from
    (models: the onboard steps' model constants, codegen/onboard.py)."""
    missing = sorted(set(flight) - set(functions))
    if missing:
        raise ValueError(f"flight functions not generated: {', '.join(missing)}")
    names = sorted(flight)
    sizes = [functions[n]["baked"]["qp"] for n in names if "qp" in functions[n]["baked"]]
    qp = {k: max([s[k] for s in sizes], default=1) for k in ("n", "m", "rows")}
    return {
        "name": LIBRARY,
        "functions": names,
        "sources": {"generated": sorted(functions[n]["source"] for n in names),
                    "models": _by_ext(models, ".c"),
                    "flight": _by_ext(copied["flight"], ".c"),
                    "daqp": _by_ext(copied["daqp"], ".c")},
        "headers": {"generated": sorted(functions[n]["header"] for n in names),
                    "models": _by_ext(models, ".h"),
                    "flight": _by_ext(copied["flight"], ".h"),
                    "daqp": _by_ext(copied["daqp"], ".h"),
                    "config": [CONFIG_HEADER]},
        # copied unchanged from codegen/ (tests/test_flight_library.py checks the copies)
        "copied": {"flight": {"from": "codegen/flight", "files": copied["flight"]},
                   "daqp": {"from": "codegen/vendor/daqp", "files": copied["daqp"],
                            "version": "0.5.1", "licence": f"{DAQP_OUT}/LICENSE"}},
        "include_dirs": ["."],  # relative to generated/: every header is found from there
        "qp": qp,  # the static QP workspace's default sizes (quadcbf_config.h)
        "build": {"cmake": CMAKE_LISTS, "toolchains": [TOOLCHAIN],
                  "no_heap_script": NO_HEAP_SCRIPT},
        "example": EXAMPLE,
        "freestanding": FREESTANDING,
    }


# --- quadcbf_config.h ---------------------------------------------------------------

def _macro(name: str) -> str:
    if not _IDENTIFIER.match(name):
        raise ValueError(f"{name!r} is no C identifier")
    return name.upper()


def _define(name: str, value, comment: str = "") -> str:
    line = f"#define {name} {value}"
    return f"{line:<44} /* {comment} */" if comment else line


def config_header(params: Parameters, functions: dict, library: dict) -> str:
    """generated/quadcbf_config.h: every size a build of the flight library needs."""
    sim, mpc, onboard = params.simulation, params.mpc, params.onboard
    slots = {sim.obstacle_slots, mpc.obstacle_slots}
    if onboard.obstacles_max < max(slots):
        raise ValueError(f"Onboard.obstacles_max ({onboard.obstacles_max}) is below a "
                         f"controller's obstacle slots ({max(slots)})")
    qp = library["qp"]
    out = [
        "/* quadcbf_config.h: every size a build of the quadcbf flight library needs. Written by",
        " * `quadcbf generate` (codegen/library.py) from codegen/params.py and the generated",
        " * functions: never edit by hand. Sizes are counts of doubles (casadi_real) unless",
        " * said otherwise; IN_<SIGNAL> and OUT_<SIGNAL> are a signal's index in a generated",
        " * function's arg[] and res[]. A function's work sizes are its header's <name>_SZ_ARG,",
        " * _SZ_RES, _SZ_IW and _SZ_W. docs/flight-library.md. */",
        "#ifndef QUADCBF_CONFIG_H",
        "#define QUADCBF_CONFIG_H",
        "",
        "/* Generation parameters (codegen/params.py) */",
        "#ifndef QUADCBF_OBSTACLES_MAX /* a build may take fewer (each at least every K) */",
        _define("QUADCBF_OBSTACLES_MAX", onboard.obstacles_max,
                "obstacles the onboard step ranks into a controller's K slots"),
        "#endif",
        _define("QUADCBF_CBF_OBSTACLE_SLOTS", sim.obstacle_slots, "K of the closed form"),
        _define("QUADCBF_CBF2D_RELEVANT_SLOTS", sim.relevant_slots_2d,
                "barriers the 2D filter keeps"),
        _define("QUADCBF_CBF3D_RELEVANT_SLOTS", sim.relevant_slots_3d,
                "barriers the 3D filter keeps"),
        _define("QUADCBF_MPC_HORIZON", mpc.horizon, "N, steps of the MPCs' plan"),
        _define("QUADCBF_MPC_OBSTACLE_SLOTS", mpc.obstacle_slots, "K of the MPCs"),
        "",
        "/* The models' vectors (codegen/layout.py): state, input, reference (position,",
        " * velocity, acceleration) and one obstacle slot (centre, velocity, acceleration,",
        " * radius, active) */",
    ]
    for dim in (2, 3):
        out += [_define(f"QUADCBF_{dim}D_NX", len(state_fields(dim)),
                        " ".join(state_fields(dim))),
                _define(f"QUADCBF_{dim}D_NU", len(input_fields(dim)),
                        " ".join(input_fields(dim))),
                _define(f"QUADCBF_{dim}D_NREF", len(reference_fields(dim))),
                _define(f"QUADCBF_{dim}D_OBSTACLE_FIELDS", len(obstacle_slot_fields(dim)))]
    out += [
        "",
        "/* The QP step's static workspace (qp_daqp.c): the largest QP of the library's MPCs",
        " * (variables; bounds and rows; rows entered at most). A build that links fewer MPCs",
        " * may size it for theirs, defining these first (-DQUADCBF_QP_M=QUADCBF_MPC_DC_QP_M):",
        " * a QP that does not fit is refused at run time (the MPC call returns non-zero). */",
        *(line for k in ("n", "m", "rows") for line in (
            f"#ifndef QUADCBF_QP_{k.upper()}", _define(f"QUADCBF_QP_{k.upper()}", qp[k]),
            "#endif")),
    ]
    in_library = set(library["functions"])
    for name in sorted(functions):
        meta, fn = functions[name], _macro(name)
        where = "in the flight library" if name in in_library else "not in the flight library"
        out += ["", f"/* {name} ({where}) */",
                _define(f"{fn}_N_IN", len(meta["inputs"])),
                _define(f"{fn}_N_OUT", len(meta["outputs"]))]
        for direction, signals in (("IN", meta["inputs"]), ("OUT", meta["outputs"])):
            for i, s in enumerate(signals):
                sig = f"{fn}_{direction}_{_macro(s['name'])}"
                columns = s.get("columns", 1)
                out += [_define(sig, i),
                        _define(f"{sig}_SIZE", len(s["fields"]) * columns,
                                f"{columns} columns of {len(s['fields'])}" if columns > 1
                                else "")]
                if columns > 1:
                    out.append(_define(f"{sig}_COLUMNS", columns))
        if "qp" in meta["baked"]:
            out += [_define(f"{fn}_QP_{k.upper()}", meta["baked"]["qp"][k])
                    for k in ("n", "m", "rows")]
    out += ["", "#endif /* QUADCBF_CONFIG_H */", ""]
    return "\n".join(out)


# --- CMake ----------------------------------------------------------------------------

def _cmake_list(name: str, items: list[str], comment: str) -> str:
    return f"# {comment}\nset({name}\n" + "".join(f"  {i}\n" for i in items) + ")\n"


def cmake_lists(library: dict) -> str:
    src = library["sources"]
    return f"""\
# The quadcbf flight library. Written by `quadcbf generate` (codegen/library.py) from
# manifest.json's "flight_library": never edit by hand (docs/flight-library.md).
#
#   host:       cmake -S . -B build && cmake --build build && build/quadcbf_example
#   Cortex-M7:  cmake -S . -B build-m7 -DCMAKE_TOOLCHAIN_FILE=cmake/arm-none-eabi.cmake
#               cmake --build build-m7
#
# Targets:
#   {LIBRARY}               static library: the closed-form controllers, the MPCs' SQP
#                         solvers, their QP step and DAQP
#   {LIBRARY}_example       {EXAMPLE}
#   {LIBRARY}_freestanding  bare metal with QUADCBF_NO_HEAP only: {FREESTANDING}, every
#                         function of the library linked with no start files; the link
#                         fails if the library pulls in the C library's heap or printf
# Strict C11 (no GNU extensions), no floating-point contraction, never -ffast-math: the
# results are the bits of the harness's build.
cmake_minimum_required(VERSION 3.13)
project({LIBRARY} LANGUAGES C)

if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()
if(CMAKE_SYSTEM_NAME STREQUAL "Generic")
  set(QUADCBF_BARE_METAL ON)
else()
  set(QUADCBF_BARE_METAL OFF)
endif()
# QUADCBF_NO_HEAP: DAQP's references to malloc and free resolve to never-allocating stubs
# (-Wl,--wrap=malloc,--wrap=free on every executable that links {LIBRARY}, which so has no
# malloc of the C library's): on by default on bare metal.
option(QUADCBF_NO_HEAP "No heap: malloc and free wrapped onto stubs" ${{QUADCBF_BARE_METAL}})
option(QUADCBF_EXAMPLE "Build {EXAMPLE}" ON)

string(TOUPPER "${{CMAKE_BUILD_TYPE}}" QUADCBF_BUILD_TYPE)
if("${{CMAKE_C_FLAGS}} ${{CMAKE_C_FLAGS_${{QUADCBF_BUILD_TYPE}}}}" MATCHES "fast-math|-Ofast")
  message(FATAL_ERROR "{LIBRARY}: -ffast-math or -Ofast changes the controllers' results")
endif()

{_cmake_list("QUADCBF_GENERATED_SOURCES", src["generated"] + src["models"],
             "The generated controllers (manifest.json: flight_library.functions) and the "
             "onboard steps' model constants")}
{_cmake_list("QUADCBF_FLIGHT_SOURCES", src["flight"],
             "Hand-written flight C (copied from codegen/flight/)")}
{_cmake_list("QUADCBF_DAQP_SOURCES", src["daqp"],
             "DAQP 0.5.1 (MIT: daqp/LICENSE), the QP solver of the MPCs")}
add_library({LIBRARY} STATIC
  ${{QUADCBF_GENERATED_SOURCES}} ${{QUADCBF_FLIGHT_SOURCES}} ${{QUADCBF_DAQP_SOURCES}})
target_include_directories({LIBRARY} PUBLIC ${{CMAKE_CURRENT_SOURCE_DIR}})
set_target_properties({LIBRARY} PROPERTIES
  C_STANDARD 11 C_STANDARD_REQUIRED ON C_EXTENSIONS OFF)
if(CMAKE_C_COMPILER_ID MATCHES "GNU|Clang")
  target_compile_options({LIBRARY} PRIVATE -ffp-contract=off)
endif()
if(NOT MSVC)
  target_link_libraries({LIBRARY} PUBLIC m)
endif()
if(QUADCBF_NO_HEAP)
  target_compile_definitions({LIBRARY} PRIVATE QUADCBF_QP_NO_HEAP)
  target_link_options({LIBRARY} INTERFACE "LINKER:--wrap=malloc" "LINKER:--wrap=free")
endif()

if(QUADCBF_EXAMPLE)
  add_executable({LIBRARY}_example {EXAMPLE})
  target_link_libraries({LIBRARY}_example PRIVATE {LIBRARY})
  set_target_properties({LIBRARY}_example PROPERTIES
    C_STANDARD 11 C_STANDARD_REQUIRED ON C_EXTENSIONS OFF)
endif()

if(QUADCBF_BARE_METAL AND QUADCBF_NO_HEAP)
  add_executable({LIBRARY}_freestanding {FREESTANDING})
  target_link_libraries({LIBRARY}_freestanding PRIVATE {LIBRARY})
  set_target_properties({LIBRARY}_freestanding PROPERTIES
    C_STANDARD 11 C_STANDARD_REQUIRED ON C_EXTENSIONS OFF)
  target_link_options({LIBRARY}_freestanding PRIVATE -nostartfiles "LINKER:--gc-sections"
    "LINKER:--entry=main" "${{CMAKE_CURRENT_SOURCE_DIR}}/{NO_HEAP_SCRIPT}")
endif()
"""


TOOLCHAIN_TEXT = """\
# Cortex-M7 with its double-precision FPU (STM32H7 of Pixhawk 6-class flight controllers),
# Arm's GNU toolchain and newlib: cmake -DCMAKE_TOOLCHAIN_FILE=cmake/arm-none-eabi.cmake.
# Written by `quadcbf generate` (codegen/library.py). Executables link newlib's nosys stubs
# (the example's printf goes nowhere: a firmware brings its own start-up and I/O).
set(CMAKE_SYSTEM_NAME Generic)
set(CMAKE_SYSTEM_PROCESSOR arm)
set(CMAKE_C_COMPILER arm-none-eabi-gcc)
set(CMAKE_TRY_COMPILE_TARGET_TYPE STATIC_LIBRARY)
set(QUADCBF_CPU_FLAGS "-mcpu=cortex-m7 -mthumb -mfpu=fpv5-d16 -mfloat-abi=hard")
set(CMAKE_C_FLAGS_INIT "${QUADCBF_CPU_FLAGS} -ffunction-sections -fdata-sections")
set(CMAKE_EXE_LINKER_FLAGS_INIT "--specs=nosys.specs -Wl,--gc-sections")
set(CMAKE_FIND_ROOT_PATH_MODE_PROGRAM NEVER)
set(CMAKE_FIND_ROOT_PATH_MODE_LIBRARY ONLY)
set(CMAKE_FIND_ROOT_PATH_MODE_INCLUDE ONLY)
"""

NO_HEAP_TEXT = """\
/* Given to the linker as an input file, this script adds to its default one: an image that
 * defines newlib's allocator or printf, by the symbols they cannot do without, does not
 * link (not `malloc` itself: under --wrap=malloc the name means __wrap_malloc here).
 * Written by `quadcbf generate` (codegen/library.py); used by CMakeLists.txt's
 * quadcbf_freestanding. */
ASSERT(!DEFINED(_malloc_r) && !DEFINED(_free_r) && !DEFINED(_sbrk_r) && !DEFINED(printf)
       && !DEFINED(_printf_r) && !DEFINED(_vfprintf_r),
       "quadcbf: the image pulls in the C library's heap or printf (malloc/free/printf)")
"""


# --- example/ ---------------------------------------------------------------------------

def _initializer(values, fields) -> str:
    """A C initializer of doubles giving only the nonzero entries, each with its field."""
    items = [f"[{i}] = {float(v)!r} /* {f} */" for i, (v, f) in enumerate(zip(values, fields))
             if v != 0]
    if not items:
        return "{0}"
    lines = [", ".join(items[i:i + 3]) for i in range(0, len(items), 3)]
    return "{\n    " + ",\n    ".join(lines) + "}"


def example_inputs(params: Parameters, functions: dict, controllers: dict) -> dict:
    """The example's fixed inputs, by function and signal: a vehicle hovering 1 m up (NED z
    = −1), a reference 4 m ahead and one obstacle of radius 0.4 m between; the controllers'
    default runtime parameters; the MPC cold-started on the hover plan, one iteration."""
    hover = params.vehicle.mass_kg * params.vehicle.gravity_m_s2
    obstacle = {"o0.x": 2.0, "o0.z": -1.2, "o0.radius": 0.4, "o0.active": 1.0}
    by_name = {
        "quadcbf_cbf2d": {"x": {"z": -1.0}, "ref": {"x": 4.0, "z": -1.0}, "obs": obstacle,
                          "p": controllers["cbf-eb/2d"]["p"]},
        "quadcbf_mpc_dc": {
            "x0": {"z": -1.0}, "u_prev": {"thrust": hover},
            "ref": lambda f: 4.0 if f.endswith(".x") else -1.0 if f.endswith(".z") else 0.0,
            "obs": obstacle, "p": controllers["mpc-dc/2d"]["p"],
            "w_prev": lambda f: hover if f.endswith(".thrust") and f.startswith("u") else 0.0,
            "max_iter": {"max_iter": 1.0}}}
    out = {}
    for name, given in by_name.items():
        out[name] = {}
        for s in functions[name]["inputs"]:
            rule = given.get(s["name"], {})
            value = rule if callable(rule) else (lambda f, r=rule: float(r.get(f, 0.0)))
            out[name][s["name"]] = [float(value(f)) for f in s["fields"]]
    return out


def example_main(functions: dict, inputs: dict) -> str:
    """example/main.c: each of `inputs`' functions called once through its CasADi API on
    static buffers; prints every input and output (%.17g: exact) and returns non-zero if
    a call fails or an output is not finite."""
    blocks, calls = [], []
    for name, signals in inputs.items():
        fn, meta = _macro(name), functions[name]
        short = name.split("_", 1)[1]  # the variables' prefix: the name less "quadcbf_"
        decl = [f"/* {name}: inputs, outputs, and work memory as its header sizes it */"]
        for s in meta["inputs"]:
            decl.append(f"static const casadi_real {short}_in_{s['name']}"
                        f"[{fn}_IN_{_macro(s['name'])}_SIZE] = "
                        f"{_initializer(signals[s['name']], s['fields'])};")
        for s in meta["outputs"]:
            decl.append(f"static casadi_real {short}_out_{s['name']}"
                        f"[{fn}_OUT_{_macro(s['name'])}_SIZE];")
        decl += [f"static const casadi_real* {short}_arg[{name}_SZ_ARG + 1];",
                 f"static casadi_real* {short}_res[{name}_SZ_RES + 1];",
                 f"static casadi_int {short}_iw[{name}_SZ_IW + 1];",
                 f"static casadi_real {short}_w[{name}_SZ_W + 1];"]
        blocks.append("\n".join(decl))
        body = [f"static int run_{short}(void) {{"]
        for s in meta["inputs"]:
            sig, var = _macro(s["name"]), f"{short}_in_{s['name']}"
            body += [f"  {short}_arg[{fn}_IN_{sig}] = {var};",
                     f"  show(\"{name}\", \"in\", \"{s['name']}\", {var}, {fn}_IN_{sig}_SIZE);"]
        body += [f"  {short}_res[{fn}_OUT_{_macro(s['name'])}] = {short}_out_{s['name']};"
                 for s in meta["outputs"]]
        body += [f"  if ({name}({short}_arg, {short}_res, {short}_iw, {short}_w, 0)) {{",
                 f"    printf(\"{name} failed\\n\");", "    return 1;", "  }", "  int bad = 0;"]
        for s in meta["outputs"]:
            sig, var = _macro(s["name"]), f"{short}_out_{s['name']}"
            body.append(f"  bad |= show(\"{name}\", \"out\", \"{s['name']}\", {var}, "
                        f"{fn}_OUT_{sig}_SIZE);")
        body += ["  return bad;", "}"]
        blocks.append("\n".join(body))
        calls.append(f"  failed |= run_{short}();")
    headers = "".join(f'#include "{functions[n]["header"]}"\n' for n in inputs)
    return f"""\
/* The flight library's example: one closed-form CBF step and one MPC-DC real-time
 * iteration (one SQP iteration) on fixed inputs, through the generated functions' CasADi
 * API on static buffers (no heap). Prints every input and output as
 * "<function> <in|out> <signal>: <values>"; exits non-zero if a call fails or an output is
 * not finite. Written by `quadcbf generate` (codegen/library.py): never edit by hand. */
#include <math.h>
#include <stdio.h>
{headers}#include "quadcbf_config.h"

/* Prints one signal; returns 1 if a value is not finite. */
static int show(const char* fn, const char* dir, const char* name, const casadi_real* v,
                int n) {{
  int bad = 0;
  printf("%s %s %s:", fn, dir, name);
  for (int i = 0; i < n; i++) {{
    printf(" %.17g", (double)v[i]);
    bad |= !isfinite(v[i]);
  }}
  printf("\\n");
  return bad;
}}

{chr(10).join(blocks)}

int main(void) {{
  int failed = 0;
{chr(10).join(calls)}
  return failed;
}}
"""


def freestanding(functions: dict, library: dict) -> str:
    """example/freestanding.c: every function of the library, called once on one shared
    set of static buffers, as the entry of a bare-metal image with no start files: the link
    check of CMakeLists.txt (never run)."""
    names = library["functions"]
    headers = "".join(f'#include "{functions[n]["header"]}"\n' for n in names)

    def most(what: str) -> str:
        sizes = [f"{n}_SZ_{what}" for n in names]
        expr = sizes[0]
        for s in sizes[1:]:
            expr = f"({expr} > {s} ? {expr} : {s})"
        return expr

    return f"""\
/* Links every function of the flight library into a bare-metal image with no start files,
 * no stdio and no heap: CMakeLists.txt's quadcbf_freestanding, whose link fails if the
 * library pulls in the C library's heap or printf (cmake/no-heap.ld). Never run. Written
 * by `quadcbf generate` (codegen/library.py): never edit by hand. */
{headers}
typedef int (*quadcbf_fn)(const casadi_real**, casadi_real**, casadi_int*, casadi_real*, int);
static const quadcbf_fn functions[] = {{
{"".join(f"  {n},{chr(10)}" for n in names)}}};
static const casadi_real* arg[{most("ARG")} + 1];
static casadi_real* res[{most("RES")} + 1];
static casadi_int iw[{most("IW")} + 1];
static casadi_real w[{most("W")} + 1];

int main(void) {{
  int failed = 0;
  for (unsigned i = 0; i < sizeof functions / sizeof *functions; i++)
    failed |= functions[i](arg, res, iw, w, 0);
  return failed;
}}
"""


def write(out: Path, params: Parameters, functions: dict, flight: list[str],
          controllers: dict, copied: dict, models: list[str]) -> dict:
    """Write the library's own files into out (after the functions, the copies and the
    model constants); returns the manifest's "flight_library" record."""
    library = describe(functions, flight, copied, models)
    (out / CONFIG_HEADER).write_text(config_header(params, functions, library))
    (out / CMAKE_LISTS).write_text(cmake_lists(library))
    (out / "cmake").mkdir()
    (out / TOOLCHAIN).write_text(TOOLCHAIN_TEXT)
    (out / NO_HEAP_SCRIPT).write_text(NO_HEAP_TEXT)
    (out / "example").mkdir()
    (out / EXAMPLE).write_text(example_main(functions,
                                            example_inputs(params, functions, controllers)))
    (out / FREESTANDING).write_text(freestanding(functions, library))
    return library
