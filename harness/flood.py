"""`quadcbf bench-flood`: how a real-time SITL vehicle holds up under a bounded loopback
flood. A benchmark that prints numbers, not a test.

Four runs of the same length on one spawned, armed, real-time vehicle each:

- baseline: no flood;
- inline: no flood, the control step run inside the physics period (`--inline-control`)
  instead of in the controller's own task: what the task buys;
- junk: a second process sends `rate` datagrams/s of bad-CRC frames and junk at the
  vehicle's GCS port (parsed and dropped; they cannot redirect its telemetry);
- param-bombs: the ground itself sends, every 100 ms, one 65 KB datagram of ~4600
  PARAM_REQUEST_LIST frames (each would have been 46 replies).

Before them, the *timer floor*: the vehicle's own clock and sleep (firmware_sim.clock,
select until the period is due) at 1 kHz with no work at all, at the same priority, for
the same time. Its deadline misses are what the machine's scheduling alone costs; no
loop on this machine can do better.

Meanwhile the ground sends one command at a time (GET_MESSAGE_INTERVAL, answered by
COMMAND_ACK) and measures its round trip, and records ATTITUDE at 100 Hz. Printed: command
latency p50/p99 and losses, the longest gap between ATTITUDE samples, the vehicle's
deadline misses and clock slips, each with its ratio to the baseline. Periods, misses and
slips are the vehicle's whole life, spawn to stop (its stop record), a little longer than
the measured window; "sent dg" counts the flood's datagrams, "drop fr" the frames the
vehicle dropped (a junk datagram holds several).
"""

from __future__ import annotations

import socket
import subprocess
import sys
import time

import numpy as np

from harness.ground import spawn_vehicle, stop_vehicle
from harness.protocol import dialect
from harness.simulate import Airframe

FLOODER = r"""
import socket, sys, time
port, rate, seconds = int(sys.argv[1]), float(sys.argv[2]), float(sys.argv[3])
good = bytes.fromhex(sys.argv[4])
bad = bytearray(good); bad[-1] ^= 0xFF  # a CRC error
payloads = [bytes(bad), b"\xfd" + bytes(range(40)), bytes(bad) * 8]
s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
t0 = time.monotonic(); sent = 0
while (now := time.monotonic()) - t0 < seconds:
    due = int((now - t0) * rate)
    while sent < due:
        try:
            s.sendto(payloads[sent % 3], ("127.0.0.1", port))
        except OSError:
            pass
        sent += 1
    time.sleep(0.0005)
print(sent)
"""

FLOOR = r"""
import select, sys
from firmware_sim.clock import Clock, request_fifo
seconds, period_us, priority = float(sys.argv[1]), int(sys.argv[2]), int(sys.argv[3])
granted = priority if priority and request_fifo(priority) is None else 0
clock = Clock(period_us, lockstep=False)
clock.start()
while clock.now_us < seconds * 1e6:
    if clock.ready():
        clock.tick()
    else:
        select.select([], [], [], clock.wait_s())
print(clock.deadline_misses, clock.now_us // period_us, granted)
"""


def timer_floor(seconds: float, period_us: int, rt_priority: int) -> dict:
    """Deadline misses of the vehicle's clock and sleep with no work (FLOOR)."""
    out = subprocess.run([sys.executable, "-c", FLOOR, str(seconds), str(period_us),
                          str(rt_priority)], capture_output=True, text=True, check=True,
                         timeout=seconds + 60).stdout.split()
    misses, periods, granted = (int(v) for v in out)
    return {"deadline_misses": misses, "periods": periods, "rt_priority": granted}


