"""The SITL vehicle against bad and unsafe input, in this process (tests/conftest.py's
VehicleBench): every refusal in protocol terms, the safety interlocks, the signing gaps,
bounded work per pass."""

from __future__ import annotations

import contextlib
import math
import os
import re
import signal
import time

import numpy as np
import pytest
from conftest import process_state, wait_until

from firmware_sim import clock as clock_module
from firmware_sim import navigator
from firmware_sim import vehicle as vehicle_module
from firmware_sim.clock import MAX_LAG_PERIODS, Clock
from firmware_sim.codec import Codec
from firmware_sim.envelope import FENCE_MARGIN_M
from firmware_sim.links import FRAMES_PER_DATAGRAM, MAX_PEERS, QUEUE_PER_STATION, READ_MAX
from firmware_sim.vehicle import NOTICE_BURST
from harness.ground import mission_item
from harness.protocol import FORCE_ARM, MODE_OF, VEHICLE_SOLVERS, param_name, signing_key
from harness.simulate import Airframe, make_controller

NAN, INF = math.nan, math.inf
FLT_MAX = 3.4028234663852886e38


def texts(b, msgs) -> list[str]:
    """STATUSTEXTs, chunks of one text (the same non-zero id) joined."""
    out, last_id = [], 0
    for m in msgs:
        if m.get_type() == "STATUSTEXT":
            if m.id and m.id == last_id:
                out[-1] += m.text
            else:
                out.append(m.text)
            last_id = m.id
    return out


@pytest.mark.parametrize("command, params", [
    (176, (1, NAN, 3)), (176, (INF, 4, 3)), (511, (NAN, 1000)), (511, (32, INF)),
    (510, (NAN,)), (510, (1e7,)), (512, (INF,)), (512, (-FLT_MAX,)), (400, (NAN,)),
    (22, (0, 0, 0, 0, 0, 0, INF))])
def test_non_finite_command_parameters_are_denied_not_fatal(bench, command, params):
    b = bench()
    b.command(400, 1)  # armed, so takeoff reaches its altitude check
    assert b.command(command, *params) == b.mav.MAV_RESULT_DENIED
    assert b.v.internal_errors == 0
    assert b.command(512, b.mav.MAVLINK_MSG_ID_AUTOPILOT_VERSION) == b.mav.MAV_RESULT_ACCEPTED


def test_takeoff_to_the_current_altitude_holds_there(bench):
    b = bench(start=(0.0, -2.0))  # spawned at the default takeoff altitude, 2 m
    assert b.command(400, 1) == b.mav.MAV_RESULT_ACCEPTED
    assert b.command(22, 0, 0, 0, 0, 0, 0, NAN) == b.mav.MAV_RESULT_ACCEPTED
    b.run(periods=50)
    assert b.v.mode == MODE_OF["LOITER"] and b.v.armed
    assert navigator.landed_state(b.v) == b.mav.MAV_LANDED_STATE_IN_AIR


@pytest.mark.parametrize("field, value", [("x", FLT_MAX), ("vx", 3.4e38), ("afz", -FLT_MAX),
                                          ("vz", 25.0), ("z", 1.0), ("x", 2000.0)])
def test_setpoints_outside_the_envelope_are_refused(bench, field, value):
    b = bench()
    values = dict(x=0.0, y=0.0, z=-1.0, vx=0.0, vy=0.0, vz=0.0, afx=0.0, afy=0.0, afz=0.0)
    values[field] = value
    b.send(b.mav.MAVLink_set_position_target_local_ned_message(
        0, 1, 1, b.mav.MAV_FRAME_LOCAL_NED, 0b110000000000, *values.values(), 0, 0))
    b.run(periods=2)
    assert any("setpoint refused" in t for t in texts(b, b.received()))
    assert b.v.setpoint is None
    b.command(511, b.mav.MAVLINK_MSG_ID_POSITION_TARGET_LOCAL_NED, 1000)  # echo every period
    b.run(periods=5)
    assert any(m.get_type() == "POSITION_TARGET_LOCAL_NED" for m in b.received())


def test_disarm_in_the_air_is_refused_unless_forced(bench):
    b = bench(start=(0.0, -2.0))
    b.command(400, 1)
    b.run(periods=10)
    assert b.command(400, 0) == b.mav.MAV_RESULT_DENIED
    assert b.v.armed
    assert b.command(400, 0, FORCE_ARM) == b.mav.MAV_RESULT_ACCEPTED
    assert not b.v.armed


def extended_sys_state(b):
    assert b.command(512, b.mav.MAVLINK_MSG_ID_EXTENDED_SYS_STATE) == b.mav.MAV_RESULT_ACCEPTED
    return b.until(lambda m: m.get_type() == "EXTENDED_SYS_STATE", "EXTENDED_SYS_STATE")


def test_a_vehicle_disarmed_in_the_air_falls_and_cannot_be_re_armed_unforced(bench):
    """A disarmed plant was frozen in the air, and a non-forced ARM there accepted: it
    falls, freely (z = ½ g t²), until it hits the ground, and is re-armed mid-fall only
    if forced; landed_state says where it is all along."""
    b = bench(start=(0.0, -2.0))
    mav, v = b.mav, b.v
    assert extended_sys_state(b).landed_state == mav.MAV_LANDED_STATE_ON_GROUND  # its stand
    b.command(400, 1)
    b.run(periods=100)
    assert extended_sys_state(b).landed_state == mav.MAV_LANDED_STATE_IN_AIR
    z = v.air.state_fields.index("z")
    b.command(400, 0, FORCE_ARM)
    z0 = v.x[z]
    b.run(periods=300, passes=0)
    assert v.x[z] - z0 == pytest.approx(0.5 * 9.81 * 0.3 ** 2, abs=0.02)
    assert b.command(400, 1) == mav.MAV_RESULT_DENIED  # in the air
    assert any("arming refused: in the air" in t for t in texts(b, b.received()))
    assert extended_sys_state(b).landed_state == mav.MAV_LANDED_STATE_IN_AIR
    b.run(periods=500)
    assert v.x[z] == 0.0 and not v.x[v.air.state_fields.index("vz")]  # on the ground
    assert any(re.search(r"ground impact at 6\.\d m/s", t) for t in texts(b, b.received()))
    assert extended_sys_state(b).landed_state == mav.MAV_LANDED_STATE_ON_GROUND
    assert b.command(400, 1) == mav.MAV_RESULT_ACCEPTED  # landed: armed as usual


