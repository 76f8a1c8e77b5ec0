"""Embedded build of the generated controllers (needs Debian's gcc-arm-none-eabi)."""

import pytest

from harness import embedded

pytestmark = pytest.mark.skipif(not embedded.m4_toolchain(),
                                reason="arm-none-eabi-gcc not installed")


@pytest.mark.parametrize("name", ["quadcbf_cbf2d", "quadcbf_cbf3d", "quadcbf_plant2d_att"])
def test_closed_form_builds_for_cortex_m4f_without_heap_or_static_state(name):
    f = embedded.build_figures(name)
    assert f["cortex_m4f"]["data"] == 0 and f["cortex_m4f"]["bss"] == 0
    assert f["cortex_m4f_link"]["malloc_in_image"] is False


def test_malloc_detection_sees_a_malloc(tmp_path):
    src = tmp_path / "uses_heap.c"
    src.write_text("#include <stdlib.h>\nint main(void) { return malloc(8) != 0; }\n")
    embedded.link_m4([src], tmp_path / "image.elf", tmp_path)
    assert embedded.image_has_malloc(tmp_path / "image.elf")
