"""Load generated/: check it against its manifest, build it with cffi, wrap each function.

The core group builds the flight library's C from generated/ itself: the generated
functions, the hand-written flight C (the QP step, qp_daqp.c) and DAQP (generated/daqp/),
sized by generated/quadcbf_config.h. The build is cached outside the source tree, keyed by
the manifest's hashes of what it compiles, the harness C sources and the compiler flags, so
unchanged code is reused and a regeneration triggers exactly one rebuild.
"""

from __future__ import annotations

import hashlib
import importlib.machinery
import importlib.util
import json
import os
import re
import shutil
import sys
import tempfile
from functools import cache
from pathlib import Path

import cffi
import numpy as np



def _locate() -> Path | None:
    """Where the `generated` package is: the checkout, an editable install or a wheel's
    site-packages. The one place that says where generated/ is; None if it is missing."""
    spec = importlib.util.find_spec("generated")
    return Path(spec.origin).parent if spec is not None and spec.origin else None


GENERATED = _locate()
CSRC = Path(__file__).resolve().parent / "csrc"  # harness-only C: the timing loops
# The flight library's headers whose declarations the core group gives Python (cffi):
# plain prototypes after a leading comment. Every other flight source is compiled and
# linked in all the same (manifest.json: flight_library), only not callable from Python.
# The flight headers cffi is given, in the order their declarations depend on each other
FLIGHT_CDEF = ("qp_daqp.h", "quadcbf_config.h", "quadcbf_model.h", "quadcbf_controllers.h",
               "quadcbf_onboard.h", "quadcbf_detour.h", "quadcbf_cbf_step.h",
               "quadcbf_mpc_step.h")
CFLAGS = ("-O2", "-std=c11")
# -fPIC keeps calls to CasADi's file-global helpers (casadi_fmax, casadi_copy, …) behind the
# PLT, where a shared object may interpose them; -fno-semantic-interposition lets GCC inline
# them again. Neither it nor the flags below relaxes IEEE semantics (no -ffast-math;
# -std=c11 contracts no multiply-adds): the results are bit-identical to -O2's.
NO_INTERPOSITION = ("-fno-semantic-interposition",)
# The core group (the MPCs and their QP step and DAQP, the closed forms) with these flags
# after CFLAGS: loops unrolled, less C-loop time on an MPC's RTI step than -O2 alone (-O3
# gained less, -march=native lost), and less again with the helpers inlined (`quadcbf
# profile` writes the C-loop times into results/profile.md).
CORE_CFLAGS = ("-funroll-loops", *NO_INTERPOSITION)
# The fast offline paths (codegen.loop) build apart, with these flags after CFLAGS: a 3D
# closed-loop flight's C takes less time than at -O2 (`python -m harness.bench_campaign`
# prints a flight's time).
LOOP_CFLAGS = ("-O3", *NO_INTERPOSITION)


def _casadi_dir() -> Path:
    """Where the casadi wheel keeps the IPOPT library and its headers."""
    spec = importlib.util.find_spec("casadi")
    if spec is None or not spec.submodule_search_locations:
        raise GeneratedCodeError("casadi is not installed: the IPOPT references link its "
                                 "libraries")
    return Path(spec.submodule_search_locations[0])


def group_of(meta: dict) -> str:
    """Link group: functions that need nothing, or DAQP (under the heap-free QP step of
    generated/qp_daqp.c, both compiled from generated/), go in "core"; those that link
    IPOPT, whose allocations stay on the heap, in "ipopt"; the fast offline paths
    (codegen.loop: many physics periods per call) in "loop", built with LOOP_CFLAGS."""
    if "ipopt" in meta["baked"].get("links", []):
        return "ipopt"
    return "loop" if "periods" in meta["baked"] else "core"


def group_cflags(group: str) -> tuple[str, ...]:
    return CFLAGS + {"core": CORE_CFLAGS, "loop": LOOP_CFLAGS}.get(group, ())


_SZ_DEFINE = re.compile(r"#define \w+_SZ_(ARG|RES|IW|W) \d+$")


class GeneratedCodeError(RuntimeError):
    """generated/ is missing, edited by hand, or out of step with its manifest."""


def cache_dir() -> Path:
    base = os.environ.get("QUADCBF_CACHE") or os.environ.get("XDG_CACHE_HOME")
    return Path(base or Path.home() / ".cache") / "quadcbf"


