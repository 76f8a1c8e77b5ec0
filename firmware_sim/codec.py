"""MAVLink 2 codec of the SITL vehicle, on the generated quadcbf dialect.

pymavlink's stream parser keeps state across datagrams: one junk datagram cost ~1.2 of
the following valid packets on average, and unknown message ids skip the CRC check
(../shared/MAVLINK.md). So every datagram is parsed by a fresh parser, and whatever is not
a CRC-checked message of the dialect is dropped and counted by reason.
"""

from __future__ import annotations

import importlib.util
from collections import Counter
from functools import cache
from pathlib import Path

GENERATED_DIALECT = (Path(__file__).resolve().parent.parent / "generated" / "mavlink" /
                     "python" / "quadcbf.py")


@cache
def dialect():
    """The generated Python module of the quadcbf dialect (common.xml included)."""
    if not GENERATED_DIALECT.is_file():
        raise FileNotFoundError(f"{GENERATED_DIALECT} not found: run `quadcbf generate`")
    spec = importlib.util.spec_from_file_location("quadcbf_mavlink", GENERATED_DIALECT)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


class Codec:
    """Encodes as (system_id, component_id); decodes datagrams, counting what it drops."""

    def __init__(self, system_id: int = 1, component_id: int = 1):
        self.mav = dialect()
        self._encoder = self.mav.MAVLink(None, srcSystem=system_id, srcComponent=component_id)
        self.dropped: Counter[str] = Counter()

    def encode(self, msg) -> bytes:
        return msg.pack(self._encoder)

    def decode(self, datagram: bytes) -> list:
        parser = self.mav.MAVLink(None)
        parser.robust_parsing = True
        try:
            msgs = parser.parse_buffer(datagram) or []
        except self.mav.MAVError:
            self.dropped["malformed"] += 1
            return []
        good = []
        for m in msgs:
            kind = m.get_type()
            if kind == "BAD_DATA":
                self.dropped["bad_crc" if "CRC" in str(getattr(m, "reason", "")) else "junk"] += 1
            elif kind.startswith("UNKNOWN_") or m.get_msgId() not in self.mav.mavlink_map:
                self.dropped["unknown_id"] += 1
            else:
                good.append(m)
        return good
