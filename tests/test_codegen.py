"""generated/ is reproducible, matches its manifest, and computes what CasADi computes."""

import getpass
import json
import math
import os
import re
import shutil
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from codegen import fixed_order
from codegen.emit import drift
from codegen.layout import boundary_axis_fields, cbf_param_fields, obstacle_slot_fields
from codegen.params import DEFAULT
from codegen.problems import controllers
from harness.generated import GENERATED, CompiledFunction, GeneratedCodeError, load_manifest

N_RANDOM = 1000
REL_TOL = 1e-12


def test_generated_is_in_sync_with_codegen():
    assert drift(GENERATED) == [], "run `quadcbf generate` and commit generated/"


def test_generation_does_not_depend_on_day_zone_user_or_folder(monkeypatch, tmp_path):
    """Regenerated on another day (in July 2031), in a zone 14 h ahead of UTC,
    as another user, from another working folder: no drift. drift() itself generates into
    a fresh temporary folder."""
    real_localtime, real_strftime = time.localtime, time.strftime
    fake_now = time.mktime((2031, 7, 4, 23, 30, 0, 0, 0, -1))
    monkeypatch.setattr(time, "time", lambda: fake_now)
    monkeypatch.setattr(time, "time_ns", lambda: int(fake_now * 1e9))
    monkeypatch.setattr(time, "localtime", lambda t=None: real_localtime(
        fake_now if t is None else t))
    monkeypatch.setattr(time, "gmtime", lambda t=None: real_localtime(
        fake_now if t is None else t))
    monkeypatch.setattr(time, "strftime", lambda fmt, t=None: real_strftime(
        fmt, real_localtime(fake_now) if t is None else t))
    monkeypatch.setenv("TZ", "Pacific/Kiritimati")
    for var in ("USER", "LOGNAME"):
        monkeypatch.setenv(var, "someone-else")
    monkeypatch.setenv("HOME", str(tmp_path))
    monkeypatch.chdir(tmp_path)
    time.tzset()
    try:
        assert time.strftime("%b %Y") == "Jul 2031"  # the clock mavgen reads
        assert drift(GENERATED) == []
    finally:
        monkeypatch.undo()
        time.tzset()


def _blas_kernels() -> list[str]:
    """OpenBLAS kernels this CPU can run that compute differently from each other:
    Prescott (SSE3, every x86-64 CPU) and, where the CPU has AVX2, Haswell. A kernel the
    CPU lacks (SkylakeX without AVX-512) crashes instead of computing."""
    try:
        flags = Path("/proc/cpuinfo").read_text()
    except OSError:
        flags = ""
    return ["Prescott"] + (["Haswell"] if " avx2" in flags else [])


KERNEL_NAMES = {"Katmai": "Prescott"}  # what OpenBLAS reports when told Prescott
_GENERATE_UNDER_KERNEL = """
import json, numpy, threadpoolctl
from codegen.emit import drift
from harness.generated import GENERATED
blas = [i for i in threadpoolctl.threadpool_info() if i["internal_api"] == "openblas"]
print(json.dumps({"blas": blas, "drift": drift(GENERATED)}))
"""


@pytest.mark.parametrize("threads", [1, 2])
@pytest.mark.parametrize("kernel", _blas_kernels())
def test_generation_does_not_depend_on_the_blas_kernel_or_threads(kernel, threads):
    """Regenerated in a process whose numpy runs another OpenBLAS kernel and thread
    count: no drift (every baked number is computed in codegen.fixed_order's arithmetic).
    The process reports the kernel it ran, so the check cannot pass by not switching."""
    env = {**os.environ, "OPENBLAS_CORETYPE": kernel, "OPENBLAS_NUM_THREADS": str(threads)}
    out = subprocess.run([sys.executable, "-c", _GENERATE_UNDER_KERNEL], env=env,
                         capture_output=True, text=True, timeout=300, check=True)
    report = json.loads(out.stdout.strip().splitlines()[-1])
    ran = [(KERNEL_NAMES.get(b["architecture"], b["architecture"]), b["num_threads"])
           for b in report["blas"]]
    assert ran == [(kernel, threads)]
    assert report["drift"] == [], f"generated/ depends on the BLAS kernel ({kernel})"


