"""`python -m firmware_sim` / `quadcbf sitl`: start a SITL vehicle.

Prints one JSON line when its links are bound ({"ready": …, "ports": {link: port}}),
and one when it stops ({"stopped": …, counters}), so a parent process can use
ephemeral ports (bind port 0) and read what it got. The stop record goes to stderr when
stdout is gone (a parent that closed its pipe), and is lost only if both are.

`--parent-pid PID` ties the vehicle's life to that process: on Linux the kernel sends
SIGTERM when the parent dies, even by SIGKILL (prctl PR_SET_PDEATHSIG).
"""

from __future__ import annotations

import argparse
import gc
import json
import os
import signal
import sys

from firmware_sim.clock import FIFO_PRIORITIES, die_with_parent, request_fifo
from firmware_sim.links import LinkConfig, parse_address
from firmware_sim.vehicle import API_RATES, GCS_RATES, Options, Vehicle
from harness.controllers import CONTROLLERS
from harness.protocol import Home, signing_key

ANY, LOOPBACK = "0.0.0.0", "127.0.0.1"
BIND_PORTS = {"gcs": 18570, "api": 14580}  # PX4's


def _floats(text: str, what: str, count: int | None = None) -> tuple[float, ...]:
    try:
        values = tuple(float(v) for v in text.split(","))
    except ValueError:
        raise ValueError(f"{what}: expected comma-separated numbers, got {text!r}") from None
    if count is not None and len(values) != count:
        raise ValueError(f"{what}: expected {count} numbers, got {text!r}")
    return values


def parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="quadcbf sitl", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--controller", default="cbf-eb", choices=CONTROLLERS)
    ap.add_argument("--dim", type=int, default=2, choices=(2, 3))
    ap.add_argument("--start", default=None,
                    help="spawn position, local NED metres: x,z (2D) or x,y,z (3D); "
                         "default the origin")
    ap.add_argument("--lockstep", action="store_true",
                    help="advance the clock only as QUADCBF_LOCKSTEP grants it (deterministic)")
    ap.add_argument("--speed", type=float, default=1.0,
                    help="real-time mode: simulation seconds per wall second")
    ap.add_argument("--gcs-bind", default=None,
                    help=f"HOST:PORT (default {ANY}:{BIND_PORTS['gcs']}; {LOOPBACK} if only "
                         f"the API link is signed)")
    ap.add_argument("--gcs-remote", default="127.0.0.1:14550")
    ap.add_argument("--api-bind", default=None,
                    help=f"HOST:PORT (default {ANY}:{BIND_PORTS['api']}; {LOOPBACK} if only "
                         f"the GCS link is signed)")
    ap.add_argument("--api-remote", default="127.0.0.1:14540")
    ap.add_argument("--no-api", action="store_true", help="open the GCS link only")
    ap.add_argument("--sign-gcs", metavar="PASSPHRASE",
                    help="sign the GCS link; unsigned and MAVLink 1 frames are refused")
    ap.add_argument("--sign-api", metavar="PASSPHRASE", help="sign the API link")
    ap.add_argument("--sysid", type=int, default=1)
    ap.add_argument("--compid", type=int, default=1)
    ap.add_argument("--autopilot", choices=("px4", "generic"), default="px4",
                    help="HEARTBEAT.autopilot; both encode modes the PX4 way")
    ap.add_argument("--home", default=None, help="LAT,LON,ALT of the local origin "
                                                  "(default PX4 SITL's home)")
    ap.add_argument("--ground-depth", type=float, default=0.0, metavar="M",
                    help="how far below home the ground lies, in metres (default 0: home is "
                         "on the ground); `quadcbf fly` sets the offline world's 500")
    ap.add_argument("--inline-control", action="store_true",
                    help="real time: run the control step inside the physics period (the "
                         "lockstep way) instead of in its own task; for comparison")
    ap.add_argument("--rt-priority", type=int, default=0, metavar="N",
                    help="real time: run the loop SCHED_FIFO at priority N (2..99) and the "
                         "controller task at N-1 (needs root or CAP_SYS_NICE; 0: ordinary)")
    ap.add_argument("--parent-pid", type=int, default=None,
                    help="exit (SIGTERM) when this process dies, even by SIGKILL (Linux)")
    return ap


def _record(line: str) -> None:
    """A JSON record on stdout, else stderr (a parent that closed stdout)."""
    for stream in (sys.stdout, sys.stderr):
        try:
            print(line, file=stream, flush=True)
            return
        except (OSError, ValueError):  # broken pipe, or closed: never write there again
            if stream is sys.stdout:
                sys.stdout = open(os.devnull, "w")


