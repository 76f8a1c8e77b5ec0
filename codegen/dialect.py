"""The project MAVLink dialect (codegen/mavlink/quadcbf.xml) through pymavlink's mavgen.

Python for the harness and the SITL vehicle, C for onboard use, MAVLink 2. mavgen's
output carries no timestamp and no absolute path, so it is byte-reproducible.
"""

from __future__ import annotations

import contextlib
import io
from pathlib import Path

from pymavlink.generator import mavgen

XML = Path(__file__).resolve().parent / "mavlink" / "quadcbf.xml"
FIRST_ID, LAST_ID = 44000, 44099  # the block quadcbf.xml may use


def generate(folder: Path) -> None:
    """Write mavlink/python/quadcbf.py and mavlink/c/… under folder."""
    targets = {"Python": folder / "mavlink" / "python" / "quadcbf.py",
               "C": folder / "mavlink" / "c"}
    for language, out in targets.items():
        (out.parent if language == "Python" else out).mkdir(parents=True, exist_ok=True)
        opts = mavgen.Opts(output=str(out), wire_protocol="2.0", language=language,
                           validate=True, strict_units=False)
        log = io.StringIO()
        with contextlib.redirect_stdout(log):  # mavgen narrates every file it writes
            ok = mavgen.mavgen(opts, [str(XML)])
        if not ok:
            raise RuntimeError(f"mavgen failed on {XML}:\n{log.getvalue()}")
