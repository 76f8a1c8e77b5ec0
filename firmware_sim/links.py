"""UDP links and the simulation clock of the SITL vehicle.

A link binds a local port and sends to a remote one, PX4 style, and then replies to
whoever last sent it a valid message. Every datagram goes through its own codec (fresh
parser state, signing policy of the link); the socket is drained on every call.
"""

from __future__ import annotations

import math
import socket
import time
from dataclasses import dataclass, field

from firmware_sim.codec import Codec

RECEIVE_BUFFER_B = 1 << 21  # a 5000-datagram burst overflowed Linux's default (about 200 KiB)
DATAGRAM_MAX_B = 65535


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

    @classmethod
    def open(cls, config: LinkConfig, system_id: int, component_id: int, link_id: int):
        sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, RECEIVE_BUFFER_B)
        try:
            sock.bind(config.bind)
        except OSError as e:
            sock.close()
            raise OSError(f"{config.name} link: cannot bind {config.bind[0]}:"
                          f"{config.bind[1]}: {e.strerror}") from None
        sock.setblocking(False)
        codec = Codec(system_id, component_id, config.signing_key, link_id)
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
        """Every valid message waiting on the socket (drained to empty)."""
        out = []
        while True:
            try:
                data, addr = self.sock.recvfrom(DATAGRAM_MAX_B)
            except (BlockingIOError, InterruptedError):
                return out
            except OSError:  # ICMP port unreachable from a departed peer, on Linux
                continue
            msgs = self.codec.decode(data)
            if msgs:
                self.remote = addr
                out.extend(msgs)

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


class Clock:
    """The one simulation clock, integer microseconds since boot.

    Lockstep: the clock advances only up to the time granted by QUADCBF_LOCKSTEP, as
    fast as the loop runs. Real time: physics period k is due at wall time
    start + k·period / speed; a period started more than one period late is a deadline
    miss (counted; the clock is never skipped, so the simulation stays the same).
    """

    def __init__(self, period_us: int, lockstep: bool, speed: float = 1.0):
        if not speed > 0:
            raise ValueError(f"speed factor must be > 0, got {speed}")
        self.period_us, self.lockstep, self.speed = period_us, lockstep, speed
        self.now_us = 0
        self.granted_us = 0
        self.deadline_misses = 0
        self._wall0 = time.monotonic()

    def start(self) -> None:
        """Pin simulation time now_us to the wall clock now (real-time mode)."""
        self._wall0 = time.monotonic() - self.now_us * 1e-6 / self.speed

    def _due_wall(self) -> float:
        return self._wall0 + self.now_us * 1e-6 / self.speed

    def ready(self) -> bool:
        """May the next physics period run now?"""
        if self.lockstep:
            return self.now_us < self.granted_us
        return time.monotonic() >= self._due_wall()

    def wait_s(self) -> float:
        """How long the loop may sleep on its sockets before the clock needs it."""
        if self.lockstep:
            return 0.05
        return max(0.0, self._due_wall() - time.monotonic())

    def tick(self) -> None:
        if not self.lockstep and time.monotonic() > self._due_wall() + (
                self.period_us * 1e-6 / self.speed):
            self.deadline_misses += 1
        self.now_us += self.period_us
