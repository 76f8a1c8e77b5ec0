"""Real MAVLink clients, unmodified, against a real-time SITL vehicle on loopback.

MAVSDK is in the test extra and always runs. MAVProxy needs a hand install (its full
dependency set is ~1.3 GB; docs/sitl.md gives the headless one): this check runs where it
is installed and says so where it is not.
"""

import pytest

from firmware_sim.vehicle import Options, Vehicle
from harness.clients import MISSION_LOCAL, check_mavproxy, check_mavsdk, mavproxy_executable


def test_mavsdk_params_mission_arm_offboard():
    seen = check_mavsdk()
    vehicle = Vehicle(Options(lockstep=True))  # the default one (2D, cbf-eb)
    assert seen["parameters"] == len(vehicle.params)
    vehicle.close()
    assert seen["EB_DELTA"] == pytest.approx(0.25)
    assert seen["mission"] == MISSION_LOCAL
    assert seen["flight_mode"] == "OFFBOARD"
    assert seen["down_m"] == pytest.approx(-1.0, abs=0.3)
    assert seen["landed_disarmed"]


@pytest.mark.skipif(mavproxy_executable() is None,
                    reason="MAVProxy not installed (docs/sitl.md: the scripted MAVProxy check)")
def test_mavproxy_params_waypoints_arm_mode(tmp_path):
    seen = check_mavproxy(tmp_path)  # raises unless MAVProxy received every parameter
    assert "0.3000000" in seen["EB_DELTA"]
    assert "ACCEPTED" in seen["upload"]
    assert "MISSION" in seen["mission_mode"]
    assert "not landed" in seen["disarm_refused"]
