"""MAVLink 2 codec of the SITL vehicle, on the generated quadcbf dialect.

pymavlink's stream parser keeps state across datagrams: one junk datagram cost ~1.2 of
the following valid packets on average, and unknown message ids skip the CRC check
(docs/sitl.md, "Fresh parsing"). So every datagram is parsed by a fresh parser, and whatever is
not a CRC-checked message of the dialect is dropped and counted by reason.
"""

from __future__ import annotations

import importlib.util
import time
from collections import Counter
from functools import cache

from harness.generated import GENERATED, load_manifest


@cache
def dialect():
    """The generated Python module of the quadcbf dialect (common.xml included), once
    generated/ has been checked against its manifest."""
    load_manifest(GENERATED)
    path = GENERATED / "mavlink" / "python" / "quadcbf.py"
    spec = importlib.util.spec_from_file_location("quadcbf_mavlink", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


# MAVLink 2 signing timestamps count 10 µs units from 2015-01-01 00:00 UTC.
SIGNING_EPOCH_S = 1420070400


class Codec:
    """Encodes as (system_id, component_id); decodes datagrams, counting what it drops.

    With a 32-byte ``signing_key`` the codec signs what it sends and refuses every
    incoming frame that is not signed with that key: unsigned MAVLink 2 and all MAVLink 1
    (which cannot be signed). Replay protection is kept across datagrams (the signing
    state is shared; the parser state is not).
    """

    def __init__(self, system_id: int = 1, component_id: int = 1,
                 signing_key: bytes | None = None, link_id: int = 0):
        self.mav = dialect()
        self._encoder = self.mav.MAVLink(None, srcSystem=system_id, srcComponent=component_id)
        self.signing = None
        if signing_key is not None:
            if len(signing_key) != 32:
                raise ValueError(f"a MAVLink 2 signing key has 32 bytes, got {len(signing_key)}")
            self.signing = self._encoder.signing
            self.signing.secret_key = bytes(signing_key)
            self.signing.link_id = link_id
            self.signing.sign_outgoing = True
            self.signing.timestamp = int((time.time() - SIGNING_EPOCH_S) * 1e5)
        self.dropped: Counter[str] = Counter()

    def encode(self, msg) -> bytes:
        return msg.pack(self._encoder)

    def decode(self, datagram: bytes) -> list:
        parser = self.mav.MAVLink(None)
        parser.robust_parsing = True
        if self.signing is not None:
            parser.signing = self.signing
            streams = dict(self.signing.stream_timestamps)
        try:
            msgs = parser.parse_buffer(datagram) or []
        except self.mav.MAVError:
            self.dropped["malformed"] += 1
            return []
        if parser.buf_len() > 0:  # a frame cut short: its remainder will not come
            self.dropped["truncated"] += 1
        good = []
        for m in msgs:
            kind = m.get_type()
            if kind == "BAD_DATA":
                reason = str(getattr(m, "reason", ""))
                self.dropped["bad_crc" if "CRC" in reason else
                             "unsigned" if "signature" in reason else "junk"] += 1
            elif kind.startswith("UNKNOWN_") or m.get_msgId() not in self.mav.mavlink_map:
                self.dropped["unknown_id"] += 1
            else:
                good.append(m)
        if self.signing is not None:
            self._keep_replay_state(streams, good)
        return good

    def _keep_replay_state(self, before: dict, good: list) -> None:
        """pymavlink records a frame's signing timestamp before it checks the signature, so
        one forged frame with a far-future timestamp would lock the real sender out as
        "old timestamp". Only frames that passed the check may advance their stream."""
        passed = {(m.get_link_id(), m.get_srcSystem(), m.get_srcComponent())
                  for m in good if m.get_signed()}
        table = self.signing.stream_timestamps
        for key in list(table):
            if key not in passed and table[key] != before.get(key):
                if key in before:
                    table[key] = before[key]
                else:
                    del table[key]
