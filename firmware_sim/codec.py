"""MAVLink 2 codec of the SITL vehicle, on the generated quadcbf dialect.

pymavlink's stream parser keeps state across datagrams: one junk datagram cost ~1.2 of
the following valid packets on average, and unknown message ids skip the CRC check
(docs/sitl.md, "Fresh parsing"). So every datagram is parsed by a fresh parser, and whatever is
not a CRC-checked message of the dialect is dropped and counted by reason.

Framing and the CRC are checked first, on the raw bytes, with pymavlink's own CRC (C,
through fastcrc): a fresh pymavlink parser costs more than a frame, and its robust mode
builds one BAD_DATA object per bad frame, so junk was costly to drop. Only frames
that pass reach the parser, which decodes them and checks their signatures.
"""

from __future__ import annotations

import time
from collections import Counter

from pymavlink.generator.mavcrc import x25crc

from harness.protocol import dialect

MAGIC_V1, MAGIC_V2 = 0xFE, 0xFD
HEADER_V1_B, HEADER_V2_B, CRC_B, SIGNATURE_B = 6, 10, 2, 13
IFLAG_SIGNED = 0x01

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
        """The valid frames among the first `limit` frames of one datagram (valid or not,
        so the work per datagram is bounded): the rest is left unparsed and the datagram
        counted as "overflow"."""
        frames = self._framed(datagram, limit)
        if not frames:
            return []
        parser = self.mav.MAVLink(None)
        parser.robust_parsing = True
        if self.signing is not None:
            parser.signing = self.signing
        good = []
        try:
            m = self._verified(parser, frames)
            while m is not None:
                if self._accept(m):
                    good.append(m)
                m = self._verified(parser, b"")
        except self.mav.MAVError:
            self.dropped["malformed"] += 1
        return good

    def _framed(self, data: bytes, limit: int | None) -> bytes:
        """The frames of `data` whose CRC checks, among its first `limit` frames,
        concatenated; the rest counted by reason. The framing is pymavlink's robust
        parser's: a run of bytes that starts no frame is one "junk"; a frame is cut by its
        length byte; one that fails is skipped whole."""
        kept, n, i, end = [], 0, 0, len(data)
        known = self.mav.mavlink_map
        while i < end:
            magic = data[i]
            if magic != MAGIC_V2 and magic != MAGIC_V1:
                nxt = [j for j in (data.find(b"\xfd", i), data.find(b"\xfe", i)) if j >= 0]
                i = min(nxt, default=end)
                self.dropped["junk"] += 1
                continue
            if limit is not None and n >= limit:
                self.dropped["overflow"] += 1  # the rest is not even looked at
                break
            v2 = magic == MAGIC_V2
            header = HEADER_V2_B if v2 else HEADER_V1_B
            if end - i < 3:
                self.dropped["truncated"] += 1
                break
            flags = data[i + 2] if v2 else 0
            signature = SIGNATURE_B if flags & IFLAG_SIGNED else 0
            size = header + data[i + 1] + CRC_B + signature
            if i + size > end:  # a frame cut short: its remainder will not come
                self.dropped["truncated"] += 1
                break
            frame, i, n = data[i:i + size], i + size, n + 1
            msg_id = (frame[7] | frame[8] << 8 | frame[9] << 16) if v2 else frame[5]
            if flags & ~IFLAG_SIGNED:
                self.dropped["junk"] += 1
            elif msg_id not in known:
                self.dropped["unknown_id"] += 1
            elif not self._crc_ok(frame, known[msg_id].crc_extra, signature):
                self.dropped["bad_crc"] += 1
            else:
                kept.append(frame)
        return b"".join(kept)

    @staticmethod
    def _crc_ok(frame: bytes, crc_extra: int, signature: int) -> bool:
        """MAVLink's X.25 CRC over the frame after the magic byte, plus CRC_EXTRA."""
        body = len(frame) - CRC_B - signature
        crc = x25crc(frame[1:body])
        crc.accumulate(bytes((crc_extra,)))
        return crc.crc == int.from_bytes(frame[body:body + CRC_B], "little")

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
