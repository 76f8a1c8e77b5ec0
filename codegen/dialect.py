"""The project MAVLink dialect (codegen/mavlink/quadcbf.xml) through pymavlink's mavgen.

Python for the harness and the SITL vehicle, C for onboard use, MAVLink 2.

mavgen stamps the C headers' ``MAVLINK_BUILD_DATE`` with the day it ran
(``time.strftime`` in mavparse), which would make generated/ differ every day. We replace
it by a digest of the dialect's XML files, so the stamp still changes exactly when the
dialect does. Nothing else mavgen writes depends on the date, the host, the user or the
output folder (tests/test_codegen.py regenerates under another clock, zone and user).
"""

from __future__ import annotations

import contextlib
import hashlib
import io
import re
from pathlib import Path

from pymavlink.generator import mavgen

XML = Path(__file__).resolve().parent / "mavlink" / "quadcbf.xml"
FIRST_ID, LAST_ID = 44000, 44099  # the block quadcbf.xml may use
_BUILD_DATE = re.compile(r'^#define MAVLINK_BUILD_DATE ".*"$', re.MULTILINE)


def build_stamp() -> str:
    """What stands in for mavgen's build date: the XML files' content digest."""
    h = hashlib.sha256()
    for xml in sorted(XML.parent.glob("*.xml")):  # quadcbf.xml and the files it includes
        h.update(xml.name.encode() + b"\0" + xml.read_bytes())
    return f"quadcbf.xml sha256 {h.hexdigest()[:16]}"


def _pin_build_date(c_folder: Path) -> None:
    stamp = f'#define MAVLINK_BUILD_DATE "{build_stamp()}"'
    for version_h in sorted(c_folder.glob("*/version.h")):
        text, n = _BUILD_DATE.subn(stamp, version_h.read_text())
        if n != 1:
            raise RuntimeError(f"{version_h}: expected one MAVLINK_BUILD_DATE, found {n}")
        version_h.write_text(text)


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
    _pin_build_date(targets["C"])