def test_generated_names_no_date_host_user_or_checkout_path():
    date = re.compile(rb"(Mon|Tue|Wed|Thu|Fri|Sat|Sun) (Jan|Feb|Mar|Apr|May|Jun|Jul|Aug|Sep"
                      rb"|Oct|Nov|Dec) [0-3][0-9] 20[0-9]{2}|20[0-9]{2}-[01][0-9]-[0-3][0-9]")
    here = [str(GENERATED.parent), str(Path.home()), socket.gethostname(), getpass.getuser()]
    here = [w.encode() for w in here if len(w) >= 5]  # "root" is an English word too
    files = [f for f in GENERATED.rglob("*") if f.is_file() and "__pycache__" not in f.parts]
    assert len(files) == len(load_manifest()["files"]) + 1  # and manifest.json
    for f in sorted(files):
        text = f.read_bytes()
        assert not date.search(text), f"{f} carries a date"
        assert not [w for w in here if w in text], f"{f} names this machine, user or folder"


def test_manifest_describes_every_function(casadi_functions):
    manifest = load_manifest()
    assert manifest["parameter_hash"] == DEFAULT.digest()
    assert set(manifest["functions"]) == set(casadi_functions)
    for name, spec in casadi_functions.items():
        meta, fn = manifest["functions"][name], spec.function
        assert meta["work"] == {"sz_arg": fn.sz_arg(), "sz_res": fn.sz_res(),
                                "sz_iw": fn.sz_iw(), "sz_w": fn.sz_w()}
        assert [s["name"] for s in meta["inputs"]] == fn.name_in()
        for i, s in enumerate(meta["inputs"]):
            assert len(s["fields"]) == fn.size1_in(i)
            assert s.get("columns", 1) == fn.size2_in(i)
        for i, s in enumerate(meta["outputs"]):
            assert (len(s["fields"]), s.get("columns", 1)) == fn.size_out(i)


def test_hand_edited_generated_file_is_refused(tmp_path):
    folder = tmp_path / "generated"
    shutil.copytree(GENERATED, folder)
    src = folder / "quadcbf_cbf2d.c"
    src.write_text(src.read_text() + "/* hand edit */\n")
    with pytest.raises(GeneratedCodeError, match="does not match manifest"):
        load_manifest(folder)


def _random_inputs(name: str, fields: dict, rng) -> dict[str, np.ndarray]:
    """Physically plausible random inputs for one generated function, by field name."""
    dim = 3 if "3d" in name else 2
    base = controllers(DEFAULT)[f"cbf-eb/{dim}d"]["p"]
    semi_axes = np.array([base[a] for a in boundary_axis_fields(dim)])
    semi_axes *= np.sqrt(base["delta"])  # the position-only boundary: δ is a level of h1
    pos = [0, 2] if dim == 2 else [0, 1, 2]  # layout.state_fields
    out = {}
    for sig, names in fields.items():
        v = rng.uniform(-1, 1, len(names))
        if sig == "x":
            v[pos] *= 5  # positions [m]
        if sig == "obs":
            slot = len(obstacle_slot_fields(dim))
            v = v.reshape(-1, slot)
            # around the vehicle, within twice the boundary: the filter is active on many
            v[:, :dim] = out["x"][pos] + rng.uniform(-2, 2, (len(v), dim)) * semi_axes
            v[:, -2] = rng.uniform(0, 0.5, len(v))  # radius
            v[:, -1] = rng.integers(0, 2, len(v))  # active
            v = v.ravel()
        if sig == "p":
            v = np.array([base[f] for f in cbf_param_fields(dim)]) * rng.uniform(0.5, 1.5, len(v))
        if sig == "h":
            v = np.array([rng.uniform(0.5, 1.0) * 1e-6])
        if sig in ("setpoint", "u"):
            v[0] = rng.uniform(1, 6)  # thrust [N]
            if sig == "u":
                v[1:] *= 1e-3  # torques [N·m]
        if sig == "k_att":
            v = np.abs(v) * 50 + 1
        out[sig] = v
    return out


# Not the solvers (tests/test_mpc.py) nor the chunked loops over many periods
# (codegen.loop), compositions of these: tests/test_closed_loop.py flies them against the
# step path, bit for bit.
EXPLICIT = sorted(n for n, m in load_manifest()["functions"].items()
                  if not m["baked"].get("links") and "periods" not in m["baked"])


