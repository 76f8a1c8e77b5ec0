"""UDP links of the SITL vehicle: its transport.

A link binds a local port and talks to the ground stations it hears, as a careful
autopilot does: a reply goes to the sender of its request (Sender.reply), telemetry to
every station heard on the link within PEER_TIMEOUT_S (the configured remote until one
is), at most MAX_PEERS of them, the first come keeping their places. Every datagram goes
through the link's codec (fresh parser state, the link's signing policy), after a cheap
look at its header (Link.glance) that drops, unparsed, what a flood is made of: a frame
of the vehicle's own system, an unsigned one on a signed link, a station's HEARTBEAT
repeated within HEARTBEAT_HOLDOFF_S. What is left waits in a queue per station, read
from the socket as fast as it comes (a few hundred datagrams a call), and the loop
decodes and answers one datagram at a time, the stations in turn, within a time budget
per pass: one station's flood fills its own queue (the excess is dropped, counted as
"flood") and the kernel buffer never fills behind it, so the others' requests still get
through.
"""

from __future__ import annotations

import math
import socket
import time
from collections import OrderedDict, deque
from dataclasses import dataclass, field

from firmware_sim.codec import (CRC_B, HEADER_V1_B, HEADER_V2_B, IFLAG_SIGNED, MAGIC_V1,
                                MAGIC_V2, SIGNATURE_B, Codec)
from harness.protocol import RECEIVE_BUFFER_B

DATAGRAM_MAX_B = 65535
FRAMES_PER_DATAGRAM = 32  # decoded at most; a datagram's rest is dropped ("overflow")
PEER_TIMEOUT_S = 5.0  # wall time: a station not heard this long gets no more telemetry
MAX_PEERS = 4  # stations a link sends telemetry to; a new one waits for a free place
HEARTBEAT_HOLDOFF_S = 0.1  # a station's HEARTBEAT sooner than this after its last: dropped
HEARTBEAT_ID = 0
READ_MAX = 256  # datagrams read from the socket per receive call (cheap: no parsing)
# Datagrams waiting per station address (a station's burst fits; a flood's excess is
# dropped), and bytes waiting in all (spoofed addresses), twice the kernel buffer's.
QUEUE_PER_STATION = 256
QUEUED_MAX_B = 2 * RECEIVE_BUFFER_B


def parse_address(text: str) -> tuple[str, int]:
    """"host:port" → (host, port), with a clear error."""
    host, sep, port = text.rpartition(":")
    try:
        if not sep or not host:
            raise ValueError
        number = int(port)
        if not 0 <= number <= 65535:
            raise ValueError
    except ValueError:
        raise ValueError(f"expected HOST:PORT, got {text!r}") from None
    return host, number


@dataclass
class LinkConfig:
    """One MAVLink link. `rates_hz` are the link's default stream rates, in simulation
    time; a client changes them with SET_MESSAGE_INTERVAL."""

    name: str
    bind: tuple[str, int]
    remote: tuple[str, int] | None
    rates_hz: dict[str, float]
    signing_key: bytes | None = None


@dataclass
class Stream:
    interval_us: int  # ≤ 0: off
    next_us: int = 0


@dataclass
class Peer:
    """A station heard on a link, by address (wall times)."""

    heard: float
    heartbeat: float = -math.inf  # its last HEARTBEAT that was decoded


@dataclass(frozen=True)
class Sender:
    """Who sent a request: its link, address and MAVLink identity. Replies go back to
    it, not to the link's other stations."""

    link: Link
    address: tuple[str, int]
    system: int
    component: int

    def reply(self, msg) -> None:
        self.link.send_to(self.address, msg)


