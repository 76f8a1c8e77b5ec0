"""MAVLink 2 codec of the SITL vehicle, on the generated quadcbf dialect.

pymavlink's stream parser keeps state across datagrams: one junk datagram cost ~1.2 of
the following valid packets on average, and unknown message ids skip the CRC check
(docs/sitl.md, "Fresh parsing"). So every datagram is parsed by a fresh parser, and whatever is
not a CRC-checked message of the dialect is dropped and counted by reason.
"""

from __future__ import annotations

import time
from collections import Counter

from harness.protocol import dialect

# MAVLink 2 signing timestamps count 10 µs units from 2015-01-01 00:00 UTC.
SIGNING_EPOCH_S = 1420070400


class Codec:
    """Encodes as (system_id, component_id); decodes datagrams, counting what it drops.

    With a 32-byte ``signing_key`` the codec signs what it sends and refuses every
    incoming frame that is not signed with that key: unsigned MAVLink 2 and all MAVLink 1
    (which cannot be signed). Replay protection is kept across datagrams in
    ``replay_table`` ((link id, system, component) → last accepted timestamp): links that
    share a key share one table, so a frame captured on one cannot replay on the other.
    Frames from the vehicle's own system id are refused (an echo of its own traffic).
    """

    def __init__(self, system_id: int = 1, component_id: int = 1,
                 signing_key: bytes | None = None, link_id: int = 0,
                 replay_table: dict | None = None):
        self.mav = dialect()
        self.system_id = system_id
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
            if replay_table is not None:
                self.signing.stream_timestamps = replay_table
        self.dropped: Counter[str] = Counter()

    def encode(self, msg) -> bytes:
        return msg.pack(self._encoder)

    def decode(self, datagram: bytes, limit: int | None = None) -> list:
        """The valid frames of one datagram, at most `limit`: the rest is left unparsed and
        the datagram counted as "overflow"."""
        parser = self.mav.MAVLink(None)
        parser.robust_parsing = True
        if self.signing is not None:
            parser.signing = self.signing
        good = []
        try:
            m = self._verified(parser, datagram)
            while m is not None:
                if self._accept(m):
                    good.append(m)
                if limit is not None and len(good) >= limit:
                    if parser.buf_len() > 0:  # the rest is not even parsed
                        self.dropped["overflow"] += 1
                    return good
                m = self._verified(parser, b"")
        except self.mav.MAVError:
            self.dropped["malformed"] += 1
            return good
        if parser.buf_len() > 0:  # a frame cut short: its remainder will not come
            self.dropped["truncated"] += 1
        return good

    def _verified(self, parser, data: bytes):
        """The next frame. pymavlink records a frame's signing timestamp before it checks
        the signature, so a forged frame with a far-future timestamp would lock the real
        sender out as "old timestamp": frame by frame, only one that passed the check may
        advance its stream."""
        if self.signing is None:
            return parser.parse_char(data)
        table = self.signing.stream_timestamps
        before = dict(table)
        m = parser.parse_char(data)
        if m is not None and not (m.get_type() != "BAD_DATA" and m.get_signed()):
            table.clear()
            table.update(before)
        return m

    def _accept(self, m) -> bool:
        kind = m.get_type()
        if kind == "BAD_DATA":
            reason = str(getattr(m, "reason", ""))
            self.dropped["bad_crc" if "CRC" in reason else
                         "unsigned" if "signature" in reason else "junk"] += 1
        elif kind.startswith("UNKNOWN_") or m.get_msgId() not in self.mav.mavlink_map:
            self.dropped["unknown_id"] += 1
        elif m.get_srcSystem() == self.system_id:
            self.dropped["own_system"] += 1
        else:
            return True
        return False