def test_a_forced_arm_catches_a_falling_vehicle(bench):
    b = bench(start=(0.0, -2.0))
    b.command(400, 1)
    b.run(periods=50)
    b.command(400, 0, FORCE_ARM)
    b.run(periods=100, passes=0)
    assert b.command(400, 1, FORCE_ARM) == b.mav.MAV_RESULT_ACCEPTED
    b.run(periods=3000)
    vz = b.v.x[b.v.air.state_fields.index("vz")]
    assert b.v.armed and b.v.x[b.v.axes[-1]] < -0.5 and abs(vz) < 0.05


def param_echo(b, name: str, value: float, param_type: int = 9) -> float:
    b.send(b.mav.MAVLink_param_set_message(1, 1, name.encode(), value, param_type))
    return b.until(lambda m: m.get_type() == "PARAM_VALUE" and m.param_id == name,
                   f"PARAM_VALUE {name}").param_value


def test_gains_are_bounded_and_the_attitude_loop_is_locked_in_flight(bench):
    b = bench(start=(0.0, -2.0))
    kp = b.v.params["EB_KP"]
    assert param_echo(b, "EB_KP", 1e30) == kp  # outside [0, 5 × default]: the old value
    assert param_echo(b, "EB_KP", NAN) == kp
    assert param_echo(b, "EB_KP", 2 * kp, param_type=6) == kp  # INT32: not this table's type
    assert param_echo(b, "EB_KEEP_OUTWARD", 0.4) == 1.0  # a switch: 0 or 1 only
    assert param_echo(b, "EB_KEEP_OUTWARD", 0.0) == 0.0
    assert b.v.air.ctrl.params["keep_outward"] == 0.0
    assert param_echo(b, "EB_K_ATT_D", 0.0) == 2.0  # undamped: below its floor
    b.command(400, 1)
    assert param_echo(b, "EB_K_ATT_P", 40.0) == 35.0  # the inner loop: disarmed only
    assert param_echo(b, "EB_A", 1.4e-45) == 5.0  # a barrier with no extent
    assert param_echo(b, "EB_DELTA", 0.0) == np.float32(0.2)
    assert param_echo(b, "EB_KP", 2 * kp) == 2 * kp  # bounded outer gains may change
    assert b.v.air.ctrl.params["kp"] == 2 * kp


@pytest.mark.parametrize("dim", [2, 3])
def test_parameter_ranges_are_the_harness_ones(bench, dim):
    """Every controller parameter's MAVLink range is the one the offline harness checks
    `--set` against (codegen.params.runtime_range, one definition): μ = 1e12 s is refused
    on both; the documented ablations (v_max = 1e9, tilt_max = 2) are accepted on both."""
    b = bench(start=(0.0, -2.0) if dim == 2 else (0.0, 0.0, -2.0))
    for c in b.v.controllers:
        ctrl = make_controller(c, dim)
        for k, (low, high) in ctrl.ranges.items():
            p = b.v.params.lookup(param_name(c, k), -1)
            assert (p.minimum, p.maximum) == (low, high), (c, k)
    mu = b.v.params["EB_MU"]
    assert param_echo(b, "EB_MU", 1e12) == np.float32(mu)
    # the value as it arrived, float32 1e12, to 9 digits
    assert any("EB_MU: 9.99999996e+11 outside [0.01, 0.5]" in t
               for t in texts(b, b.received()))
    for name, value in (("EB_V_MAX", 1e9), ("EB_TILT_MAX", 2.0)):
        assert param_echo(b, name, value) == np.float32(value)
    # A range's end as a REAL32 carries it (float32 0.01 < 0.01) is the end itself.
    assert param_echo(b, "EB_MU", 0.01) == np.float32(0.01)
    assert b.v.air.ctrl.params["mu"] == 0.01


def test_an_obstacle_on_the_vehicle_is_announced(bench):
    b = bench(start=(0.0, -2.0))
    b.send(b.mav.MAVLink_quadcbf_obstacle_message(0, 1, 1, 0, 1, 0.1, 0, -2.0, 0, 0, 0,
                                                  0, 0, 0, 0.5))
    b.run()
    assert any("inside the safety boundary" in t for t in texts(b, b.received()))
    assert 0 in b.v.obstacles  # kept: the filter's handling is documented


def test_nothing_is_pushed_below_home_the_ground_stops_it(bench):
    """An obstacle's recovery term pushed a vehicle 1–2.5 m below home: hovering 0.6 m
    up with an obstacle just above it, it is pushed onto the ground and no further, and
    the contact is announced (it is not landing)."""
    b = bench(start=(0.0, -0.6))
    b.command(400, 1)
    b.send(b.mav.MAVLink_quadcbf_obstacle_message(0, 1, 1, 0, 1, 0.0, 0, -1.2, 0, 0, 0,
                                                  0, 0, 0, 0.3))
    lowest = -math.inf
    for _ in range(30):
        b.run(periods=100, passes=1)
        lowest = max(lowest, b.v.x[b.v.axes[-1]])
    assert lowest == 0.0  # on the ground, not below it
    assert any("ground contact in LOITER, not landing" in t for t in texts(b, b.received()))


