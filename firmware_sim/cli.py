"""`python -m firmware_sim` / `quadcbf sitl`: start a SITL vehicle.

Prints one JSON line when its links are bound ({"ready": …, "ports": {link: port}}),
and one when it stops ({"stopped": …, counters}), so a parent process can use
ephemeral ports (bind port 0) and read what it got.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import signal
import sys

from firmware_sim.links import LinkConfig, parse_address
from firmware_sim.mission import Home
from firmware_sim.vehicle import API_RATES, GCS_RATES, Options, Vehicle
from harness.controllers import CONTROLLERS


def signing_key(passphrase: str | None) -> bytes | None:
    """The 32-byte key of a passphrase: SHA-256, as MAVProxy's `signing setup` makes it."""
    return None if passphrase is None else hashlib.sha256(passphrase.encode()).digest()


def _floats(text: str, what: str) -> tuple[float, ...]:
    try:
        return tuple(float(v) for v in text.split(","))
    except ValueError:
        raise ValueError(f"{what}: expected comma-separated numbers, got {text!r}") from None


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
    ap.add_argument("--gcs-bind", default="0.0.0.0:18570")
    ap.add_argument("--gcs-remote", default="127.0.0.1:14550")
    ap.add_argument("--api-bind", default="0.0.0.0:14580")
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
    return ap


def options(args) -> Options:
    if not 1 <= args.sysid <= 255 or not 1 <= args.compid <= 255:
        raise ValueError("--sysid and --compid must be in 1..255")
    start = _floats(args.start, "--start") if args.start else (0.0,) * args.dim
    home = Home(*_floats(args.home, "--home")) if args.home else Home()
    links = [LinkConfig("gcs", parse_address(args.gcs_bind), parse_address(args.gcs_remote),
                        GCS_RATES, signing_key(args.sign_gcs))]
    if not args.no_api:
        links.append(LinkConfig("api", parse_address(args.api_bind),
                                parse_address(args.api_remote), API_RATES,
                                signing_key(args.sign_api)))
    return Options(args.controller, args.dim, start, args.lockstep, args.speed, args.sysid,
                   args.compid, args.autopilot, home, links)


def main(argv: list[str] | None = None) -> int:
    args = parser().parse_args(argv)
    try:
        vehicle = Vehicle(options(args))
    except (ValueError, OSError) as e:
        print(f"quadcbf sitl: error: {e}", file=sys.stderr)
        return 2

    def stop(*_):
        vehicle.stopped = True
    signal.signal(signal.SIGTERM, stop)
    signal.signal(signal.SIGINT, stop)
    ports = {link.config.name: link.port for link in vehicle.links}
    print(json.dumps({"ready": True, "ports": ports,
                      "controller": vehicle.controller, "lockstep": args.lockstep}),
          flush=True)
    try:
        vehicle.run()
    finally:
        print(json.dumps({"stopped": True, "time_us": vehicle.t_us,
                          "deadline_misses": vehicle.clock.deadline_misses,
                          "dropped": {link.config.name: dict(link.codec.dropped)
                                      for link in vehicle.links}}), flush=True)
        vehicle.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
