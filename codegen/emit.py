"""Writes generated/: one C file and header per function, the flight library around them
(codegen/library.py: the hand-written C of codegen/flight/, DAQP in daqp/, quadcbf_config.h,
CMakeLists.txt, cmake/, example/), the MAVLink dialect (mavlink/), manifest.json, and the
package's __init__.py.

Output is byte-reproducible: pinned CasADi, no timestamps (mavgen's build date is pinned
in codegen.dialect), no absolute paths, sorted JSON.
Files are generated into a temporary folder first and only then moved into place, so a
failed generation leaves the previous generated/ intact.
"""

from __future__ import annotations

import filecmp
import hashlib
import json
import shutil
import tempfile
from pathlib import Path

import casadi as ca

from codegen import dialect, library, onboard
from codegen.params import DEFAULT, Parameters
from codegen.problems import controllers, specs

MANIFEST = "manifest.json"
# generated/ is a package, so that a wheel ships it beside harness and firmware_sim and the
# import system finds it wherever quadcbf is installed (harness.generated.GENERATED).
PACKAGE_INIT = '''"""C and MAVLink dialect written by `quadcbf generate`: never edit by hand.

The flight library (CMakeLists.txt, docs/flight-library.md) builds from this folder alone.
manifest.json lists and hashes every file; harness.generated checks them before use.
"""
'''


def _sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _files(folder: Path) -> list[str]:
    """Every file under folder, less Python's bytecode caches (written by importing)."""
    return sorted(p.relative_to(folder).as_posix() for p in folder.rglob("*")
                  if p.is_file() and "__pycache__" not in p.parts)


def _signal(s) -> dict:
    """A signal in the manifest: its fields, and its columns when it is a matrix."""
    return {"name": s.name, "fields": list(s.fields)} | (
        {"columns": s.columns} if s.columns > 1 else {})


def _write_all(folder: Path, params: Parameters) -> None:
    opts = {"with_header": True, "casadi_int": params.codegen.casadi_int,
            "casadi_real": params.codegen.casadi_real}
    functions, flight = {}, []
    for spec in specs(params):
        fn = spec.function
        name = fn.name()
        sparse = [fn.name_in(i) for i in range(fn.n_in()) if not fn.sparsity_in(i).is_dense()]
        sparse += [fn.name_out(i) for i in range(fn.n_out()) if not fn.sparsity_out(i).is_dense()]
        if sparse:  # the harness and the Cortex-M driver read every buffer as dense
            raise ValueError(f"{name}: signal(s) {', '.join(sparse)} not dense; densify them")
        # The SQP MPCs keep their SX functions' registers in the work array, where CasADi
        # reserves room for them in any case and the QP step reuses it, not as locals on
        # the stack too (less stack on the M7). The closed form keeps locals: in the work
        # array it took more M7 instructions (`quadcbf profile --target cortex-m7` writes
        # each image's stack and instructions into results/profile.md).
        cg = ca.CodeGenerator(f"{name}.c", {**opts, "avoid_stack": "qp" in spec.baked})
        cg.add(fn)
        cg.generate(str(folder) + "/")
        if spec.glue:
            with open(folder / f"{name}.c", "a") as source:
                source.write(spec.glue)
        functions[name] = {
            "source": f"{name}.c", "header": f"{name}.h",
            "inputs": [_signal(s) for s in spec.inputs],
            "outputs": [_signal(s) for s in spec.outputs],
            "work": {"sz_arg": fn.sz_arg(), "sz_res": fn.sz_res(),
                     "sz_iw": fn.sz_iw(), "sz_w": fn.sz_w()},
            "baked": spec.baked,
        }
        if spec.flight:
            flight.append(name)
    generated = {f for m in functions.values() for f in (m["source"], m["header"])}
    copied = library.copy_sources(folder, generated)
    models = onboard.write(folder, params, functions)
    flight_library = library.write(folder, params, functions, flight, controllers(params),
                                   copied, models)
    dialect.generate(folder)
    (folder / "__init__.py").write_text(PACKAGE_INIT)
    manifest = {
        "casadi_version": ca.__version__,
        "codegen_options": opts,
        "parameters": params.to_dict(),
        "parameter_hash": params.digest(),
        "functions": functions,
        "controllers": controllers(params),
        "flight_library": flight_library,
        "files": {name: _sha256(folder / name) for name in _files(folder)},
    }
    (folder / MANIFEST).write_text(json.dumps(manifest, indent=2, sort_keys=True) + "\n")


def generate(out_dir: Path, params: Parameters = DEFAULT) -> Path:
    """Regenerate every function into out_dir, replacing what was there.

    out_dir is a new or empty folder, or an earlier generation (it has a manifest.json):
    a generation replaces a folder's whole content, so it refuses any other folder.
    """
    out_dir = Path(out_dir)
    if out_dir.exists() and not out_dir.is_dir():
        raise ValueError(f"{out_dir} is not a folder")
    if out_dir.is_dir() and any(out_dir.iterdir()) and not (out_dir / MANIFEST).is_file():
        raise ValueError(f"{out_dir} is neither empty nor an earlier generation (no "
                         f"{MANIFEST}): refusing to replace what is in it")
    out_dir.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(dir=out_dir.parent) as tmp:
        _write_all(Path(tmp), params)
        for old in out_dir.iterdir():
            if not (Path(tmp) / old.name).exists():
                shutil.rmtree(old) if old.is_dir() else old.unlink()
        for new in sorted(Path(tmp).iterdir()):
            target = out_dir / new.name
            if target.is_dir():
                shutil.rmtree(target)
            shutil.move(str(new), target)
    return out_dir / MANIFEST


def drift(out_dir: Path, params: Parameters = DEFAULT) -> list[str]:
    """Files that differ between out_dir and a fresh generation (empty when in sync)."""
    out_dir = Path(out_dir)
    with tempfile.TemporaryDirectory() as tmp:
        _write_all(Path(tmp), params)
        fresh = set(_files(Path(tmp)))
        have = set(_files(out_dir)) if out_dir.is_dir() else set()
        differ = sorted(fresh ^ have)
        differ += sorted(n for n in fresh & have
                         if not filecmp.cmp(Path(tmp) / n, out_dir / n, shallow=False))
    return differ
