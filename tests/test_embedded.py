"""The generated controllers, and the closed forms' whole onboard step, built for and run on
emulated flight-controller cores (needs Debian's gcc-arm-none-eabi, libnewlib-arm-none-eabi
and qemu-system-arm; .ci/run installs them). A few recorded inputs each, and short recorded
sequences of the onboard step: the MPC image takes about a minute to compile once."""

import subprocess

import numpy as np
import pytest

from harness import embedded, onboard
from harness.controllers import NMPC, ClosedFormCBF
from harness.profile import recorded_inputs

pytestmark = pytest.mark.skipif(embedded.missing_tools() is not None,
                                reason=str(embedded.missing_tools()))

# newlib's sin/cos/atan2 differ from glibc's in the last bit on some arguments (3–20 % of
# them, measured): an output may differ from the host's by that rounding, amplified by
# the solver, and by nothing else.
LAST_BIT = {"closed form": 1e-12, "mpc": 1e-9}


@pytest.mark.parametrize("target", ["cortex-m7", "cortex-m4f"])
def test_closed_form_runs_on_the_emulator_as_on_the_host(target):
    ctrl = ClosedFormCBF("cbf-eb", 2)
    rows = recorded_inputs("static-2d", "cbf-eb", samples=8)
    e = embedded.measure(ctrl.fn.name, target, rows, ctrl.period_s, ctrl.fn)
    assert "failed" not in e, e.get("failed")
    assert e["scope"] == "function"
    # stack: the work vector of the filter over all active barriers, about 5 KB (3 KB before)
    assert e["samples"] == 8 and e["bss_B"] < 1024 and 0 < e["stack_B"] < 8192
    assert e["max_abs_diff"] <= LAST_BIT["closed form"]
    i = e["instructions"]
    assert 500 < i["median"] <= i["p99"] <= i["max"]
    assert e["implied_s"]["1ipc"]["max"] == pytest.approx(2 * e["implied_s"]["2ipc"]["max"])
    assert e["implied_s"]["1ipc"]["margin_s"] == pytest.approx(
        ctrl.period_s - i["max"] / embedded.TARGETS[target].clock_hz)


def test_mpc_rti_runs_on_the_cortex_m7_as_on_the_host():
    ctrl = NMPC("mpc-dc", 2, solver="rti")  # the smaller MPC: about a minute to compile
    rows = recorded_inputs("moving-2d", "mpc-dc", samples=4, solver="rti")
    e = embedded.measure(ctrl.fn.name, "cortex-m7", rows, ctrl.period_s, ctrl.fn)
    assert "failed" not in e, e.get("failed")
    assert e["max_abs_diff"] <= LAST_BIT["mpc"]
    assert 0 < e["qp_workspace_B"] < e["bss_B"]  # DAQP ran, on its static workspace
    assert e["instructions"]["median"] > 1e5
    assert e["ram_B"] == e["data_B"] + e["bss_B"] + e["stack_B"]
    assert e["overruns"] == []  # an RTI step is far inside the 100 ms period


def test_the_mpc_onboard_step_runs_on_the_cortex_m7_as_on_the_host():
    """The MPCs' whole onboard step (quadcbf_mpc_step.c with the wall detour and the
    ranking, over the generated RTI, the QP step and DAQP) flies a recorded flight's steps
    in order on the M7 as the host step does: the same fallbacks and statuses, inputs to
    the last bits' rounding; its scratch shared by the detour and the solver (one block,
    not two), no heap."""
    e = embedded.measure_step("mpc-dc", "rti", "static-2d")
    assert "failed" not in e, e.get("failed")
    assert e["samples"] == 240 and e["max_abs_diff"] <= LAST_BIT["mpc"]
    assert e["counters"]["fallback_least_violation"] > 0  # the chain ran in C on the host
    assert 0 < e["qp_workspace_B"] < e["bss_B"] < e["qp_workspace_B"] + 50_000
    assert e["instructions"]["median"] > 1e5
    assert e["implied_s"]["1ipc"]["margin_s"] > 0


def test_an_image_that_calls_malloc_does_not_link(tmp_path):
    src = tmp_path / "uses_heap.c"
    src.write_text("#include <stdlib.h>\nint main(void) { return malloc(8) != 0; }\n")
    target = embedded.TARGETS["cortex-m7"]
    obj = embedded._cached_object(src, (*embedded.COMMON_FLAGS, *target.cpu_flags), ())
    with pytest.raises(subprocess.CalledProcessError) as err:
        embedded.link_image(target, [obj], tmp_path / "image.elf")
    assert "the image pulls in the C library's heap or printf" in err.value.stderr


