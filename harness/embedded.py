"""Embedded build figures of the generated functions: object sizes on the host and, where
arm-none-eabi-gcc is installed (Debian gcc-arm-none-eabi), on a Cortex-M4F.

The M4 build is -Os, hard float, freestanding. A self-contained function (no linked
solver library) is also linked against newlib's nosys stubs with a one-line main, and the
image is searched for malloc: none may appear. The MPC solvers compile for the M4, but
their DAQP library ships only for the host in the casadi wheel, so they are not linked.
Note that casadi_real is double, which a Cortex-M4F's single-precision FPU emulates in
software.
"""

from __future__ import annotations

import shutil
import subprocess
import tempfile
from pathlib import Path

from harness.generated import GENERATED, _casadi_dir, load_manifest

M4_FLAGS = ("-Os", "-std=c11", "-mcpu=cortex-m4", "-mthumb", "-mfloat-abi=hard",
            "-mfpu=fpv4-sp-d16", "-ffreestanding", "-ffunction-sections", "-fdata-sections")
HOST_FLAGS = ("-Os", "-std=c11", "-ffunction-sections", "-fdata-sections")
_MAIN = "int main(void) {{ return {name}(0, 0, 0, 0, 0); }}\n"


def m4_toolchain() -> bool:
    return all(shutil.which(t) for t in ("arm-none-eabi-gcc", "arm-none-eabi-size",
                                         "arm-none-eabi-nm"))


def _sizes(size_tool: str, obj: Path) -> dict[str, int]:
    out = subprocess.run([size_tool, str(obj)], check=True, capture_output=True, text=True)
    text, data, bss = (int(v) for v in out.stdout.splitlines()[1].split()[:3])
    return {"text": text, "data": data, "bss": bss}


def _compile(cc: str, flags, source: Path, obj: Path, folder: Path) -> None:
    subprocess.run([cc, *flags, f"-I{folder}", f"-I{_casadi_dir() / 'include'}", "-c",
                    str(source), "-o", str(obj)], check=True, capture_output=True, text=True)


def image_has_malloc(elf: Path) -> bool:
    """Whether a linked image defines or calls malloc (newlib's malloc or _malloc_r)."""
    nm = subprocess.run(["arm-none-eabi-nm", str(elf)], check=True, capture_output=True,
                        text=True).stdout
    return any(ln.split()[-1] in ("malloc", "_malloc_r") for ln in nm.splitlines() if ln.strip())


def link_m4(sources: list[Path], elf: Path, include: Path) -> None:
    """Link C sources into a freestanding Cortex-M4F image with newlib's nosys stubs."""
    subprocess.run(["arm-none-eabi-gcc", *M4_FLAGS, "--specs=nosys.specs", "-Wl,--gc-sections",
                    f"-I{include}", *map(str, sources), "-lm", "-o", str(elf)],
                   check=True, capture_output=True, text=True)


def build_figures(name: str, folder: Path = GENERATED) -> dict:
    """Sizes of one generated function: host object, M4 object, M4 link check."""
    meta = load_manifest(folder)["functions"][name]
    source = folder / meta["source"]
    result: dict = {"links": meta["baked"].get("links", [])}
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        _compile("cc", HOST_FLAGS, source, tmp / "host.o", folder)
        result["host"] = _sizes("size", tmp / "host.o")
        if not m4_toolchain():
            result["cortex_m4f"] = "arm-none-eabi-gcc not installed"
            return result
        _compile("arm-none-eabi-gcc", M4_FLAGS, source, tmp / "m4.o", folder)
        result["cortex_m4f"] = _sizes("arm-none-eabi-size", tmp / "m4.o")
        if result["links"]:
            result["cortex_m4f_link"] = (f"not linked: {', '.join(result['links'])} has no "
                                         f"M4 build here")
            return result
        (tmp / "main.c").write_text(f'#include "{meta["header"]}"\n' + _MAIN.format(name=name))
        elf = tmp / "image.elf"
        link_m4([tmp / "main.c", source], elf, folder)
        result["cortex_m4f_link"] = {"image": _sizes("arm-none-eabi-size", elf),
                                     "malloc_in_image": image_has_malloc(elf)}
    return result


def all_figures(folder: Path = GENERATED) -> dict[str, dict]:
    """Figures of every generated controller the manifest names (the IPOPT references and
    the RK4 variants aside), and of the plants."""
    functions = load_manifest(folder)["functions"]
    controllers = {c["function"] for c in load_manifest(folder)["controllers"].values()}
    names = controllers | {n for n in functions if "plant" in n}
    return {n: build_figures(n, folder) for n in sorted(names)}


def print_figures(figures: dict[str, dict]) -> None:
    print(f"\n{'generated function':<24}{'host .text':>11}{'M4F .text':>11}{'.data':>7}"
          f"{'.bss':>6}  M4F image (text+data+bss), malloc")
    for name, f in figures.items():
        m4, link = f["cortex_m4f"], f.get("cortex_m4f_link", "")
        if isinstance(link, dict):
            im = link["image"]
            link = f"{im['text'] + im['data'] + im['bss']} B, malloc {link['malloc_in_image']}"
        cells = (f"{m4['text']:>11}{m4['data']:>7}{m4['bss']:>6}" if isinstance(m4, dict)
                 else f"  {m4}")
        print(f"{name:<24}{f['host']['text']:>11}{cells}  {link}")
