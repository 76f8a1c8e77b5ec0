"""The generated controllers built for and run on emulated flight-controller cores (needs
Debian's gcc-arm-none-eabi, libnewlib-arm-none-eabi and qemu-system-arm; .ci/run installs
them). A few recorded inputs each: the MPC image takes about a minute to compile once."""

import subprocess

import numpy as np
import pytest

from harness import embedded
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