@cache
def load_manifest(folder: Path | None = GENERATED) -> dict:
    """manifest.json of `folder`, after checking every file against its hash (once)."""
    if folder is None:
        raise GeneratedCodeError("the generated package is not installed: run "
                                 "`quadcbf generate --out generated` in the checkout")
    path = folder / "manifest.json"
    if not path.is_file():
        raise GeneratedCodeError(f"{path} not found: run `quadcbf generate`")
    manifest = json.loads(path.read_text())
    for name, digest in manifest["files"].items():
        f = folder / name
        if not f.is_file() or hashlib.sha256(f.read_bytes()).hexdigest() != digest:
            raise GeneratedCodeError(
                f"{f} does not match manifest.json (edited by hand?): run `quadcbf generate`")
    return manifest


def cdef_from_header(text: str, real: str, integer: str) -> str:
    """The cffi declarations of a CasADi header: its prototypes and _SZ_* constants."""
    keep = []
    for line in text.splitlines():
        s = line.strip()
        if _SZ_DEFINE.match(s) or (s and not s.startswith(("#", "/*", "*", "}", "extern"))):
            keep.append(s)
    text = "\n".join(keep)
    return re.sub(r"\bcasadi_int\b", integer, re.sub(r"\bcasadi_real\b", real, text))


def _plain_declarations(text: str) -> str:
    """A hand-written header's declarations for cffi: after its leading comment, no
    preprocessor directives."""
    body = text.split("*/", 1)[1]
    return "\n".join(ln for ln in body.splitlines() if not ln.startswith("#"))


def flight_sources(manifest: dict) -> list[str]:
    """The flight library's C that the core group compiles beside its generated functions:
    the hand-written flight C and DAQP (manifest.json: flight_library.sources)."""
    src = manifest["flight_library"]["sources"]
    return src["models"] + src["flight"] + src["daqp"]


def _flight_files(manifest: dict) -> list[str]:
    """Every file of generated/ the core group's build reads besides its functions' own:
    the flight C and DAQP, their headers and quadcbf_config.h."""
    lib = manifest["flight_library"]
    return sorted({*flight_sources(manifest),
                   *(h for kind in ("models", "flight", "daqp", "config")
                     for h in lib["headers"][kind])})


def _build(folder: Path, manifest: dict, group: str, key: str) -> Path:
    opts = manifest["codegen_options"]
    names = sorted(n for n, m in manifest["functions"].items() if group_of(m) == group)
    headers = [manifest["functions"][n]["header"] for n in names]
    sources = [str(folder / manifest["functions"][n]["source"]) for n in names]
    ffi = cffi.FFI()
    for h in headers:
        ffi.cdef(cdef_from_header((folder / h).read_text(), opts["casadi_real"],
                                  opts["casadi_int"]))
    declared = []
    if group == "core":  # the flight library's own C, from generated/
        declared = list(FLIGHT_CDEF)
        ffi.cdef(flight_cdef(folder))
        sources += [str(folder / f) for f in flight_sources(manifest)]
    own = own_headers(group)  # the harness's C, which may use the flight library's types
    for h in own:  # declarations after the header's leading comment, no directives
        ffi.cdef(_plain_declarations((CSRC / h).read_text()))
    sources += [str(CSRC / h.replace(".h", ".c")) for h in own]
    include_dirs, link = [str(folder), str(CSRC)], {}
    if group == "ipopt":
        cas = _casadi_dir()
        include_dirs.append(str(cas / "include"))
        link = {"library_dirs": [str(cas)], "libraries": ["ipopt"],
                "runtime_library_dirs": [str(cas)]}
    module = f"_quadcbf_{key}"
    ffi.set_source(module, "".join(f'#include "{h}"\n' for h in headers + declared + own),
                   sources=sources, include_dirs=include_dirs,
                   extra_compile_args=list(group_cflags(group)), **link)
    target = cache_dir() / key
    target.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(dir=target.parent) as tmp:
        built = Path(ffi.compile(tmpdir=tmp))
        staged = Path(tmp) / "out"
        staged.mkdir()
        shutil.copy2(built, staged / built.name)
        try:
            staged.rename(target)  # atomic: a concurrent build of the same key may win
        except OSError:
            if not target.is_dir():
                raise
    return next(target.glob(f"{module}*.so"))


_COMMENT = re.compile(r"/\*.*?\*/", re.S)
_CPLUSPLUS = re.compile(r"#ifdef __cplusplus\n.*?#endif", re.S)  # extern "C" { and its }
# an object-like macro of an integer expression (no decimal point, no exponent)
_INT_DEFINE = re.compile(r"#define (QUADCBF_[A-Z0-9_]+) ([0-9A-Z_ ()*+/-]+u?)\s*$")
_SIZED = re.compile(r"\[[A-Z_][A-Z0-9_ *]*\]")