def upload(b, items, mission_type: int = 0) -> int:
    """The mission protocol from the ground side, to the MISSION_ACK."""
    b.send(b.mav.MAVLink_mission_count_message(1, 1, len(items), mission_type))
    for _ in range(len(items) + 1):
        m = b.until(lambda m: m.get_type() in ("MISSION_REQUEST_INT", "MISSION_ACK"),
                    "MISSION_REQUEST_INT or MISSION_ACK")
        if m.get_type() == "MISSION_ACK":
            return m.type
        b.send(items[m.seq])
    raise AssertionError("upload did not end")


@pytest.mark.parametrize("bad, result", [
    ("far", "MAV_MISSION_INVALID"), ("underground", "MAV_MISSION_INVALID"),
    ("fast", "MAV_MISSION_INVALID_PARAM2"), ("nan", "MAV_MISSION_INVALID")])
def test_absurd_missions_are_refused_with_a_mission_result(bench, bad, result):
    b = bench()
    mav = b.mav
    item = {"far": mission_item(mav, 0, 16, (1e5, 0.0, -2.0)),
            "underground": mission_item(mav, 0, 16, (1.0, 0.0, 3.0)),
            "fast": mission_item(mav, 0, mav.MAV_CMD_DO_CHANGE_SPEED, speed=1e3),
            "nan": mission_item(mav, 0, 16, (1.0, 0.0, NAN))}[bad]
    assert upload(b, [item]) == getattr(mav, result)


def test_an_oversized_mission_count_is_refused(bench):
    b = bench()
    b.send(b.mav.MAVLink_mission_count_message(1, 1, 60000, 0))
    ack = b.until(lambda m: m.get_type() == "MISSION_ACK", "MISSION_ACK")
    assert ack.type == b.mav.MAV_MISSION_NO_SPACE


def test_the_mission_can_change_in_hold_after_a_gcs_loss(bench):
    b = bench(start=(0.0, -2.0))
    mav = b.mav
    items = [mission_item(mav, 0, 16, (20.0, 0.0, -2.0))]
    assert upload(b, items) == mav.MAV_MISSION_ACCEPTED
    b.send(mav.MAVLink_heartbeat_message(mav.MAV_TYPE_GCS, 8, 0, 0, 0, 3))
    b.run()
    b.command(176, 1, 4, 4)  # AUTO.MISSION
    b.command(400, 1)
    assert b.v.mode == MODE_OF["MISSION"]
    assert upload(b, items) == mav.MAV_MISSION_DENIED  # while it is flown
    b.run(periods=10_500)  # COM_DL_LOSS_T = 10 s without a GCS heartbeat
    assert b.v.gcs_lost and b.v.mode == MODE_OF["LOITER"]
    assert upload(b, items[:0]) == mav.MAV_MISSION_ACCEPTED  # cleared in the hold
    assert upload(b, items) == mav.MAV_MISSION_ACCEPTED


def test_refusal_notices_go_to_the_requester_rate_limited_per_station(bench):
    """Refusal texts were rate-limited away by another station's flood, or sent to the
    wrong client: each station's refusals are told to it alone, each rate-limited apart."""
    b = bench()
    other = b.station()
    bad = b.mav.MAVLink_command_long_message(1, 1, 176, 0, NAN, 0, 0, 0, 0, 0, 0)
    for _ in range(100):
        b.send(bad)
    for _ in range(20):
        b.run()
    got = b.received()
    acks = [m for m in got if m.get_type() == "COMMAND_ACK"]
    assert len(acks) == 100 and {m.result for m in acks} == {b.mav.MAV_RESULT_DENIED}
    assert len(texts(b, got)) == NOTICE_BURST
    other.send(b.mav.MAVLink_command_long_message(1, 1, 176, 0, INF, 0, 0, 0, 0, 0, 0))
    b.run()
    theirs = other.received()
    assert [m.result for m in theirs if m.get_type() == "COMMAND_ACK"] == [
        b.mav.MAV_RESULT_DENIED]
    assert any("base mode must be a whole number" in t for t in texts(b, theirs))
    assert not texts(b, b.received())  # not told to the first station
    (bucket,) = [v for (_, a), v in b.v.told.items() if a[1] == b.raw.getsockname()[1]]
    bucket.tokens = 1.0  # as after a quiet while
    b.command(176, NAN)
    assert any("more notice(s) suppressed" in t for t in texts(b, b.received()))


