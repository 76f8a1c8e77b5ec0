"""generated/ is the complete flight library and builds on its own: copied out of the
checkout, its CMakeLists.txt builds it for the host, whose example prints what the harness's
build computes, and, with its toolchain file, for a Cortex-M7 with newlib, heap-free. The
emitter's copies are the sources of codegen/flight/ and codegen/vendor/daqp/, and
quadcbf_config.h sizes what the manifest describes. The CMake builds need cmake and a C
compiler (host), arm-none-eabi-gcc and newlib (Cortex-M7; .ci/run installs them); no Python
runs in them."""

import json
import re
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from codegen import library
from codegen.emit import generate
from codegen.params import DEFAULT
from harness.embedded import TARGETS, flight_archive
from harness.generated import GENERATED, CompiledFunction, flight_sources, load_manifest

MANIFEST = load_manifest()
LIB = MANIFEST["flight_library"]
CMAKE = shutil.which("cmake")
HOST_CC = shutil.which("cc") or shutil.which("gcc")
ARM = all(shutil.which(t) for t in ("arm-none-eabi-gcc", "arm-none-eabi-ar",
                                    "arm-none-eabi-nm", "arm-none-eabi-size"))
needs_cmake = pytest.mark.skipif(CMAKE is None or HOST_CC is None,
                                 reason="cmake or a host C compiler is not installed")
needs_arm = pytest.mark.skipif(CMAKE is None or not ARM,
                               reason="cmake or arm-none-eabi-gcc (gcc-arm-none-eabi, "
                                      "libnewlib-arm-none-eabi) is not installed")
# newlib's allocator and printf, by the symbols they cannot do without (cmake/no-heap.ld)
HEAP_OR_PRINTF = {"_malloc_r", "_free_r", "_sbrk_r", "printf", "_printf_r", "_vfprintf_r"}


def _defines(text: str) -> dict[str, int]:
    return {m[1]: int(m[2]) for m in re.finditer(r"^#define (\w+) (-?\d+)\b", text, re.M)}


CONFIG = _defines((GENERATED / library.CONFIG_HEADER).read_text())


def test_copies_are_the_sources_in_codegen():
    """Every file of codegen/flight/ is in generated/ unchanged, and every file of DAQP as
    vendored is in generated/daqp/ unchanged; nothing else is listed as copied."""
    flight = sorted(p.name for p in library.FLIGHT_DIR.iterdir()
                    if p.is_file())
    assert LIB["copied"]["flight"]["files"] == flight
    for name in flight:
        assert (GENERATED / name).read_bytes() == (library.FLIGHT_DIR / name).read_bytes(), name
    vendored = {p.name: p for p in library.DAQP_DIR.rglob("*") if p.is_file()}
    assert LIB["copied"]["daqp"]["files"] == sorted(f"daqp/{n}" for n in vendored)
    for name, src in vendored.items():
        assert (GENERATED / "daqp" / name).read_bytes() == src.read_bytes(), name
    assert (GENERATED / LIB["copied"]["daqp"]["licence"]).read_text().startswith("MIT License")


def test_manifest_and_cmake_list_the_same_sources():
    """The library's sources: the flight functions' C, the onboard steps' model constants,
    every .c of codegen/flight/ and DAQP's; CMakeLists.txt names each, and each is hashed
    by the manifest."""
    functions = MANIFEST["functions"]
    assert LIB["functions"] == sorted(n for n in functions if n in LIB["functions"])
    assert not [n for n in LIB["functions"] if "ipopt" in functions[n]["baked"].get("links", [])
                or "periods" in functions[n]["baked"]]
    assert {"quadcbf_cbf2d", "quadcbf_cbf3d", "quadcbf_mpc_dc", "quadcbf_mpc_cbf"} \
        <= set(LIB["functions"])
    src = LIB["sources"]
    assert src["generated"] == sorted(functions[n]["source"] for n in LIB["functions"])
    assert src["flight"] == sorted(f for f in LIB["copied"]["flight"]["files"]
                                   if f.endswith(".c"))
    assert src["daqp"] == [f"daqp/{p.name}" for p in sorted(library.DAQP_DIR.glob("src/*.c"))]
    cmake = (GENERATED / "CMakeLists.txt").read_text()
    listed = set(re.findall(r"^  (\S+\.c)$", cmake, re.M))
    assert src["models"] == ["quadcbf_controllers.c"]
    assert listed == {*src["generated"], *src["models"], *src["flight"], *src["daqp"]}
    for f in [*listed, *(h for hs in LIB["headers"].values() for h in hs),
              "CMakeLists.txt", library.TOOLCHAIN, library.NO_HEAP_SCRIPT, library.EXAMPLE,
              library.FREESTANDING]:
        assert f in MANIFEST["files"], f"{f} is not hashed by the manifest"
    assert flight_sources(MANIFEST) == src["models"] + src["flight"] + src["daqp"]  # harness