def flight_cdef(folder: Path) -> str:
    """cffi's declarations of the flight headers (FLIGHT_CDEF, in order): no comments
    or directives but each integer constant once, and arrays sized by a macro left to the
    compiler (``[...]``)."""
    lines, defined = [], set()
    for header in FLIGHT_CDEF:
        text = _CPLUSPLUS.sub("", _COMMENT.sub("", (folder / header).read_text()))
        for ln in text.splitlines():
            if (d := _INT_DEFINE.match(ln)) is not None:
                if d[1] not in defined:  # the compiler's value
                    lines.append(f"#define {d[1]} ...")
                    defined.add(d[1])
            elif not ln.lstrip().startswith("#"):
                lines.append(ln)
    return _SIZED.sub("[...]", "\n".join(lines))


def own_headers(group: str) -> list[str]:
    """The harness C a link group compiles (csrc/<name>.h and its .c)."""
    return ["timing.h"] + (["closed_loop.h", "onboard_timing.h"] if group == "core" else [])


def build_key(folder: Path | None = GENERATED, group: str = "core") -> str:
    """The build cache's key of one link group: the hashes of every generated file the
    group compiles or includes (its functions' sources and headers; for core also the
    flight C, DAQP, their headers and quadcbf_config.h, which sizes the QP workspace), the
    code-generation options, the harness C, the flags, the interpreter, and for ipopt the
    casadi install linked against (its rpath names it, so a build from another venv would
    not load). Not the folder: a checkout and a wheel of the same code, in any venv, share
    one core (and one loop) build."""
    manifest = load_manifest(folder)
    h = hashlib.sha256(group.encode())
    for name, meta in sorted(manifest["functions"].items()):
        if group_of(meta) == group:
            h.update(" ".join(manifest["files"][meta[k]] for k in ("source", "header")).encode())
    if group == "core":  # by name and content: a file renamed is compiled anew
        h.update(" ".join(f"{f}={manifest['files'][f]}" for f in _flight_files(manifest))
                 .encode())
        h.update(" ".join(FLIGHT_CDEF).encode())
    h.update(json.dumps(manifest["codegen_options"], sort_keys=True).encode())
    for header in own_headers(group):  # what the build compiles, not whatever is beside it
        h.update((CSRC / header).read_bytes() + (CSRC / header.replace(".h", ".c")).read_bytes())
    h.update(" ".join(group_cflags(group)).encode() + cffi.__version__.encode()
             + sys.version.encode())
    if group == "ipopt":  # ipopt's rpath names the install; the others link nothing of it
        h.update(str(_casadi_dir()).encode())
    return h.hexdigest()[:20]


@cache
def library(folder: Path | None = GENERATED, group: str = "core"):
    """(ffi, lib, manifest) of one link group of generated/, built on first use and cached
    under build_key."""
    manifest = load_manifest(folder)
    key = build_key(folder, group)
    found = list((cache_dir() / key).glob(f"_quadcbf_{key}*.so"))
    path = found[0] if found else _build(folder, manifest, group, key)
    loader = importlib.machinery.ExtensionFileLoader(f"_quadcbf_{key}", str(path))
    spec = importlib.util.spec_from_file_location(f"_quadcbf_{key}", path, loader=loader)
    mod = importlib.util.module_from_spec(spec)
    loader.exec_module(mod)
    return mod.ffi, mod.lib, manifest