def test_one_flood_datagram_costs_one_bounded_pass(bench):
    b = bench()
    frame = b.codec.encode(b.mav.MAVLink_param_request_list_message(1, 1))
    flood = frame * (65000 // len(frame))  # ~4600 list requests in one datagram
    b.sendraw(flood)
    b.run(passes=1, periods=0)
    assert b.v.links[0].codec.dropped["overflow"] == 1  # the rest of it never parsed
    assert b.command(512, b.mav.MAVLINK_MSG_ID_HEARTBEAT) == b.mav.MAV_RESULT_ACCEPTED
    values = []
    wait_until(lambda: (b.run(periods=0, passes=1), values.extend(
        m.param_index for m in b.received() if m.get_type() == "PARAM_VALUE"),
        len(values) >= len(b.v.params))[-1])
    assert sorted(values) == list(range(len(b.v.params)))  # one paced list, complete
    assert FRAMES_PER_DATAGRAM < len(flood) // len(frame)


def test_frames_replayed_on_another_link_with_the_same_key_are_refused(bench):
    key = signing_key("shared")
    b = bench(sign=key, links=2)
    arm = b.codec.encode(b.mav.MAVLink_command_long_message(1, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0))
    disarm = b.codec.encode(b.mav.MAVLink_command_long_message(1, 1, 400, 0, 0, 0, 0, 0, 0,
                                                               0, 0))
    b.sendraw(arm, link=0)
    b.run()
    assert b.v.armed
    b.sendraw(disarm, link=0)
    b.run()
    assert not b.v.armed
    b.sendraw(arm, link=1)  # the captured ARM, replayed to the other port
    b.run()
    assert not b.v.armed
    assert b.v.links[1].codec.dropped["unsigned"] == 1


def test_the_vehicles_own_frames_are_refused(bench):
    key = signing_key("own")
    b = bench(sign=key, links=2)
    b.run(periods=1)  # the vehicle sends its HEARTBEAT to the ground
    ours = next(m for m in b.received() if m.get_type() == "HEARTBEAT")
    b.sendraw(ours.get_msgbuf(), link=1)  # its own frame, sent back from another port
    mirror = Codec(1, 1, key)  # the vehicle's identity and key, with a fresh timestamp
    mirror.signing.timestamp = b.v.links[0].codec.signing.timestamp + 1000
    b.sendraw(mirror.encode(b.mav.MAVLink_command_long_message(1, 1, 400, 0, 1, 0, 0, 0, 0,
                                                               0, 0)), link=1)
    b.run()
    assert not b.v.armed
    assert b.v.links[1].codec.dropped["own_system"] == 2
    assert not b.v.links[1].peers  # no station heard: telemetry not redirected


def test_a_forged_frame_cannot_advance_the_senders_stream(bench):
    key = signing_key("forge")
    b = bench(sign=key)
    cmd = b.mav.MAVLink_command_long_message(1, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0)
    legit = b.codec.encode(cmd)
    forger = Codec(255, 190, bytes(32))  # wrong key, same stream, far-future timestamp
    forger.signing.timestamp = b.codec.signing.timestamp + 10**9
    b.sendraw(legit + forger.encode(cmd))  # in one datagram, after the real frame
    b.run()
    assert b.v.armed
    b.command(400, 0)
    assert not b.v.armed  # the real sender's next frame is still accepted


def test_the_clock_re_pins_instead_of_racing_after_an_overrun(monkeypatch):
    now = [100.0]
    monkeypatch.setattr(clock_module.time, "monotonic", lambda: now[0])
    c = Clock(1000, lockstep=False)
    c.start()
    now[0] += 1.0  # one second stalled
    c.tick()
    assert c.slips == 1 and c.deadline_misses == 1
    ready = 0
    while c.ready() and ready < 10:  # no burst of catch-up periods
        c.tick()
        ready += 1
    assert ready <= 1
    now[0] += (MAX_LAG_PERIODS - 1) * 1e-3  # a smaller lag is still caught up, not slipped
    c.tick()
    assert c.slips == 1


def test_handler_state_survives_a_burst_of_valid_commands(bench):
    b = bench(start=(0.0, -2.0))
    mav = b.mav
    for mode in (4, 6):  # AUTO then OFFBOARD (no setpoint: refused), interleaved with arms
        b.send(mav.MAVLink_command_long_message(1, 1, 176, 0, 1, mode, 3, 0, 0, 0, 0),
               mav.MAVLink_command_long_message(1, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0))
    b.run(periods=5)
    assert b.v.armed and b.v.internal_errors == 0
    assert np.isfinite(b.v.x).all()


def hovers(b, periods: int = 500) -> bool:
    """Still armed after `periods` more, within 5 cm of the 2 m it hovers at."""
    b.run(periods=periods, passes=0)
    return b.v.armed and abs(b.v.x[b.v.axes[-1]] + 2.0) < 0.05


def test_a_dead_controller_task_is_replaced_and_the_flight_goes_on(bench):
    """A task that crashed cut the motors in flight: the vehicle flies on with its own
    copy of the controller, says so, and starts a new task, which flies again from the
    next arming."""
    b = bench(start=(0.0, -2.0), lockstep=False)
    assert b.command(400, 1) == b.mav.MAV_RESULT_ACCEPTED
    flying_the_task(b)
    dead = b.v.task.pid
    os.kill(dead, signal.SIGKILL)
    wait_until(lambda: not b.v.task.alive)  # else the watchdog may see it first, as stuck
    deadline = time.monotonic() + 10
    while not b.v.task_lost and time.monotonic() < deadline:
        b.run(periods=1, passes=0)
    assert any(re.search(r"controller task's process ended .*: flying on with the "
                         r"vehicle's own controller", t) for t in texts(b, b.received()))
    steps = b.v.control_steps
    assert hovers(b) and b.v.control_steps >= steps + 500  # every period, in the loop
    wait_until(lambda: b.v.task.alive and b.v.task.pid != dead)
    b.command(400, 0, FORCE_ARM)
    assert b.command(400, 1, FORCE_ARM) == b.mav.MAV_RESULT_ACCEPTED
    wait_until(lambda: (b.run(periods=1, passes=0), b.v.task.stepping)[1])
    flying_the_task(b)
    assert not b.v.task_lost and hovers(b, 200)


def flying_the_task(b) -> None:
    """Wait for the task to take the steps (it is up and built a little after start)."""
    wait_until(lambda: (b.run(periods=1, passes=0), b.v.task.busy_since_us is not None)[1])


def test_a_stuck_controller_task_is_replaced_within_its_timeout(bench):
    b = bench(start=(0.0, -2.0), lockstep=False)
    assert b.command(400, 1) == b.mav.MAV_RESULT_ACCEPTED
    flying_the_task(b)
    stuck = b.v.task.pid
    os.kill(stuck, signal.SIGSTOP)
    wait_until(lambda: process_state(stuck) == "T")
    b.run(periods=vehicle_module.CONTROL_TIMEOUT_MIN_US // 1000 + 10)
    assert b.v.task_lost
    assert any("controller task not responding" in t for t in texts(b, b.received()))
    assert hovers(b)
    assert b.v.task.pid != stuck and _gone(stuck)  # started afresh; the stuck one killed


def _gone(pid: int) -> bool:
    return process_state(pid) in (None, "Z")


@contextlib.contextmanager
def deadline(seconds: int):
    """Raise TimeoutError in this thread after `seconds` of wall time, even inside a
    blocking system call (the loop blocked forever on a full pipe)."""
    def expired(*_):
        raise TimeoutError(f"still running after {seconds} s")
    old = signal.signal(signal.SIGALRM, expired)
    signal.alarm(seconds)
    try:
        yield
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, old)


def test_the_loop_never_blocks_on_a_stopped_controller_task(bench):
    """With the task stopped, 300 PARAM_SETs filled its pipe and the loop blocked for
    good: no heartbeat, no physics, no watchdog. Every one is answered, and the watchdog
    replaces the task."""
    b = bench(start=(0.0, -2.0), lockstep=False)
    wait_until(lambda: (b.run(periods=1, passes=0), b.v.task.stepping)[1])
    stuck = b.v.task.pid
    os.kill(stuck, signal.SIGSTOP)
    wait_until(lambda: process_state(stuck) == "T")
    echoes = []
    with deadline(60):
        for i in range(300):
            b.send(b.mav.MAVLink_param_set_message(1, 1, b"EB_KP", 50.0 + i % 2, 9))
            b.run(periods=1)
            echoes += [m for m in b.received() if m.get_type() == "PARAM_VALUE"]
        b.run(periods=vehicle_module.TASK_START_TIMEOUT_US // 1000 + 10, passes=0)
    assert len(echoes) == 300 and b.v.params["EB_KP"] == 51.0
    assert b.v.task.pid != stuck and _gone(stuck)
    wait_until(lambda: (b.run(periods=1, passes=0), b.v.task.stepping)[1])


def test_arming_in_the_air_in_real_time_flies_a_command_from_the_first_period(bench):
    """The first step after arming runs in the period: without it the plant fell freely
    (0.67 m/s after 68 ms for MPC-DC) until the task's first result came."""
    b = bench(start=(0.0, -2.0), lockstep=False)
    assert b.command(400, 1) == b.mav.MAV_RESULT_ACCEPTED
    b.run(periods=50)
    vz = b.v.x[b.v.air.state_fields.index("vz")]
    assert abs(vz) < 0.05, vz  # free fall: 0.49 m/s after 50 ms


def test_the_status_of_a_solver_that_counts_no_iterations_is_sent(bench):
    """IPOPT (ipopt-c) reports -1 iterations; packing it into the uint8 field crashed the
    vehicle."""
    b = bench(start=(0.0, -2.0), controller="mpc-dc")
    param_echo(b, "QC_SOLVER", float(VEHICLE_SOLVERS.index("ipopt-c")))
    assert b.v.solver == "ipopt-c"
    assert b.command(511, b.mav.MAVLINK_MSG_ID_QUADCBF_CONTROLLER_STATUS, 1000) == \
        b.mav.MAV_RESULT_ACCEPTED
    assert b.command(400, 1) == b.mav.MAV_RESULT_ACCEPTED
    b.run(periods=1)
    status = b.until(lambda m: m.get_type() == "QUADCBF_CONTROLLER_STATUS", "a status")
    assert status.solver_iterations == 0 and b.v.internal_errors == 0


def test_switching_controllers_back_and_forth_builds_each_once(bench, monkeypatch):
    """400 QC_CTRL switches kept the loop busy for 2.65 s, an MPC built at each: an
    airframe switched away from unflown is kept, and switching back reuses it, with the
    parameters set meanwhile."""
    b = bench()
    built = []
    monkeypatch.setattr(vehicle_module, "Airframe",
                        lambda *a, **k: built.append(a[0]) or Airframe(*a, **k))
    mpc = float(b.v.controllers.index("mpc-dc"))
    for i in range(400):
        b.send(b.mav.MAVLink_param_set_message(1, 1, b"QC_CTRL", mpc * (i % 2 == 0), 9))
        if i == 201:
            b.send(b.mav.MAVLink_param_set_message(1, 1, b"DC_DELTA", 0.5, 9))
        b.run(periods=0, passes=1)
    assert b.v.controller == "cbf-eb" and built == ["mpc-dc"]
    param_echo(b, "QC_CTRL", mpc)
    assert b.v.air.ctrl.params["delta"] == np.float32(0.5) and built == ["mpc-dc"]
    b.command(400, 1)
    b.run(periods=1)
    param_echo(b, "QC_CTRL", 0.0)  # refused in flight
    b.command(400, 0, FORCE_ARM)
    param_echo(b, "QC_CTRL", 0.0)
    param_echo(b, "QC_CTRL", mpc)  # the flown one is not reused: built afresh
    assert built == ["mpc-dc", "mpc-dc"]


def test_hold_and_setpoint_references_evaluate_many_times_as_one_at_a_time():
    """An MPC step evaluates its horizon's reference at an array of times: the vehicle's
    own references give, time by time, the floats of one call per time."""
    from firmware_sim.navigator import Hold, Setpoint
    from harness.scenario import reference_at
    t = np.linspace(0.0, 4.5, 46)
    for ref in (Hold([1.0, -2.0]), Setpoint(np.array([1.0, -2.0]), np.array([0.3, -0.1]),
                                            np.array([0.05, 0.02]), 0)):
        np.testing.assert_array_equal(reference_at(ref, t, 2),
                                      [reference_at(ref, s, 2) for s in t])


# ---- links: replies, telemetry, bounded work ------------------------------------------

def test_replies_go_to_the_sender_and_telemetry_to_every_station(bench):
    """A 20k/s HEARTBEAT flood from a second station's port took the ACKs and the
    telemetry (the link replied to the last sender): each command's ACK goes to its
    sender, telemetry to both, and the flood's repeated HEARTBEATs are dropped unparsed."""
    b = bench()
    mav = b.mav
    flood = b.station()
    beat = flood.codec.encode(mav.MAVLink_heartbeat_message(mav.MAV_TYPE_GCS, 8, 0, 0, 0, 3))
    for k in range(10):
        for _ in range(200):
            flood.sock.sendto(beat, ("127.0.0.1", b.ports[0]))
        assert b.command(400, k % 2) == mav.MAV_RESULT_ACCEPTED  # each ACK, to us
        b.run(periods=100, passes=4)
    ours, theirs = b.received(), flood.received()
    assert not [m for m in theirs if m.get_type() == "COMMAND_ACK"]
    for got in (ours, theirs):
        assert sum(m.get_type() == "ATTITUDE" for m in got) >= 9  # 10 Hz over 1 s
    assert b.v.links[0].codec.dropped["repeated_heartbeat"] > 1000


def test_a_station_beyond_the_peer_table_is_answered_but_gets_no_telemetry(bench):
    b = bench()
    stations = [b.station() for _ in range(MAX_PEERS + 1)]
    for s in stations:
        s.send(b.mav.MAVLink_command_long_message(1, 1, 512, 0, 0, 0, 0, 0, 0, 0, 0))
        b.run(periods=0, passes=2)
    b.run(periods=200)
    late = stations[-1].received()
    assert [m.get_type() for m in late].count("COMMAND_ACK") == 1  # answered
    assert not any(m.get_type() == "ATTITUDE" for m in late)  # the first come keep theirs
    assert all(any(m.get_type() == "ATTITUDE" for m in s.received()) for s in stations[:2])


def test_a_service_pass_is_bounded_in_time_not_in_frames(bench, monkeypatch):
    """The work budget counted frames (10k valid PARAM_SETs/s in flight: 4–5 s without a
    HEARTBEAT): with no time to spare a pass answers one datagram and leaves the rest."""
    b = bench()
    monkeypatch.setattr(vehicle_module, "SERVICE_BUDGET_S", 0.0)
    for _ in range(10):
        b.send(b.mav.MAVLink_param_set_message(1, 1, b"EB_KP", 61.0, 9))
    b.run(periods=0, passes=1)
    assert [m.get_type() for m in b.received()].count("PARAM_VALUE") == 1
    assert b.v._busy  # and the loop comes back for the rest without sleeping
    b.run(periods=0, passes=9)
    assert [m.get_type() for m in b.received()].count("PARAM_VALUE") == 9


def test_a_flood_from_one_station_does_not_hold_back_another(bench, monkeypatch):
    """The link read datagrams in arrival order, so a command waited behind a flood of
    valid frames from another port, or was lost when the kernel buffer filled: the
    stations take turns, and the flood's excess is dropped as it is read."""
    b = bench()
    monkeypatch.setattr(vehicle_module, "SERVICE_BUDGET_S", 0.0)  # a datagram a pass
    flood = b.station()
    for _ in range(1000):
        flood.send(b.mav.MAVLink_param_set_message(1, 1, b"EB_KP", 61.0, 9))
    b.send(b.mav.MAVLink_command_long_message(1, 1, 512, 0, 0, 0, 0, 0, 0, 0, 0))
    acks = []
    for _ in range(-(-1001 // READ_MAX) + 2):  # the reads to reach it, then its turn
        b.run(periods=0, passes=1)
        acks += [m for m in b.received() if m.get_type() == "COMMAND_ACK"]
    assert len(acks) == 1
    assert b.v.links[0].codec.dropped["flood"] >= 1000 - QUEUE_PER_STATION - 4


def test_telemetry_is_bounded_in_time_and_every_stream_gets_its_turn(bench, monkeypatch):
    """All streams at 1 kHz on a link ran the vehicle at 0.31× real time: in real time a
    period sends what its budget allows, and the streams left over go first next time."""
    b = bench(lockstep=False)
    monkeypatch.setattr(vehicle_module, "TELEMETRY_BUDGET_S", 0.0)
    streams = [(name, s) for name, s in b.v.links[0].streams.items()
               if name != "QUADCBF_CONTROLLER_STATUS"]
    for _, s in streams:
        s.interval_us = 1000
    b.received()
    b.run(periods=3 * len(streams), passes=0)
    kinds = [m.get_type() for m in b.received() if m.get_type() != "STATUSTEXT"]
    assert len(kinds) == 3 * len(streams)  # one a period
    assert {name: kinds.count(name) for name, _ in streams} == {name: 3 for name, _ in streams}


def test_parameter_lists_cannot_be_amplified(bench):
    """PARAM_REQUEST_LIST re-requests amplified about 100× (22k PARAM_VALUE/s to the
    requester, a reflector): one list per station at a time, none again for
    PARAM_LIST_HOLDOFF_S after it ended, MAX_PARAM_LISTS going out at once."""
    b = bench()
    request = b.mav.MAVLink_param_request_list_message(1, 1)
    n = len(b.v.params)
    values = []

    def listen():
        b.run(periods=0, passes=1)
        values.extend(m.param_index for m in b.received() if m.get_type() == "PARAM_VALUE")
        return len(values) >= n
    b.send(request)
    wait_until(listen)
    for _ in range(50):  # right after the list: not sent again
        b.send(request)
        listen()
    assert sorted(values) == list(range(n))
    others = [b.station() for _ in range(vehicle_module.MAX_PARAM_LISTS + 1)]
    for s in others:
        s.send(request)
        b.run(periods=0, passes=1)
    lists = b.v.param_lists[b.v.links[0]]
    assert len(lists.going) == vehicle_module.MAX_PARAM_LISTS
    assert any("parameter list refused" in t for t in texts(b, others[-1].received()))
    lists.ended = {a: t - vehicle_module.PARAM_LIST_HOLDOFF_S for a, t in lists.ended.items()}
    ours = ("127.0.0.1", b.raw.getsockname()[1])
    lists.going.pop(next(iter(lists.going)))  # one of the others' is done: a place
    b.send(request)  # and our holdoff is over: a list again
    b.run(periods=0, passes=1)
    assert ours in lists.going


def test_a_grant_far_past_the_clock_is_refused(bench):
    """An unsigned lockstep grant of 2^62 ran the clock away for good."""
    b = bench()
    b.send(b.mav.MAVLink_quadcbf_lockstep_message(2 ** 62, 1, 1))
    b.run(periods=0)
    assert b.v.clock.granted_us == 0
    assert any("lockstep grant refused" in t for t in texts(b, b.received()))
    b.send(b.mav.MAVLink_quadcbf_lockstep_message(1000, 1, 1))
    b.run(periods=0)
    assert b.v.clock.granted_us == 1000


def test_chunked_texts_are_cut_at_character_boundaries(bench):
    """Chunked STATUSTEXTs cut UTF-8 in half: every chunk is valid UTF-8 by itself."""
    text = "δ ≥ 0.2 — " * 30
    chunks = vehicle_module.utf8_chunks(text, vehicle_module.STATUSTEXT_MAX,
                                        vehicle_module.STATUSTEXT_CHUNKS)
    assert all(len(c) <= vehicle_module.STATUSTEXT_MAX for c in chunks)
    assert len(chunks) == vehicle_module.STATUSTEXT_CHUNKS
    joined = "".join(c.decode() for c in chunks)  # strict: raises on a cut character
    assert text.startswith(joined) and len(joined.encode()) > 190
    b = bench()
    b.v.say(b.mav.MAV_SEVERITY_CRITICAL, text)
    raw = [m for m in b.received() if m.get_type() == "STATUSTEXT"]
    assert [m.id for m in raw] == [raw[0].id] * len(chunks) and raw[0].id != 0


# ---- missions, as PX4 runs them --------------------------------------------------------

def upload_as(b, station, items, mission_type: int = 0, interleave=None, seen=None) -> int:
    """upload() from another station (its own port); `interleave()` after each item, and
    what the station received meanwhile added to `seen`."""
    mav = b.mav
    station.send(mav.MAVLink_mission_count_message(1, 1, len(items), mission_type))
    for _ in range(50 * (len(items) + 1)):
        b.run(periods=0, passes=1)
        got = station.received()
        if seen is not None:
            seen.extend(got)
        for m in got:
            if m.get_type() == "MISSION_ACK":
                return m.type
            if m.get_type() == "MISSION_REQUEST_INT":
                station.send(items[m.seq])
                if interleave is not None:
                    interleave()
    raise AssertionError("upload did not end")


def line(mav, *xs, z=-2.0):
    return [mission_item(mav, i, 16, (x, 0.0, z)) for i, x in enumerate(xs)]


def test_two_stations_with_the_same_ids_cannot_mix_one_mission(bench):
    """Two stations with the same ids on two ports uploading at once stored a mixed
    mission, ACCEPTED: the transfer is its sender's (address included); the other's
    MISSION_COUNT is refused as PX4 refuses it (MAV_MISSION_ERROR), its items ignored."""
    b = bench()
    mav = b.mav
    other = b.station()  # the same system and component ids, another port
    ours, theirs = line(mav, 1.0, 2.0, 3.0), line(mav, 10.0, 20.0, 30.0, z=-5.0)
    answers = []

    def meddle():
        other.send(mav.MAVLink_mission_count_message(1, 1, 3, 0), *theirs)
        answers.extend(m.type for m in other.received() if m.get_type() == "MISSION_ACK")
    assert upload_as(b, b.station(), ours, interleave=meddle) == mav.MAV_MISSION_ACCEPTED
    assert answers and set(answers) == {mav.MAV_MISSION_ERROR}
    assert [i.x for i in b.v.mission_items()] == [i.x for i in ours]


def test_an_upload_begun_on_the_ground_is_not_committed_in_flight(bench):
    b = bench(start=(0.0, -2.0))
    mav = b.mav
    first = line(mav, 5.0)
    assert upload(b, first) == mav.MAV_MISSION_ACCEPTED
    station = b.station()

    def take_off():
        if not b.v.armed:
            b.command(176, 1, 4, 4)  # AUTO.MISSION, the stored one
            b.command(400, 1)
    seen = []
    assert upload_as(b, station, line(mav, 8.0, 9.0), interleave=take_off, seen=seen) == \
        mav.MAV_MISSION_DENIED
    assert b.v.armed and b.v.mode == MODE_OF["MISSION"]
    assert [i.x for i in b.v.mission_items()] == [first[0].x]
    assert any("mission upload refused: the mission is being flown" in t
               for t in texts(b, seen))


def reached(b, seq: int, periods: int = 20_000) -> None:
    for _ in range(periods // 100):
        b.run(periods=100, passes=1)
        if any(m.get_type() == "MISSION_ITEM_REACHED" and m.seq == seq
               for m in b.received()):
            return
    raise AssertionError(f"item {seq} not reached")


def test_a_mission_resumes_at_its_current_item_and_restarts_after_a_landing(bench):
    """Resume restarted at item 0: as PX4, a mission left and entered again goes on from
    its current item, from where the vehicle is; flown to its end and disarmed since, it
    starts again from item 0."""
    b = bench(start=(0.0, -2.0))
    mav = b.mav
    assert upload(b, line(mav, 2.0, 4.0, 6.0)) == mav.MAV_MISSION_ACCEPTED
    b.command(176, 1, 4, 4)
    b.command(400, 1)
    reached(b, 0)
    b.command(176, 1, 4, 3)  # LOITER
    b.run(periods=200)
    here = b.v.x[b.v.axes].copy()
    b.received()
    assert b.command(176, 1, 4, 4) == mav.MAV_RESULT_ACCEPTED
    assert any("mission started at item 1" in t for t in texts(b, b.received()))
    assert b.v.mission_segments == [1, 2]
    np.testing.assert_array_equal(b.v.trajectory.points_m[0], here)
    np.testing.assert_allclose(b.v.trajectory.points_m[1], [4.0, -2.0])
    reached(b, 2)
    b.command(400, 0, FORCE_ARM)
    wait_until(lambda: (b.run(periods=10, passes=0), navigator.on_ground(b.v))[1])
    b.command(176, 1, 4, 4)
    b.command(400, 1)  # landed since: from item 0 again
    assert b.v.mission_segments == [0, 1, 2]


def test_mission_set_current_is_flown_at_once(bench):
    """MISSION_SET_CURRENT was echoed but not flown: in flight the mission turns to the
    item at once, from where the vehicle is; a missing item is refused."""
    b = bench(start=(0.0, -2.0))
    mav = b.mav
    assert upload(b, line(mav, 2.0, 4.0, 6.0)) == mav.MAV_MISSION_ACCEPTED
    b.command(176, 1, 4, 4)
    b.command(400, 1)
    b.run(periods=500)
    b.received()
    b.send(mav.MAVLink_mission_set_current_message(1, 1, 2))
    current = b.until(lambda m: m.get_type() == "MISSION_CURRENT", "MISSION_CURRENT")
    assert current.seq == 2 and b.v.mission_segments == [2]
    np.testing.assert_allclose(b.v.trajectory.points_m[-1], [6.0, -2.0])
    assert len(b.v.trajectory.points_m) == 2  # straight there
    b.received()
    b.send(mav.MAVLink_mission_set_current_message(1, 1, 3))
    assert b.until(lambda m: m.get_type() == "MISSION_CURRENT", "MISSION_CURRENT").seq == 2
    assert any("no item 3" in t for t in texts(b, b.received()))


def test_mission_start_without_a_mission_is_denied(bench):
    b = bench(start=(0.0, -2.0))
    mav = b.mav
    assert b.command(mav.MAV_CMD_MISSION_START) == mav.MAV_RESULT_DENIED
    assert b.command(176, 1, 4, 4) == mav.MAV_RESULT_DENIED  # nor the mode
    b.command(400, 1)
    assert b.command(mav.MAV_CMD_MISSION_START) == mav.MAV_RESULT_DENIED
    assert b.v.mode == MODE_OF["LOITER"]
    assert any("no mission waypoint uploaded" in t for t in texts(b, b.received()))


# ---- the envelope on the flown reference and on the vehicle ----------------------------

def offboard(b, position, velocity=(0.0, 0.0, 0.0), acceleration=(0.0, 0.0, 0.0)) -> None:
    b.send(b.mav.MAVLink_set_position_target_local_ned_message(
        0, 1, 1, b.mav.MAV_FRAME_LOCAL_NED, 0b110000000000, *position, *velocity,
        *acceleration, 0, 0))
    b.run(periods=1)
    b.command(176, 1, 6, 0)
    assert b.v.mode == MODE_OF["OFFBOARD"]


def test_an_extrapolated_setpoint_that_leaves_the_envelope_is_a_failsafe(bench):
    """One setpoint at the limits, extrapolated, flew to 4,396 m at 420 m/s in 20 s with
    no text: the geofence holds the vehicle where the setpoint leaves the envelope."""
    b = bench(start=(0.0, -498.0))
    param_echo(b, "COM_OF_LOSS_T", 60.0)  # the one setpoint is not "lost" meanwhile
    b.command(400, 1)
    offboard(b, (0.0, 0.0, -498.0), velocity=(0.0, 0.0, -1.0))  # 1 m/s up, 2 m to go
    b.run(periods=3000)
    assert b.v.mode == MODE_OF["LOITER"]
    assert any("geofence: the setpoint, extrapolated, leaves the envelope (altitude 500"
               in t for t in texts(b, b.received()))
    b.run(periods=3000)
    assert -500.0 - FENCE_MARGIN_M < b.v.x[b.v.axes[-1]] < -499.0
    b.command(400, 0, FORCE_ARM)  # falls 500 m otherwise; a fresh vehicle for speed:
    b = bench(start=(0.0, -2.0))
    b.command(400, 1)
    offboard(b, (0.0, 0.0, -2.0), velocity=(15.0, 0.0, 0.0), acceleration=(20.0, 0.0, 0.0))
    b.run(periods=400)  # 20 m/s after 0.25 s
    assert b.v.mode == MODE_OF["LOITER"]
    assert any("speed 2" in t and "above 20 m/s" in t for t in texts(b, b.received()))


def test_the_vehicle_outside_the_envelope_is_held_at_its_edge(bench):
    b = bench(start=(0.0, -499.0))
    b.command(400, 1)
    b.run(periods=10)
    sf = b.v.air.state_fields
    b.v.x[sf.index("z")], b.v.x[sf.index("vz")] = -502.0, -3.0  # overshot, climbing
    b.run(periods=4000)
    assert any("geofence: the vehicle is outside the envelope (altitude 50" in t
               for t in texts(b, b.received()))
    assert b.v.mode == MODE_OF["LOITER"] and not b.v.fence_breached
    np.testing.assert_allclose(b.v.trajectory.end, [0.0, -500.0])
    assert abs(b.v.x[sf.index("z")] + 500.0) < 0.1