def test_config_header_sizes_what_the_manifest_describes():
    functions = MANIFEST["functions"]
    qp = [functions[n]["baked"]["qp"] for n in LIB["functions"] if "qp" in functions[n]["baked"]]
    for k in ("n", "m", "rows"):
        assert CONFIG[f"QUADCBF_QP_{k.upper()}"] == max(q[k] for q in qp) == LIB["qp"][k]
    assert CONFIG["QUADCBF_OBSTACLES_MAX"] == DEFAULT.onboard.obstacles_max == 32
    assert CONFIG["QUADCBF_MPC_HORIZON"] == DEFAULT.mpc.horizon
    assert CONFIG["QUADCBF_MPC_OBSTACLE_SLOTS"] == DEFAULT.mpc.obstacle_slots
    assert CONFIG["QUADCBF_CBF_OBSTACLE_SLOTS"] == DEFAULT.simulation.obstacle_slots
    assert (CONFIG["QUADCBF_2D_NX"], CONFIG["QUADCBF_2D_NU"], CONFIG["QUADCBF_3D_NX"]) \
        == (6, 2, 12)
    for name, meta in functions.items():
        fn = name.upper()
        assert CONFIG[f"{fn}_N_IN"] == len(meta["inputs"])
        for d, signals in (("IN", meta["inputs"]), ("OUT", meta["outputs"])):
            for i, s in enumerate(signals):
                assert CONFIG[f"{fn}_{d}_{s['name'].upper()}"] == i
                assert CONFIG[f"{fn}_{d}_{s['name'].upper()}_SIZE"] == \
                    len(s["fields"]) * s.get("columns", 1)
        for k, v in meta["baked"].get("qp", {}).items():
            assert CONFIG[f"{fn}_QP_{k.upper()}"] == v
    # the QP step takes its sizes from the header, no longer from -D flags
    glue = (GENERATED / "qp_daqp.c").read_text()
    assert '#include "quadcbf_config.h"' in glue and "#error" not in glue


def test_a_file_added_to_codegen_flight_is_copied_hashed_and_built(tmp_path, monkeypatch):
    """A hand-written file dropped into codegen/flight/ needs no other edit: the emitter
    copies it, the manifest hashes and lists it, CMakeLists.txt compiles it, and so do the
    harness's cffi and Cortex-M builds (flight_sources); a name the emitter writes is
    refused."""
    flight = tmp_path / "flight"
    shutil.copytree(library.FLIGHT_DIR, flight)
    (flight / "quadcbf_probe.h").write_text("/* a probe */\nint quadcbf_probe(void);\n")
    (flight / "quadcbf_probe.c").write_text(
        '#include "quadcbf_probe.h"\n#include "quadcbf_config.h"\n'
        "int quadcbf_probe(void) { return QUADCBF_OBSTACLES_MAX; }\n")
    monkeypatch.setattr(library, "FLIGHT_DIR", flight)
    out = tmp_path / "generated"
    manifest = json.loads(generate(out).read_text())
    lib = manifest["flight_library"]
    assert "quadcbf_probe.c" in lib["sources"]["flight"]
    assert "quadcbf_probe.h" in lib["headers"]["flight"]
    assert "quadcbf_probe.c" in flight_sources(manifest)
    assert {"quadcbf_probe.c", "quadcbf_probe.h"} <= set(manifest["files"])
    assert re.search(r"^  quadcbf_probe\.c$", (out / "CMakeLists.txt").read_text(), re.M)
    (flight / "quadcbf_cbf2d.c").write_text("/* takes a generated function's name */\n")
    with pytest.raises(ValueError, match="generated/ writes a file of that name"):
        generate(tmp_path / "refused")


def _cmake(source: Path, build: Path, *options: str) -> None:
    for cmd in ([CMAKE, "-S", source, "-B", build, *options],
                [CMAKE, "--build", build, "--parallel", "2"]):
        run = subprocess.run([str(c) for c in cmd], capture_output=True, text=True,
                             timeout=1500)
        assert run.returncode == 0, f"{' '.join(map(str, cmd))}:\n{run.stdout[-3000:]}" \
                                    f"\n{run.stderr[-3000:]}"


@pytest.fixture(scope="module")
def copied(tmp_path_factory) -> Path:
    """generated/ copied to a folder outside the checkout, less Python's caches."""
    dest = tmp_path_factory.mktemp("flight") / "generated"
    shutil.copytree(GENERATED, dest, ignore=shutil.ignore_patterns("__pycache__"))
    return dest


def _parse(stdout: str) -> dict:
    """The example's lines "<function> <in|out> <signal>: <values>", by function."""
    runs: dict = {}
    for line in stdout.splitlines():
        head, values = line.split(":", 1)
        fn, direction, signal = head.split()
        runs.setdefault(fn, {"in": {}, "out": {}})[direction][signal] = \
            np.array([float(v) for v in values.split()])
    return runs