class CompiledFunction:
    """One generated function with preallocated input, output and work buffers.

    Fill ``inputs[name]`` in place, call :meth:`call`, read ``outputs[name]``: no
    allocation per call. :meth:`evaluate` is the convenient, allocating form.
    """

    def __init__(self, name: str, folder: Path = GENERATED):
        manifest = load_manifest(folder)
        if name not in manifest["functions"]:
            raise KeyError(f"no generated function {name!r}; have {sorted(manifest['functions'])}")
        meta = manifest["functions"][name]
        self.ffi, lib, _ = library(folder, group_of(meta))
        self.name, self.meta = name, meta
        signals = meta["inputs"] + meta["outputs"]
        self.fields = {s["name"]: tuple(s["fields"]) for s in signals}
        # A matrix signal (codegen.layout.Signal.columns) is column-major in C: its flat
        # buffer viewed as (columns, fields) has one row per column (see :meth:`rows`).
        self.columns = {s["name"]: s.get("columns", 1) for s in signals}
        size = {s["name"]: len(s["fields"]) * s.get("columns", 1) for s in signals}
        self.inputs = {s["name"]: np.zeros(size[s["name"]]) for s in meta["inputs"]}
        self.outputs = {s["name"]: np.zeros(size[s["name"]]) for s in meta["outputs"]}
        work = meta["work"]
        ffi = self.ffi
        self._fn = getattr(lib, name)
        self._arg = ffi.new("const double*[]", max(work["sz_arg"], 1))
        self._res = ffi.new("double*[]", max(work["sz_res"], 1))
        self._iw = ffi.new("int[]", max(work["sz_iw"], 1))
        self._w = ffi.new("double[]", max(work["sz_w"], 1))
        # Where each signal's pointer sits: (the argument or result array, its index)
        self._slot = ({k: (self._arg, i) for i, k in enumerate(self.inputs)}
                      | {k: (self._res, i) for i, k in enumerate(self.outputs)})
        self._size = size
        self._bind_inputs()
        for i, r in enumerate(self.outputs.values()):
            self._res[i] = ffi.cast("double*", ffi.from_buffer(r))
        self.lib = lib

    def rows(self, name: str) -> np.ndarray:
        """Input or output `name` as a (columns, fields) view: row k is column k."""
        buf = self.inputs[name] if name in self.inputs else self.outputs[name]
        return buf.reshape(self.columns[name], len(self.fields[name]))

    def _bind_inputs(self) -> None:
        """Point the function's argument array at the input buffers."""
        for i, a in enumerate(self.inputs.values()):
            self._arg[i] = self.ffi.cast("double*", self.ffi.from_buffer(a))

    def call(self) -> None:
        if self._fn(self._arg, self._res, self._iw, self._w, 0):
            raise RuntimeError(f"{self.name} returned a non-zero status")

    def call_on(self, arrays: dict[str, np.ndarray]) -> None:
        """One call that reads and writes `arrays` (by signal name) in place of the own
        buffers, with no copy in or out; the other signals use the own buffers. Each array
        is C-contiguous float64 of the signal's size: a block of rows of a larger array
        will do. The own buffers are bound again after the call."""
        ffi = self.ffi
        for k, a in arrays.items():
            if k not in self._size:
                raise KeyError(f"{self.name} has no signal {k!r}; has {sorted(self._size)}")
            if not (isinstance(a, np.ndarray) and a.dtype == np.float64
                    and a.flags.c_contiguous and a.size == self._size[k]):
                raise ValueError(f"{self.name}.{k}: needs a C-contiguous float64 array of "
                                 f"{self._size[k]} elements")
        try:
            for k, a in arrays.items():
                ptrs, i = self._slot[k]
                ptrs[i] = ffi.cast("double*", ffi.from_buffer(
                    a, require_writable=k in self.outputs))
            self.call()
        finally:
            for k in arrays:
                ptrs, i = self._slot[k]
                own = self.inputs.get(k, self.outputs.get(k))
                ptrs[i] = ffi.cast("double*", ffi.from_buffer(own))

    def evaluate(self, **inputs) -> dict[str, np.ndarray]:
        for k, v in inputs.items():
            self.inputs[k][:] = v
        self.call()
        return {k: v.copy() for k, v in self.outputs.items()}

    def time_in_c(self, samples: dict[str, np.ndarray], repeat: int) -> np.ndarray:
        """Mean ns per call on each recorded sample, timed by the C loop in csrc/timing.c.

        samples[name] has shape (n_samples, size) for every input of the function.
        """
        ffi, names = self.ffi, list(self.inputs)
        n = len(samples[names[0]])
        rows = [np.ascontiguousarray(samples[k], dtype=float) for k in names]
        argv = ffi.new("const double*[]", n * len(names))
        for s in range(n):
            for i, r in enumerate(rows):
                argv[s * len(names) + i] = ffi.cast("double*", ffi.from_buffer(r[s]))
        ns = np.zeros(n)
        status = self.lib.quadcbf_time_calls(
            ffi.cast("quadcbf_casadi_fn", self._fn), len(names), argv, n, repeat, self._arg,
            self._res, self._iw, self._w, ffi.cast("double*", ffi.from_buffer(ns)))
        self._bind_inputs()  # the timing loop pointed them at the recorded samples
        if status:
            raise RuntimeError(f"{self.name} returned a non-zero status in the timing loop")
        return ns