@pytest.mark.parametrize("name", EXPLICIT)
def test_generated_c_equals_casadi(name, casadi_functions):
    """≥ 1000 seeded random inputs: every output within 1e-12 relative (∞-norm)."""
    fn = CompiledFunction(name)
    ref = casadi_functions[name].function
    rng = np.random.default_rng(20261213)
    fields_in = {k: fn.fields[k] for k in fn.inputs}
    worst = 0.0
    for _ in range(N_RANDOM):
        args = _random_inputs(name, fields_in, rng)
        got = fn.evaluate(**args)
        want = ref.call({k: v for k, v in args.items()})
        for k, g in got.items():
            w = np.asarray(want[k]).ravel()
            scale = max(np.abs(w).max(), 1e-300)
            worst = max(worst, np.abs(g - w).max() / scale)
    assert worst <= REL_TOL, f"{name}: worst relative error {worst:.2e}"


def test_call_on_reads_and_writes_the_given_arrays_and_rebinds_its_own():
    """CompiledFunction.call_on: a call on rows of the caller's arrays gives what a call on
    the own buffers gives, writes nothing else, and leaves the own buffers bound; a wrong
    array is refused before the call."""
    fn = CompiledFunction("quadcbf_plant2d")
    x = np.random.default_rng(7).normal(size=(4, 6))
    want = [fn.evaluate(x=x[i], u=[1.2, 0.3], h=fn.meta["baked"]["h_default_s"])["x_next"]
            for i in range(2)]
    fn.outputs["x_next"][:] = 0.0
    states = np.zeros((3, 6))
    fn.call_on({"x": x[1], "x_next": states[2]})
    np.testing.assert_array_equal(states[2], want[1])
    assert not states[:2].any() and not fn.outputs["x_next"].any()
    fn.inputs["x"][:] = x[0]
    fn.call()  # on the own buffers again
    np.testing.assert_array_equal(fn.outputs["x_next"], want[0])
    np.testing.assert_array_equal(states[2], want[1])
    for bad in (x[1, :5], np.zeros((6, 2))[:, 0], x[1].astype(np.float32), x[1] + 0j):
        with pytest.raises(ValueError, match=r"quadcbf_plant2d\.x: needs a C-contiguous "
                                             r"float64 array of 6 elements"):
            fn.call_on({"x": bad, "x_next": states[0]})
    with pytest.raises(KeyError, match="has no signal 'y'"):
        fn.call_on({"y": x[0]})
    assert not states[:2].any()


@pytest.mark.parametrize("q", [1, 2, 3, 4, 5, 8])
def test_gauss_legendre_integrates_degree_2q_minus_1_exactly(q):
    nodes, weights = fixed_order.gauss_legendre(q)
    assert nodes == [-v for v in reversed(nodes)] and weights == weights[::-1]
    for degree in range(2 * q):
        exact = 0.0 if degree % 2 else 2 / (degree + 1)
        assert math.fsum(w * x**degree for x, w in zip(nodes, weights)) == pytest.approx(
            exact, rel=0, abs=1e-15)
    c, w = np.polynomial.legendre.leggauss(q)
    np.testing.assert_allclose(nodes, c, rtol=0, atol=4e-16)
    np.testing.assert_allclose(weights, w, rtol=0, atol=1e-15)


def test_fixed_order_algebra_agrees_with_lapack_and_refuses_what_it_cannot_do():
    rng = np.random.default_rng(1)
    G = rng.normal(size=(6, 6))
    S, B = G @ G.T + np.eye(6), rng.normal(size=(6, 2))
    C = np.asarray(fixed_order.cholesky(fixed_order.matrix(S)))
    np.testing.assert_allclose(C, np.linalg.cholesky(S), rtol=0, atol=1e-13)
    X = np.asarray(fixed_order.solve_spd(fixed_order.matrix(S), fixed_order.matrix(B)))
    np.testing.assert_allclose(X, np.linalg.solve(S, B), rtol=1e-12, atol=0)
    np.testing.assert_allclose(np.asarray(fixed_order.matmul(*map(fixed_order.matrix, (S, B)))),
                               S @ B, rtol=1e-14)
    with pytest.raises(ValueError, match="not positive definite"):
        fixed_order.cholesky(fixed_order.matrix(-S))
    with pytest.raises(ValueError, match="cannot multiply"):
        fixed_order.matmul(fixed_order.matrix(B), fixed_order.matrix(B))
    with pytest.raises(ValueError, match="one or more rows of one length"):
        fixed_order.matrix([[1.0], [1.0, 2.0]])
    with pytest.raises(ValueError, match="q ≥ 1"):
        fixed_order.gauss_legendre(0)
