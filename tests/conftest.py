import os
import time

import pytest
from hypothesis import settings


from codegen.params import DEFAULT
from codegen.problems import specs

# Fuzzing (tests/test_fuzz.py): bounded by default; the long run is
# `--hypothesis-profile=quadcbf-long` (its examples per test: QUADCBF_FUZZ_EXAMPLES).
settings.register_profile("quadcbf", max_examples=100, deadline=None, derandomize=True)
settings.register_profile("quadcbf-long", max_examples=int(os.environ.get(
    "QUADCBF_FUZZ_EXAMPLES", "1000")), deadline=None)
settings.load_profile("quadcbf")


def wait_until(condition, timeout_s: float = 10.0) -> None:
    """Poll `condition` until it holds, for at most timeout_s of wall time; assert it."""
    deadline = time.monotonic() + timeout_s
    while not condition() and time.monotonic() < deadline:
        time.sleep(0.01)
    assert condition()


def process_state(pid: int) -> str | None:
    """The state letter of /proc/PID/stat (R, S, T, Z, …); None once the process is gone."""
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().rsplit(")", 1)[1].split()[0]
    except FileNotFoundError:
        return None


@pytest.fixture(scope="session")
def casadi_functions():
    """The CasADi Functions that generated/ was written from, evaluated by CasADi itself."""
    return {s.function.name(): s for s in specs(DEFAULT)}


class Station:
    """Another ground station on its own loopback port, talking to a VehicleBench."""

    def __init__(self, bench, system_id: int = 255, component_id: int = 190):
        import socket

        from firmware_sim.codec import Codec
        self.bench = bench
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.setblocking(False)
        self.codec = Codec(system_id, component_id)
        self.port = self.sock.getsockname()[1]

    def send(self, *msgs, link: int = 0) -> None:
        for m in msgs:
            self.sock.sendto(self.codec.encode(m), ("127.0.0.1", self.bench.ports[link]))

    def received(self) -> list:
        out = []
        while True:
            try:
                out.extend(self.codec.decode(self.sock.recv(65535)))
            except BlockingIOError:
                return out

    def close(self) -> None:
        self.sock.close()


class VehicleBench:
    """A lockstep SITL vehicle in this process on a loopback link, stepped by the test:
    what it does between two sends is fixed by the calls made, not by scheduling.
    (`lockstep=False`: the controller runs in its own task, as in real time.)"""

    def __init__(self, *, start=(0.0, 0.0), sign: bytes | None = None, links: int = 1,
                 controller: str = "cbf-eb", lockstep: bool = True):
        import socket

        from firmware_sim.codec import Codec
        from firmware_sim.links import LinkConfig
        from firmware_sim.vehicle import GCS_RATES, Options, Vehicle
        self.raw = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.raw.bind(("127.0.0.1", 0))
        self.raw.setblocking(False)
        here = ("127.0.0.1", self.raw.getsockname()[1])
        cfgs = [LinkConfig(f"link{i}", ("127.0.0.1", 0), here, GCS_RATES, sign)
                for i in range(links)]
        self.v = Vehicle(Options(controller=controller, dim=len(start), start_m=tuple(start),
                                 lockstep=lockstep, links=cfgs))
        self.mav = self.v.mav
        self.codec = Codec(255, 190, sign)
        self.ports = [link.port for link in self.v.links]
        self._inbox: list = []
        self.stations: list[Station] = []

    def station(self, **kw) -> Station:
        """Another ground station (closed with the bench)."""
        self.stations.append(Station(self, **kw))
        return self.stations[-1]

    def send(self, *msgs, link: int = 0) -> None:
        for m in msgs:
            self.sendraw(self.codec.encode(m), link)

    def sendraw(self, data: bytes, link: int = 0) -> None:
        self.raw.sendto(data, ("127.0.0.1", self.ports[link]))

    def run(self, periods: int = 1, passes: int = 4) -> None:
        """`passes` service passes, then `periods` physics periods (each with a pass)."""
        for _ in range(passes):
            self.v.service()
        for k in range(periods):
            self.v.service()
            self.v.step()
            if k % 100 == 99:
                self._drain()  # before our receive buffer overflows

    def _drain(self) -> None:
        while True:
            try:
                data = self.raw.recv(65535)
            except BlockingIOError:
                return
            self._inbox.extend(self.codec.decode(data))

    def received(self) -> list:
        """Everything the vehicle sent since the last call."""
        self._drain()
        out, self._inbox = self._inbox, []
        return out

    def until(self, accept, what: str, passes: int = 200):
        """Serve the vehicle until a message it sent satisfies accept (bounded); the
        others stay for received()."""
        for _ in range(passes):
            self.v.service()
            self._drain()
            hit = next((m for m in self._inbox if accept(m)), None)
            if hit is not None:
                self._inbox.remove(hit)
                return hit
        raise AssertionError(f"no {what} after {passes} service passes")

    def command(self, command: int, *params: float):
        """COMMAND_LONG; its COMMAND_ACK result."""
        p = list(params) + [0.0] * (7 - len(params))
        self.send(self.mav.MAVLink_command_long_message(1, 1, command, 0, *p))
        return self.until(lambda m: m.get_type() == "COMMAND_ACK" and m.command == command,
                          f"COMMAND_ACK of {command}").result

    def close(self) -> None:
        self.v.close()
        self.raw.close()
        for s in self.stations:
            s.close()


@pytest.fixture
def bench():
    made = []

    def make(**kw):
        made.append(VehicleBench(**kw))
        return made[-1]
    yield make
    for b in made:
        b.close()