@dataclass(eq=False)
class Link:
    config: LinkConfig
    codec: Codec
    sock: socket.socket
    streams: dict[str, Stream] = field(default_factory=dict)
    peers: dict[tuple[str, int], Peer] = field(default_factory=dict)
    sent: int = 0
    send_errors: int = 0
    refusals_announced: int = 0  # unsigned frames already reported by STATUSTEXT
    refusal_notice: float = -math.inf  # wall time of the last such report
    queues: OrderedDict = field(default_factory=OrderedDict)  # address → datagrams, in turn
    queued_b: int = 0
    _to: list = field(default_factory=list)  # recipients(), as of _to_at (wall time)
    _to_at: float = -math.inf

    @classmethod
    def open(cls, config: LinkConfig, system_id: int, component_id: int, link_id: int,
             replay_table: dict | None = None):
        sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, RECEIVE_BUFFER_B)
        try:
            sock.bind(config.bind)
        except OSError as e:
            sock.close()
            raise OSError(f"{config.name} link: cannot bind {config.bind[0]}:"
                          f"{config.bind[1]}: {e.strerror}") from None
        sock.setblocking(False)
        codec = Codec(system_id, component_id, config.signing_key, link_id, replay_table)
        link = cls(config, codec, sock)
        link.reset_streams()
        return link

    @property
    def port(self) -> int:
        return self.sock.getsockname()[1]

    def reset_streams(self) -> None:
        self.streams = {name: Stream(round(1e6 / hz) if hz > 0 else 0)
                        for name, hz in self.config.rates_hz.items()}

    def recipients(self) -> list[tuple[str, int]]:
        """Where telemetry goes: the stations heard lately, else the configured remote
        (worked out again when a station is added, or 0.1 s on: it is asked per message)."""
        now = time.monotonic()
        if now - self._to_at < 0.1:
            return self._to
        for address in [a for a, p in self.peers.items() if now - p.heard > PEER_TIMEOUT_S]:
            del self.peers[address]
        self._to = list(self.peers) or ([self.config.remote] if self.config.remote else [])
        self._to_at = now
        return self._to

    def _read(self, now: float) -> None:
        """Move what waits in the socket to the stations' queues, glanced at."""
        for _ in range(READ_MAX):
            try:
                data, address = self.sock.recvfrom(DATAGRAM_MAX_B)
            except (BlockingIOError, InterruptedError):
                return
            except OSError:  # ICMP port unreachable from a departed peer, on Linux
                continue
            if not self.glance(data, address, now):
                continue
            queue = self.queues.get(address)
            if queue is None:
                queue = self.queues[address] = deque()
            if len(queue) >= QUEUE_PER_STATION or self.queued_b >= QUEUED_MAX_B:
                self.codec.dropped["flood"] += 1
                continue
            queue.append(data)
            self.queued_b += len(data)

    def receive(self) -> list[tuple[tuple[str, int], object]] | None:
        """The valid messages of the next datagram, the next station's in turn, with its
        sender's address; None if none is waiting."""
        now = time.monotonic()
        self._read(now)
        if not self.queues:
            return None
        address, queue = next(iter(self.queues.items()))
        data = queue.popleft()
        self.queued_b -= len(data)
        if queue:
            self.queues.move_to_end(address)  # the next station goes first
        else:
            del self.queues[address]
        msgs = self.codec.decode(data, FRAMES_PER_DATAGRAM)
        if msgs:
            peer = self.peers.get(address)
            if peer is None and len(self.peers) < MAX_PEERS:
                peer = self.peers[address] = Peer(now)
                self._to_at = -math.inf
            if peer is not None:
                peer.heard = now
                if any(m.get_msgId() == HEARTBEAT_ID for m in msgs):
                    peer.heartbeat = now
        return [(address, m) for m in msgs]

    def glance(self, data: bytes, address: tuple[str, int], now: float) -> bool:
        """Worth decoding? A datagram of one frame is looked at by its header alone, and
        dropped (counted by reason) if the codec would refuse it anyway or if it is a
        HEARTBEAT repeated too soon: these cost a CRC and a parse otherwise, and are what
        a flood is made of."""
        if len(data) < HEADER_V1_B or data[0] not in (MAGIC_V1, MAGIC_V2):
            return True  # junk: the codec skips it as cheaply
        v2 = data[0] == MAGIC_V2
        if v2 and len(data) < HEADER_V2_B:
            return True
        signed = v2 and data[2] & IFLAG_SIGNED
        size = (HEADER_V2_B if v2 else HEADER_V1_B) + data[1] + CRC_B + (
            SIGNATURE_B if signed else 0)
        if size != len(data):
            return True
        system, msg_id = (data[5], data[7] | data[8] << 8 | data[9] << 16) if v2 else (
            data[3], data[5])
        reason = ("own_system" if system == self.codec.system_id else
                  "unsigned" if self.codec.signing is not None and not signed else
                  "repeated_heartbeat" if msg_id == HEARTBEAT_ID and address in self.peers
                  and now - self.peers[address].heartbeat < HEARTBEAT_HOLDOFF_S else None)
        if reason is None:
            return True
        self.codec.dropped[reason] += 1
        return False

    def send(self, msg) -> None:
        """To every recipient (telemetry, announcements)."""
        to = self.recipients()
        if to:
            data = self.codec.encode(msg)
            for address in to:
                self._sendto(data, address)

    def send_to(self, address: tuple[str, int], msg) -> None:
        self._sendto(self.codec.encode(msg), address)

    def _sendto(self, data: bytes, address: tuple[str, int]) -> None:
        try:
            self.sock.sendto(data, address)
            self.sent += 1
        except OSError:  # full buffer or vanished peer: telemetry is best effort
            self.send_errors += 1

    def close(self) -> None:
        self.sock.close()
