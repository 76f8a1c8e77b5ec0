"""`pip wheel .` ships generated/ and the cffi build inputs: installed into a fresh venv, the
wheel flies `quadcbf simulate` from a folder outside the checkout, on the same build cache."""

import json
import os
import subprocess
import sys
import sysconfig
import venv
from pathlib import Path

from harness.generated import build_key

ROOT = Path(__file__).resolve().parent.parent
# Without the PYTHONPATH of a suite run against a worktree: the checkout on it would stand
# for the wheel (pip takes the checkout's egg-info for quadcbf installed, and the wheel's
# interpreter imports the checkout's packages ahead of the installed ones).
OUTSIDE = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}


def test_wheel_installs_and_flies_from_another_folder(tmp_path):
    wheels, env, away = tmp_path / "wheels", tmp_path / "env", tmp_path / "elsewhere"
    subprocess.run([sys.executable, "-m", "pip", "wheel", "-q", "--no-deps", "-w", str(wheels),
                    str(ROOT)], check=True, timeout=600, capture_output=True, env=OUTSIDE)
    (wheel,) = wheels.glob("quadcbf-*.whl")
    venv.create(env, with_pip=True)
    py = env / "bin" / "python"
    subprocess.run([str(py), "-m", "pip", "install", "-q", "--no-deps", str(wheel)], check=True,
                   timeout=300, capture_output=True, env=OUTSIDE)
    # The dependencies (casadi, numpy, …) come from this interpreter's site-packages as a
    # plain path: its .pth files, the editable install of the checkout among them, do not run.
    purelib = Path(subprocess.run([str(py), "-c", "import sysconfig; print(sysconfig."
                                   "get_paths()['purelib'])"], capture_output=True, text=True,
                                  check=True, env=OUTSIDE).stdout.strip())
    (purelib / "zz_test_dependencies.pth").write_text(sysconfig.get_paths()["purelib"] + "\n")
    away.mkdir()

    where = subprocess.run(
        [str(py), "-c", "import json, generated, harness, firmware_sim.codec as c; "
                        "from harness.generated import build_key; "
                        "print(json.dumps([[generated.__file__, harness.__file__, "
                        "c.dialect().__file__], build_key()]))"],
        cwd=away, env=OUTSIDE, capture_output=True, text=True, timeout=120)
    assert where.returncode == 0, where.stderr
    files, key = json.loads(where.stdout)
    for f in files:
        assert Path(f).is_relative_to(env), f"{f} is not the wheel's"
    assert key == build_key()  # the wheel reuses the checkout's build: no rebuild

    run = subprocess.run([str(env / "bin" / "quadcbf"), "simulate", "--scenario", "static-2d",
                          "--controller", "cbf-eb", "--out", "out", "--json", "run.json"],
                         cwd=away, env=OUTSIDE, capture_output=True, text=True, timeout=600)
    assert run.returncode == 0, run.stderr
    assert json.loads((away / "run.json").read_text())["collisions"] == 0
    assert (away / "out" / "static-2d_cbf-eb.csv").is_file()