@needs_cmake
def test_host_build_runs_the_example_as_the_harness_computes_it(copied, tmp_path):
    build = tmp_path / "host"
    _cmake(copied, build)  # the default build type: Release
    assert (build / "libquadcbf.a").is_file()
    run = subprocess.run([str(build / "quadcbf_example")], capture_output=True, text=True,
                         timeout=60)
    assert run.returncode == 0, run.stdout + run.stderr
    runs = _parse(run.stdout)
    assert set(runs) == {"quadcbf_cbf2d", "quadcbf_mpc_dc"}
    for name, io in runs.items():
        fn = CompiledFunction(name)
        assert list(io["in"]) == list(fn.inputs) and list(io["out"]) == list(fn.outputs)
        want = fn.evaluate(**io["in"])
        for k, got in io["out"].items():
            np.testing.assert_allclose(got, want[k], rtol=1e-12, atol=0, err_msg=f"{name}.{k}")
    cbf, mpc = runs["quadcbf_cbf2d"]["out"], runs["quadcbf_mpc_dc"]["out"]
    assert cbf["u"][1] > 0 and cbf["active"][0] == 1  # thrust; the obstacle is seen
    assert mpc["status"][0] in (0, 1) and mpc["iterations"][0] == 1  # one RTI iteration
    # the build wrote nothing into the folder it built from
    assert sorted(p.relative_to(copied).as_posix() for p in copied.rglob("*") if p.is_file()) \
        == sorted([*MANIFEST["files"], "manifest.json"])


@needs_arm
def test_cortex_m7_build_links_heap_free(copied, tmp_path):
    build = tmp_path / "m7"
    # -O0: this checks what links, not speed (the harness's images measure that)
    _cmake(copied, build, f"-DCMAKE_TOOLCHAIN_FILE={copied / library.TOOLCHAIN}",
           "-DCMAKE_BUILD_TYPE=Debug", "-DCMAKE_C_FLAGS_DEBUG=-O0")
    archive, image = build / "libquadcbf.a", build / "quadcbf_freestanding"
    assert (build / "quadcbf_example").is_file()  # newlib's nosys stubs for its printf
    # the library's objects: ARM objects of every source; none calls printf, and only DAQP's
    # allocating functions (api.c, never called) name malloc and free
    members = subprocess.run(["arm-none-eabi-size", str(archive)], capture_output=True,
                             text=True, check=True).stdout
    assert len(members.splitlines()) - 1 == sum(len(v) for v in LIB["sources"].values())
    undefined, member = {}, None
    for line in subprocess.run(["arm-none-eabi-nm", "-u", str(archive)], capture_output=True,
                               text=True, check=True).stdout.splitlines():
        if line.endswith(":"):
            member = line[:-1]
        elif line.strip():
            undefined.setdefault(member, set()).add(line.split()[-1])
    assert not [m for m, syms in undefined.items() if syms & {"printf", "fprintf", "puts"}]
    assert [m for m, syms in undefined.items() if syms & {"malloc", "free"}] == ["api.c.obj"]
    # the freestanding image (every function, no start files) linked past cmake/no-heap.ld
    symbols = set(subprocess.run(["arm-none-eabi-nm", str(image)], capture_output=True,
                                 text=True, check=True).stdout.split())
    assert not symbols & HEAP_OR_PRINTF
    assert {n for n in LIB["functions"]} <= symbols and "quadcbf_qp" in symbols
    text, data, bss = map(int, subprocess.run(
        ["arm-none-eabi-size", str(image)], capture_output=True, text=True,
        check=True).stdout.splitlines()[1].split()[:3])
    assert text > 0 and bss > 0
    # and the check bites: the same link without the malloc/free wrap pulls newlib's heap in
    cpu = "-mcpu=cortex-m7 -mthumb -mfpu=fpv5-d16 -mfloat-abi=hard".split()
    objects = list((build / "CMakeFiles").rglob("freestanding.c.obj"))
    unwrapped = subprocess.run(
        ["arm-none-eabi-gcc", *cpu, "--specs=nosys.specs", "-nostartfiles",
         "-Wl,--gc-sections", "-Wl,--entry=main", str(copied / library.NO_HEAP_SCRIPT),
         *map(str, objects), str(archive), "-lm", "-o", str(tmp_path / "unwrapped.elf")],
        capture_output=True, text=True)
    assert unwrapped.returncode != 0
    assert "pulls in the C library's heap or printf" in unwrapped.stderr


@needs_arm
def test_cortex_m_images_link_the_flight_archive(tmp_path):
    """The harness's images take the flight C from generated/ as an archive, sized for one
    MPC's QP when asked (the config header's per-function sizes, by name)."""
    archive = flight_archive(TARGETS["cortex-m7"], GENERATED, tmp_path / "flight.a",
                             qp_for="quadcbf_mpc_dc")
    members = subprocess.run(["arm-none-eabi-ar", "t", str(archive)], capture_output=True,
                             text=True, check=True).stdout.split()
    assert len(members) == len(flight_sources(MANIFEST))