def binds(args) -> tuple[dict[str, str], str | None]:
    """Each link's bind address, and the warning a half-signed set-up gets: the unsigned
    link takes commands (ARM, NAV_DLL_ACT = 0) from anyone who reaches it, so it binds to
    loopback unless told otherwise."""
    names = ("gcs",) if args.no_api else ("gcs", "api")
    signed = {"gcs": args.sign_gcs is not None, "api": args.sign_api is not None}
    given = {"gcs": args.gcs_bind, "api": args.api_bind}
    half = len(names) == 2 and signed["gcs"] != signed["api"]
    out = {n: given[n] or f"{LOOPBACK if half and not signed[n] else ANY}:{BIND_PORTS[n]}"
           for n in names}
    if not half:
        return out, None
    bare = "api" if signed["gcs"] else "gcs"
    host = parse_address(out[bare])[0]
    where = ("on loopback only" if host == LOOPBACK else
             f"open to the network at {host} (--{bare}-bind)")
    return out, (f"the {'GCS' if bare == 'api' else 'API'} link is signed and the "
                 f"{bare.upper()} link is not: it takes any station's commands, {where}; "
                 f"sign it with --sign-{bare}")


def options(args) -> Options:
    if not 1 <= args.sysid <= 255 or not 1 <= args.compid <= 255:
        raise ValueError("--sysid and --compid must be in 1..255")
    start = _floats(args.start, "--start") if args.start else (0.0,) * args.dim
    home = Home(*_floats(args.home, "--home", 3)) if args.home else Home()
    bind, _ = binds(args)
    links = [LinkConfig("gcs", parse_address(bind["gcs"]), parse_address(args.gcs_remote),
                        GCS_RATES, signing_key(args.sign_gcs))]
    if not args.no_api:
        links.append(LinkConfig("api", parse_address(bind["api"]),
                                parse_address(args.api_remote), API_RATES,
                                signing_key(args.sign_api)))
    if args.rt_priority and (args.lockstep or args.rt_priority not in FIFO_PRIORITIES):
        raise ValueError("--rt-priority: a real-time SCHED_FIFO priority in 2..99 (not with "
                         f"--lockstep), got {args.rt_priority}")
    return Options(args.controller, args.dim, start, args.lockstep, args.speed, args.sysid,
                   args.compid, args.autopilot, home, links, not args.inline_control,
                   args.ground_depth, args.rt_priority)


def main(argv: list[str] | None = None) -> int:
    args = parser().parse_args(argv)
    try:
        if args.parent_pid is not None:
            die_with_parent(args.parent_pid)
        opts = options(args)
        if (warning := binds(args)[1]) is not None:
            print(f"quadcbf sitl: warning: {warning}", file=sys.stderr)
        # Before the vehicle starts its controller task, which sets its own priority.
        if opts.rt_priority and (why := request_fifo(opts.rt_priority)) is not None:
            print(f"quadcbf sitl: warning: {why}", file=sys.stderr)
            opts.rt_priority = 0
        vehicle = Vehicle(opts)
    except (ValueError, OSError) as e:
        print(f"quadcbf sitl: error: {e}", file=sys.stderr)
        return 2
    # Start-up made the long-lived objects (dialect, casadi, numpy, compiled controllers).
    # Frozen, a full collection in flight no longer walks them: unfrozen, one full
    # collection made many 1 ms physics periods late (`quadcbf bench-flood` counts the
    # deadline misses).
    gc.collect()
    gc.freeze()

    def stop(*_):
        vehicle.stopped = True
    signal.signal(signal.SIGTERM, stop)
    signal.signal(signal.SIGINT, stop)
    signal.signal(signal.SIGHUP, stop)  # the terminal closed: stop as cleanly
    ports = {link.config.name: link.port for link in vehicle.links}
    bound = {link.config.name: link.sock.getsockname()[0] for link in vehicle.links}
    _record(json.dumps({"ready": True, "ports": ports, "hosts": bound,
                        "rt_priority": opts.rt_priority,
                        "controller": vehicle.controller, "lockstep": args.lockstep}))
    try:
        vehicle.run()
    finally:
        vehicle.close()
        _record(json.dumps({"stopped": True, "time_us": vehicle.t_us,
                            "deadline_misses": vehicle.clock.deadline_misses,
                            "clock_slips": vehicle.clock.slips,
                            "control_steps": vehicle.control_steps,
                            "control_skipped": vehicle.task.skipped if vehicle.task else 0,
                            "internal_errors": vehicle.internal_errors,
                            "dropped": {link.config.name: dict(link.codec.dropped)
                                        for link in vehicle.links}}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