def _run(kind: str, seconds: float, rate: float, controller: str, rt_priority: int) -> dict:
    """One run; kind: baseline, inline, junk or param-bombs."""
    mav = dialect()
    encoder = mav.MAVLink(None, srcSystem=255, srcComponent=190)

    def decode(data: bytes) -> list:
        parser = mav.MAVLink(None)
        parser.robust_parsing = True
        return parser.parse_buffer(data) or []
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind(("127.0.0.1", 0))
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 21)
    proc, ready = spawn_vehicle("--controller", controller, "--no-api",
                                *(["--inline-control"] if kind == "inline" else []),
                                *(["--rt-priority", str(rt_priority)] if rt_priority else []),
                                "--gcs-bind", "127.0.0.1:0",
                                "--gcs-remote", f"127.0.0.1:{sock.getsockname()[1]}")
    vehicle = ("127.0.0.1", ready["ports"]["gcs"])

    def send(msg):
        sock.sendto(msg.pack(encoder), vehicle)

    def command(cmd, *p, timeout_s=1.0):
        """One COMMAND_LONG; its round trip [s], or None if no ACK came in time."""
        t0 = time.monotonic()
        send(mav.MAVLink_command_long_message(1, 1, cmd, 0, *(list(p) + [0.0] * (7 - len(p)))))
        while (now := time.monotonic()) - t0 < timeout_s:
            sock.settimeout(max(1e-4, timeout_s - (now - t0)))
            try:
                data = sock.recv(65535)
            except TimeoutError:
                break
            for m in decode(data):
                if m.get_type() == "ATTITUDE":
                    attitude.append(time.monotonic())
                elif m.get_type() == "COMMAND_ACK" and m.command == cmd:
                    return time.monotonic() - t0
        return None

    attitude: list[float] = []
    flooder = None
    try:
        send(mav.MAVLink_heartbeat_message(mav.MAV_TYPE_GCS, 8, 0, 0, 0, 3))
        assert command(400, 1, timeout_s=5.0) is not None, "no ACK to ARM"
        command(511, mav.MAVLINK_MSG_ID_ATTITUDE, 10_000)
        bomb_frame = mav.MAVLink_param_request_list_message(1, 1).pack(encoder)
        bomb = bomb_frame * (65000 // len(bomb_frame))
        if kind == "junk":
            flooder = subprocess.Popen([sys.executable, "-c", FLOODER, str(vehicle[1]),
                                        str(rate), str(seconds), bomb_frame.hex()],
                                       stdout=subprocess.PIPE, text=True)
        latencies, lost = [], 0
        attitude.clear()
        t_end = time.monotonic() + seconds
        next_bomb = 0.0
        while (now := time.monotonic()) < t_end:
            if kind == "param-bombs" and now >= next_bomb:
                sock.sendto(bomb, vehicle)
                next_bomb = now + 0.1
            rtt = command(mav.MAV_CMD_GET_MESSAGE_INTERVAL, mav.MAVLINK_MSG_ID_ATTITUDE)
            if rtt is None:
                lost += 1
            else:
                latencies.append(rtt)
            time.sleep(0.01)
        flooded = int(flooder.communicate(timeout=30)[0]) if flooder else 0
        command(400, 0, 21196)
    finally:
        if flooder and flooder.poll() is None:
            flooder.kill()
        stop = stop_vehicle(proc)
        sock.close()
    gaps = np.diff(attitude) if len(attitude) > 1 else np.array([np.inf])
    lat = np.array(latencies) if latencies else np.array([np.inf])
    return {"kind": kind, "rt_priority": ready.get("rt_priority", 0),
            "commands": len(latencies), "lost": lost,
            "p50_ms": float(np.percentile(lat, 50) * 1e3),
            "p99_ms": float(np.percentile(lat, 99) * 1e3),
            "gap_ms": float(gaps.max() * 1e3), "samples": len(attitude),
            "deadline_misses": stop.get("deadline_misses"), "slips": stop.get("clock_slips"),
            "periods": stop.get("time_us", 0) // 1000, "flooded": flooded,
            "dropped": sum(stop.get("dropped", {}).get("gcs", {}).values())}


def bench_flood(seconds: float = 5.0, rate: float = 20_000, controller: str = "cbf-eb",
                rt_priority: int = 0):
    floor = timer_floor(seconds, Airframe(controller, 2).physics_period_us, rt_priority)
    runs = [_run(kind, seconds, rate, controller, rt_priority)
            for kind in ("baseline", "inline", "junk", "param-bombs")]
    base = runs[0]
    granted = {r["rt_priority"] for r in runs} | {floor["rt_priority"]}
    sched = ("ordinary scheduling" if not rt_priority else f"SCHED_FIFO {rt_priority}"
             if granted == {rt_priority} else f"SCHED_FIFO {rt_priority} NOT granted")
    print(f"{controller}, real time, {sched}, {seconds:g} s per run; junk flood {rate:g} "
          "datagrams/s")
    print(f"{'run':<12} {'cmds':>5} {'lost':>4} {'p50 ms':>8} {'p99 ms':>8} {'gap ms':>8} "
          f"{'misses':>7} {'slips':>5} {'periods':>8} {'sent dg':>7} {'drop fr':>8}  ratio p99/gap")
    print(f"{'timer floor':<12} {'':>5} {'':>4} {'':>8} {'':>8} {'':>8} "
          f"{floor['deadline_misses']:>7} {'':>5} {floor['periods']:>8}")
    for r in runs:
        print(f"{r['kind']:<12} {r['commands']:>5} {r['lost']:>4} {r['p50_ms']:>8.2f} "
              f"{r['p99_ms']:>8.2f} {r['gap_ms']:>8.1f} {r['deadline_misses']:>7} "
              f"{r['slips']:>5} {r['periods']:>8} {r['flooded']:>7} {r['dropped']:>8}  "
              f"{r['p99_ms'] / base['p99_ms']:.2f} / {r['gap_ms'] / base['gap_ms']:.2f}")
    return {"floor": floor, "runs": runs}