def test_a_faulting_image_is_reported_with_its_input(tmp_path):
    """A call that faults is reported as failed at that input, never as a time."""
    src = tmp_path / "faults.c"
    src.write_text('__attribute__((noinline)) void quadcbf_mark(void) { __asm__ volatile(""); }\n'
                   "int main(void) { quadcbf_mark(); __builtin_trap(); }\n")  # UsageFault
    target = embedded.TARGETS["cortex-m7"]
    obj = embedded._cached_object(src, (*embedded.COMMON_FLAGS, *target.cpu_flags), ())
    embedded.link_image(target, [obj], tmp_path / "image.elf")
    with pytest.raises(embedded.ImageFailed) as err:
        embedded.run_image(tmp_path / "image.elf", target, np.zeros((3, 2)), 1)
    assert err.value.sample == 0 and "fault" in str(err.value)


# The onboard step's outputs against the host build's on the same sequence: newlib's
# sin/cos/atan2 (the filter's attitude cascade, the held point's sample rotation) round
# differently from glibc's, and nothing else differs.
ONBOARD_REL = 1e-9


def short_crowd(dim: int) -> onboard.Scenario:
    """The most obstacles the step takes (ranked at every step), the reference held inside
    their keep-outs within its first 1.5 s, a third of a second flown after: a hold's
    first step, ranked steps and (2D) detour windows in under 2,000 steps."""
    return onboard.held_inside(onboard.crowded(dim), f"short-crowd-{dim}d", within=(0.3, 1.5),
                               after_s=0.3)


@pytest.mark.parametrize("key", ["cbf-eb/2d", "cbf-eb/3d"])
def test_the_onboard_step_runs_on_the_cortex_m7_as_on_the_host(key):
    """The whole step over a recorded sequence, in order through one state: every output
    and counter as the host build's, its held point decided at the hold's first step as in
    flight, no step faulting or refused."""
    name, dim = key.split("/")[0], int(key[-2])
    seq, flown_u = onboard.record(short_crowd(dim), name, "test")
    e = onboard.measure(key, "cortex-m7", sequences=[seq])
    assert "failed" not in e, e.get("failed")
    assert e["scope"] == "onboard" and e["mode"] == "onboard"
    assert e["obstacles_max"] == 32 and e["sequences"][0]["obstacles"] == 32
    assert e["samples"] == len(seq.inputs) == e["most_obstacles"]["samples"]
    assert e["max_rel_diff"] <= ONBOARD_REL and e["integer_mismatches"] == 0
    # the held point was searched once, at the hold's first step; 2D: detour windows
    assert e["hold_first_step"]["instructions"]["samples"] == 1
    assert (e["by_kind"]["detour_window"]["samples"] > 0) == (dim == 2)
    i = e["instructions"]
    assert 0 < i["median"] <= i["p99"] <= i["max"] == max(
        k["max"] for k in e["by_kind"].values() if k["samples"])
    slowest = e["slowest"]["hold_first_step"]
    assert slowest["instructions"] == e["hold_first_step"]["instructions"]["max"]
    assert sum(f["instructions"] for f in slowest["functions"]) == slowest["instructions"]
    # the state (the caller's: .bss here) holds the obstacles of a hold and the slot rows
    assert e["state_B"] > 32 * 80 and e["bss_B"] >= e["state_B"] and 0 < e["stack_B"] < 16384
    assert e["text_B"] > 0 and e["harness_text_B"] > 0
    assert [t["what"] for t in e["targets"]] == ["a step with the most obstacles"] * (
        3 if dim == 2 else 1) + ["a hold's first step"]
    # the host's replay is the flight the step flew (the plant inputs, bit for bit)
    host = embedded.host_replay(embedded.CBF_STEP, *onboard._model(key), seq,
                                embedded.step_leaves(embedded.CBF_STEP,
                                                     onboard._model(key)[0])[1])
    np.testing.assert_array_equal(host[:, :flown_u.shape[1]], flown_u)


def test_the_onboard_image_links_without_the_heap_or_printf(tmp_path):
    ffi, _, _ = onboard._model("cbf-eb/2d")
    elf = tmp_path / "step.elf"
    embedded.build_onboard_image(embedded.CBF_STEP, "quadcbf_cbf_eb2d", ffi,
                              embedded.TARGETS["cortex-m7"], elf)
    symbols = set(subprocess.run(["arm-none-eabi-nm", elf], capture_output=True, text=True,
                                 check=True).stdout.split())
    assert "quadcbf_cbf_step" in symbols and "quadcbf_wall_detour" in symbols
    assert not symbols & {"malloc", "_malloc_r", "free", "_free_r", "_sbrk_r", "printf",
                          "_printf_r", "_vfprintf_r"}
