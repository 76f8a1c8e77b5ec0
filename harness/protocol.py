"""What the ground side and the SITL vehicle agree on: the dialect, home and its local
frame, the PX4 mode encoding, the parameter names and enums, the signing key of a
passphrase, the UDP buffer size.

harness.ground, harness.fly and firmware_sim all import this module; the ground side
imports nothing else of the vehicle.
"""

from __future__ import annotations

import hashlib
import importlib.util
import math
from dataclasses import dataclass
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


FORCE_ARM = 21196  # param2 of MAV_CMD_COMPONENT_ARM_DISARM that skips checks (PX4)
RECEIVE_BUFFER_B = 1 << 21  # a 5000-datagram burst overflowed Linux's default (about 200 KiB)
EARTH_RADIUS_M = 6378137.0  # WGS-84 equatorial; flat-earth projection about home
# Where home may be. Within 89° of the equator the flat earth about home holds over the
# envelope (1000 m east at 89° is 0.5° of longitude; at 90° it is infinite), and from the
# Dead Sea's shore to above Everest an altitude is well within the int32 millimetres of
# GLOBAL_POSITION_INT (a home at 1e12 m ended the vehicle at its first sample).
HOME_LAT_MAX_DEG = 89.0
HOME_ALT_RANGE_M = (-1000.0, 10000.0)  # AMSL


@dataclass(frozen=True)
class Home:
    lat_deg: float = 47.397742  # PX4 SITL's default home (Zürich)
    lon_deg: float = 8.545594
    alt_m: float = 488.0  # AMSL

    def check(self) -> None:
        """Raise ValueError unless home is a place the vehicle can fly about."""
        low, high = HOME_ALT_RANGE_M
        if not (abs(self.lat_deg) <= HOME_LAT_MAX_DEG and abs(self.lon_deg) <= 180.0
                and low <= self.alt_m <= high):  # NaN fails too
            raise ValueError(f"home {self.lat_deg:g}, {self.lon_deg:g}, {self.alt_m:g}: "
                             f"latitude within ±{HOME_LAT_MAX_DEG:g}°, longitude within "
                             f"±180°, altitude in [{low:g}, {high:g}] m AMSL")

    def to_local(self, lat_deg: float, lon_deg: float) -> tuple[float, float]:
        """North, east [m] of a point, flat earth about home."""
        north = math.radians(lat_deg - self.lat_deg) * EARTH_RADIUS_M
        east = (math.radians(lon_deg - self.lon_deg) * EARTH_RADIUS_M
                * math.cos(math.radians(self.lat_deg)))
        return north, east

    def to_global(self, north: float, east: float) -> tuple[float, float]:
        lat = self.lat_deg + math.degrees(north / EARTH_RADIUS_M)
        lon = self.lon_deg + math.degrees(
            east / (EARTH_RADIUS_M * math.cos(math.radians(self.lat_deg))))
        return lat, (lon + 180.0) % 360.0 - 180.0  # across the antimeridian


# PX4 custom modes: custom_mode = main << 16 | sub << 24 (px4_custom_mode.h).
MAIN_AUTO, MAIN_OFFBOARD = 4, 6
SUB_TAKEOFF, SUB_LOITER, SUB_MISSION, SUB_RTL, SUB_LAND = 2, 3, 4, 5, 6
MODES = {(MAIN_AUTO, SUB_TAKEOFF): "TAKEOFF", (MAIN_AUTO, SUB_LOITER): "LOITER",
         (MAIN_AUTO, SUB_MISSION): "MISSION", (MAIN_AUTO, SUB_RTL): "RTL",
         (MAIN_AUTO, SUB_LAND): "LAND", (MAIN_OFFBOARD, 0): "OFFBOARD"}
MODE_OF = {name: key for key, name in MODES.items()}

# Parameter enums, by index.
VEHICLE_SOLVERS = ("sqp", "rti", "ipopt-c")  # QC_SOLVER: the MPC solvers a vehicle carries
DLL_ACTIONS = ("none", "hold", "return", "land")  # NAV_DLL_ACT, PX4 numbering 0–3
PROFILES = ("linear", "quintic")  # QC_WP_PROFILE
PREFIX = {"cbf-eb": "EB", "cbf-cb": "CB", "mpc-dc": "DC", "mpc-cbf": "MCBF",
          "mpc-cbf-cont": "MCC"}


def param_name(controller: str, name: str) -> str:
    """The MAVLink parameter of a controller's runtime parameter: EB_DELTA, MCBF_GAMMA, …"""
    return f"{PREFIX[controller]}_{name.upper()}"


def controller_params(table: dict[str, float], controller: str) -> dict[str, float]:
    """A controller's runtime parameters, by their own names, from a parameter table."""
    prefix = PREFIX[controller] + "_"
    return {n[len(prefix):].lower(): v for n, v in table.items() if n.startswith(prefix)}


def signing_key(passphrase: str | None) -> bytes | None:
    """The 32-byte key of a passphrase: SHA-256, as MAVProxy's `signing setup` makes it."""
    return None if passphrase is None else hashlib.sha256(passphrase.encode()).digest()
