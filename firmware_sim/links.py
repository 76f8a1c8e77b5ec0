"""UDP links of the SITL vehicle: its transport.

A link binds a local port and sends to a remote one, PX4 style, and then replies to
whoever last sent it a valid message. Every datagram goes through its own codec (fresh
parser state, signing policy of the link). Work per call is bounded (datagrams read,
frames decoded) so a flood delays the loop by at most one budget per physics period; the
kernel buffer holds the rest.
"""

from __future__ import annotations

import math
import socket
from dataclasses import dataclass, field

from firmware_sim.codec import Codec
from harness.protocol import RECEIVE_BUFFER_B

DATAGRAM_MAX_B = 65535
DATAGRAMS_PER_TICK = 32  # read per link per physics period (32k datagrams/s at 1 kHz)
FRAMES_PER_TICK = 32  # decoded per link per physics period; a datagram's rest is dropped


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
class Link:
    config: LinkConfig
    codec: Codec
    sock: socket.socket
    remote: tuple[str, int] | None
    streams: dict[str, Stream] = field(default_factory=dict)
    sent: int = 0
    send_errors: int = 0
    refusals_announced: int = 0  # unsigned frames already reported by STATUSTEXT
    refusal_notice: float = -math.inf  # wall time of the last such report
    param_cursor: int | None = None  # next index of a PARAM_REQUEST_LIST being answered
    saturated: bool = False  # the last receive used its whole budget: more may wait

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
        link = cls(config, codec, sock, config.remote)
        link.reset_streams()
        return link

    @property
    def port(self) -> int:
        return self.sock.getsockname()[1]

    def reset_streams(self) -> None:
        self.streams = {name: Stream(round(1e6 / hz) if hz > 0 else 0)
                        for name, hz in self.config.rates_hz.items()}

    def receive(self) -> list:
        """The valid messages of at most DATAGRAMS_PER_TICK waiting datagrams, at most
        FRAMES_PER_TICK of them."""
        out = []
        self.saturated = True
        for _ in range(DATAGRAMS_PER_TICK):
            try:
                data, addr = self.sock.recvfrom(DATAGRAM_MAX_B)
            except (BlockingIOError, InterruptedError):
                self.saturated = False
                break
            except OSError:  # ICMP port unreachable from a departed peer, on Linux
                continue
            msgs = self.codec.decode(data, FRAMES_PER_TICK - len(out))
            if msgs:
                self.remote = addr
                out.extend(msgs)
            if len(out) >= FRAMES_PER_TICK:
                break
        return out

    def send(self, msg) -> None:
        if self.remote is None:
            return
        try:
            self.sock.sendto(self.codec.encode(msg), self.remote)
            self.sent += 1
        except OSError:  # full buffer or vanished peer: telemetry is best effort
            self.send_errors += 1

    def close(self) -> None:
        self.sock.close()
