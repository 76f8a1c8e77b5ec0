"""The SITL vehicle over MAVLink, spawned on loopback with ephemeral ports.

Every wait is bounded (harness.ground raises GroundError on a timeout). Vehicles run in
lockstep unless a test is about real time, so what they do between two ground messages
is fixed by the simulation clock, not by how busy the machine is.
"""

from __future__ import annotations

import contextlib
import json
import os
import re
import select
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from conftest import process_state, wait_until
from pymavlink import mavutil

from firmware_sim.codec import Codec
from firmware_sim.mission import item_position, mission_reference
from harness import cli, metrics, report, scenario
from harness.fly import fly, wire_rounded
from harness.ground import ROOT, mission_item, spawn_vehicle, spawned, stop_vehicle
from harness.protocol import Home
from harness.simulate import simulate

# Telemetry is float32: |x| ≤ 20 m is sent to within 0.95e-6 m. Lockstep flights whose
# obstacles are sent once (the vehicle predicts them) must match the offline simulation
# of the wire-rounded scenario to that resolution.
EQUIVALENCE_TOL_M = 2e-6
EQUIVALENCE_CASES = [("static-2d", "cbf-eb"), ("moving-2d", "cbf-cb"),
                     ("static-2d", "mpc-dc"), ("moving-2d", "mpc-cbf")]


def mode_of(hb) -> str:
    return mavutil.interpret_px4_mode(hb.base_mode, hb.custom_mode)


def heartbeat(gs, accept=lambda hb: True, timeout_s=3.0):
    return gs.wait(lambda m: m.get_type() == "HEARTBEAT" and m.type != gs.mav.MAV_TYPE_GCS
                   and accept(m), "vehicle HEARTBEAT", timeout_s)


def statustext(gs, fragment: str, timeout_s=3.0) -> str:
    """The first STATUSTEXT (chunks joined) containing fragment, waiting for it: name the
    fragment the test asserts, not a prefix that another text may share."""
    def found():
        return next((s for s in gs.statustexts if fragment in s), None)
    if found() is None:
        gs.wait(lambda m: found() is not None, f"STATUSTEXT with {fragment!r}", timeout_s)
    return found()


def test_heartbeat_identity_and_px4_mode_encoding():
    with spawned("--lockstep") as gs:
        hb = heartbeat(gs)
        mav = gs.mav
        assert gs.target == (1, 1)
        assert (hb.type, hb.autopilot) == (mav.MAV_TYPE_QUADROTOR, mav.MAV_AUTOPILOT_PX4)
        assert hb.base_mode & mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
        assert hb.system_status == mav.MAV_STATE_STANDBY
        assert mode_of(hb) == "LOITER"
        assert gs.upload_mission([mission_item(mav, 0, mav.MAV_CMD_NAV_WAYPOINT,
                                               (1.0, 0.0, -1.0))]) == mav.MAV_MISSION_ACCEPTED
        gs.set_mode("MISSION")
        assert mode_of(heartbeat(gs, lambda hb: mode_of(hb) != "LOITER")) == "MISSION"


def test_commands_arm_disarm_retry_and_unknown():
    with spawned("--lockstep") as gs:
        mav = gs.mav
        assert gs.command(mav.MAV_CMD_COMPONENT_ARM_DISARM, 1) == mav.MAV_RESULT_ACCEPTED
        hb = heartbeat(gs, lambda hb: hb.base_mode & mav.MAV_MODE_FLAG_SAFETY_ARMED)
        assert hb.system_status == mav.MAV_STATE_ACTIVE
        # a retry of the same command is idempotent: accepted again, still armed
        assert gs.command(mav.MAV_CMD_COMPONENT_ARM_DISARM, 1) == mav.MAV_RESULT_ACCEPTED
        assert gs.command(31337) == mav.MAV_RESULT_UNSUPPORTED
        gs.require(mav.MAV_CMD_REQUEST_MESSAGE, mav.MAVLINK_MSG_ID_AUTOPILOT_VERSION)
        av = gs.wait(lambda m: m.get_type() == "AUTOPILOT_VERSION", "AUTOPILOT_VERSION")
        assert av.capabilities & mav.MAV_PROTOCOL_CAPABILITY_MAVLINK2
        gs.arm(False)
        heartbeat(gs, lambda hb: not hb.base_mode & mav.MAV_MODE_FLAG_SAFETY_ARMED)


def test_unsupported_modes_are_denied_with_a_reason():
    with spawned("--lockstep") as gs:
        mav = gs.mav
        base, main, sub = mavutil.px4_map["MANUAL"]
        assert gs.command(mav.MAV_CMD_DO_SET_MODE, base, main, sub) == mav.MAV_RESULT_DENIED
        statustext(gs, "not supported")
        base, main, sub = mavutil.px4_map["OFFBOARD"]
        assert gs.command(mav.MAV_CMD_DO_SET_MODE, base, main, sub) == mav.MAV_RESULT_DENIED
        statustext(gs, "stream setpoints")


def test_parameter_list_set_refuse_and_read_by_index():
    with spawned("--lockstep") as gs:
        table = gs.param_list()
        assert {"QC_CTRL", "COM_OF_LOSS_T", "NAV_DLL_ACT", "EB_DELTA", "DC_GAMMA"} <= set(table)
        assert gs.param_set("EB_DELTA", 0.3) == pytest.approx(0.3, rel=1e-7)
        assert gs.param_set("EB_DELTA", -1.0) == pytest.approx(0.3, rel=1e-7)  # refused
        statustext(gs, "PARAM_SET refused")
        gs.arm()
        assert gs.param_set("QC_CTRL", 2.0) == 0.0  # no controller change in flight
        statustext(gs, "only change while disarmed")
        index = list(table).index("EB_DELTA")
        gs.send(gs.mav.MAVLink_param_request_read_message(*gs.target, b"", index))
        got = gs.wait(lambda m: m.get_type() == "PARAM_VALUE" and m.param_index == index,
                      "PARAM_VALUE by index")
        assert got.param_id == "EB_DELTA" and got.param_count == len(table)


def test_mission_round_trip_rejection_keeps_the_old_mission_and_clear():
    with spawned("--lockstep") as gs:
        mav = gs.mav
        items = [mission_item(mav, 0, mav.MAV_CMD_DO_CHANGE_SPEED, speed=0.5),
                 mission_item(mav, 1, mav.MAV_CMD_NAV_WAYPOINT, (2.0, 0.0, -1.0)),
                 mission_item(mav, 2, mav.MAV_CMD_NAV_WAYPOINT, (4.0, 0.0, -1.5))]
        assert gs.upload_mission(items) == mav.MAV_MISSION_ACCEPTED
        down = gs.download_mission()
        assert [(i.command, i.x, i.z) for i in down] == [(i.command, i.x, i.z) for i in items]
        bad = items[:2] + [mission_item(mav, 2, mav.MAV_CMD_NAV_LOITER_UNLIM, (1, 0, -1))]
        assert gs.upload_mission(bad) == mav.MAV_MISSION_UNSUPPORTED
        statustext(gs, "mission upload rejected")
        assert len(gs.download_mission()) == 3
        assert gs.upload_mission([]) == mav.MAV_MISSION_ACCEPTED
        assert gs.download_mission() == []


def test_mission_items_in_global_frames_become_local_ned():
    mav = Codec().mav
    home = Home()
    item = mav.MAVLink_mission_item_int_message(
        1, 1, 0, mav.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, mav.MAV_CMD_NAV_WAYPOINT, 0, 1,
        0, 0, 0, 0, round((home.lat_deg + 1e-4) * 1e7), round(home.lon_deg * 1e7), 3.0)
    north, east, down = item_position(mav, item, home)
    assert north == pytest.approx(11.13, abs=0.01) and abs(east) < 0.01 and down == -3.0


def test_a_mission_becomes_timed_segments_at_its_speeds():
    mav = Codec().mav
    items = [mission_item(mav, 0, mav.MAV_CMD_NAV_WAYPOINT, (0.0, 0.0, -1.0)),  # here: dropped
             mission_item(mav, 1, mav.MAV_CMD_DO_CHANGE_SPEED, speed=0.5),
             mission_item(mav, 2, mav.MAV_CMD_NAV_WAYPOINT, (2.0, 0.0, -1.0)),
             mission_item(mav, 3, mav.MAV_CMD_NAV_WAYPOINT, (2.0, 5.0, -2.5))]
    ref, ends = mission_reference(mav, items, np.array([0.0, -1.0]), Home(), 1.0, "linear", 2)
    assert ends == [2, 3]  # MISSION_ITEM_REACHED seqs; the east offset is dropped in 2D
    np.testing.assert_allclose(ref.segment_duration_s, [4.0, 3.0])
    p, v, a = ref.evaluate(2.0, 2)
    np.testing.assert_allclose(p, [1.0, -1.0])
    np.testing.assert_allclose(v, [0.5, 0.0])
    np.testing.assert_allclose(ref.evaluate(10.0, 2)[0], [2.0, -2.5])  # held at the end
    assert mission_reference(mav, items[:1], np.array([0.0, -1.0]), Home(), 1.0,
                             "linear", 2) == (None, [])


def test_offboard_setpoint_loss_falls_back_to_hold():
    with spawned("--lockstep") as gs:
        mav = gs.mav
        gs.send(mav.MAVLink_set_position_target_local_ned_message(
            0, *gs.target, mav.MAV_FRAME_LOCAL_NED, 0b110111111000, 1.0, 0, -0.5, 0, 0, 0,
            0, 0, 0, 0, 0))
        gs.arm()
        gs.set_mode("OFFBOARD")
        gs.lockstep_to(900_000)  # 0.9 s of silence: still offboard
        assert mode_of(heartbeat(gs)) == "OFFBOARD"
        gs.lockstep_to(1_200_000)
        assert "failsafe" in statustext(gs, "offboard setpoints lost")
        assert mode_of(heartbeat(gs, lambda hb: mode_of(hb) != "OFFBOARD")) == "LOITER"


def test_gcs_heartbeat_loss_runs_the_configured_action():
    with spawned("--lockstep") as gs:
        gs.param_set("COM_DL_LOSS_T", 1.0)
        gs.param_set("NAV_DLL_ACT", 3.0)  # land
        gs.arm()
        gs.send_heartbeat = False
        gs.lockstep_to(2_000_000)
        assert "failsafe" in statustext(gs, "no GCS heartbeat")
        hb = heartbeat(gs, lambda hb: mode_of(hb) == "LAND")
        assert hb.system_status == gs.mav.MAV_STATE_CRITICAL


@pytest.mark.parametrize("junk", [b"\xfd\x09\x00\x00\x00\xff", bytes(range(256)), b"\xfd" * 300,
                                  b"\xfe\x21" + b"\x00" * 40])
def test_junk_datagrams_never_lose_the_next_command(junk):
    raw = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    raw.bind(("127.0.0.1", 0))
    raw.settimeout(2.0)
    proc, ready = spawn_vehicle("--lockstep", "--no-api", "--gcs-bind", "127.0.0.1:0",
                                "--gcs-remote", f"127.0.0.1:{raw.getsockname()[1]}")
    try:
        vehicle = ("127.0.0.1", ready["ports"]["gcs"])
        codec = Codec(255, 190)
        arm = codec.encode(codec.mav.MAVLink_command_long_message(1, 1, 400, 0, 1, 0, 0, 0,
                                                                  0, 0, 0))
        for _ in range(3):
            raw.sendto(junk, vehicle)
        raw.sendto(arm, vehicle)
        for _ in range(200):  # heartbeats may come first; the ack must come
            msgs = codec.decode(raw.recv(65535))
            if any(m.get_type() == "COMMAND_ACK" and m.command == 400 for m in msgs):
                break
        else:
            pytest.fail("no COMMAND_ACK after the junk")
    finally:
        raw.close()
        stop = stop_vehicle(proc)
    assert sum(stop["dropped"]["gcs"].values()) >= 1  # counted, by reason


def test_signed_link_refuses_unsigned_and_mavlink1_commands():
    with spawned("--lockstep", sign="correct horse") as gs:
        mav = gs.mav
        vehicle = ("127.0.0.1", gs.vehicle_ready["ports"]["gcs"])
        raw = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            unsigned = Codec(255, 190)
            cmd = unsigned.mav.MAVLink_command_long_message(1, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0)
            raw.sendto(unsigned.encode(cmd), vehicle)
            v1 = unsigned.mav.MAVLink(None, srcSystem=255, srcComponent=190)
            v1.WIRE_PROTOCOL_VERSION = "1.0"
            raw.sendto(cmd.pack(v1, force_mavlink1=True), vehicle)
            wrong = Codec(255, 190, signing_key=bytes(32))
            raw.sendto(wrong.encode(cmd), vehicle)
        finally:
            raw.close()
        # the count may arrive split over rate-limited notices (REFUSAL_NOTICE_S apart)
        def refused():
            return sum(int(n) for t in gs.statustexts
                       for n in re.findall(r"link is signed: refused (\d+) unsigned", t))
        gs.wait(lambda m: refused() >= 3, "notices of 3 refused frames", 15.0)
        hb = heartbeat(gs)
        assert not hb.base_mode & mav.MAV_MODE_FLAG_SAFETY_ARMED
        gs.arm()  # the signed station is obeyed
        heartbeat(gs, lambda hb: hb.base_mode & mav.MAV_MODE_FLAG_SAFETY_ARMED)
    assert refused() == 3 and gs.vehicle_stop["dropped"]["gcs"]["unsigned"] == 3


def test_malformed_obstacles_and_setpoints_are_refused_with_a_reason():
    with spawned("--lockstep") as gs:
        mav = gs.mav
        nan = float("nan")
        gs.send(mav.MAVLink_quadcbf_obstacle_message(0, *gs.target, 0, 1, nan, 0, 0, 0, 0, 0,
                                                     0, 0, 0, 0.2))
        statustext(gs, "slot 0 refused: position not finite")
        gs.send(mav.MAVLink_quadcbf_obstacle_message(0, *gs.target, 99, 1, 0, 0, 0, 0, 0, 0,
                                                     0, 0, 0, 0.2))
        statustext(gs, "slot 99 refused")
        gs.send(mav.MAVLink_set_position_target_local_ned_message(
            0, *gs.target, mav.MAV_FRAME_BODY_NED, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0))
        statustext(gs, "only LOCAL_NED")


def test_real_time_mode_paces_and_reports_deadline_misses():
    # Wall time from before the spawn to after the receipt bounds the vehicle's own wall
    # time from above, however late the ground station reads: pacing holds iff sim time
    # ≤ speed × this (plus one physics period).
    t_wall = time.monotonic()
    with spawned("--speed", "4") as gs:
        gs.arm()
        gs.set_interval("QUADCBF_CONTROLLER_STATUS", 100_000)
        last = gs.wait(lambda m: m.get_type() == "QUADCBF_CONTROLLER_STATUS" and
                       m.time_usec >= 1_000_000, "status at t ≥ 1 s", 10.0)
        wall = time.monotonic() - t_wall
        assert last.time_usec * 1e-6 <= 4 * wall + 1e-3
        assert last.decision_time_us > 0
    # the status reports the vehicle's running count, which only grows until its stop
    assert last.deadline_misses <= gs.vehicle_stop["deadline_misses"]


@pytest.fixture(scope="module")
def flights(tmp_path_factory):
    out = tmp_path_factory.mktemp("fly")
    return {(s, c): fly(scenario.load(s), c, out, obstacle_period_s=0.0)
            for s, c in EQUIVALENCE_CASES}


@pytest.mark.parametrize("case", EQUIVALENCE_CASES, ids="/".join)
def test_lockstep_flight_matches_the_offline_simulation(flights, case):
    sc_name, controller = case
    res, run = flights[case]
    off = simulate(wire_rounded(scenario.load(sc_name)), controller)
    assert run["sitl"]["samples_lost"] == 0
    assert len(res.t) == len(off.t)
    np.testing.assert_allclose(res.t, off.t, atol=1e-9)
    assert np.abs(res.position - off.position).max() <= EQUIVALENCE_TOL_M
    assert run["metrics"]["mae"] == pytest.approx(metrics.summary(off)["mae"], abs=1e-6)
    assert run["collisions"] == metrics.collisions(off)
    assert set(report.run_json(off)) <= set(run)  # the same metrics JSON as `simulate`


def test_lockstep_flight_moves_a_held_end_out_of_the_keep_out(tmp_path):
    """The vehicle's control step moves a mission's held end that lies inside a keep-out
    (ClosedFormCBF.held) as the offline simulation does: the flight ends where that one
    does, within 1 m of the end (left on the boundary it rested 1.43 m away). The whole
    flight agrees to 1e-5 m (measured 7.5e-6 m), not EQUIVALENCE_TOL_M: the pass at the
    tilt limit amplifies the float32 rounding of the mission's waypoints (at t = 17.6 s)."""
    sc = scenario.load(Path(__file__).parent / "data" / "held-static-2d-s0-0017.toml")
    res, run = fly(sc, "cbf-cb", tmp_path, obstacle_period_s=0.0)
    off = simulate(wire_rounded(sc), "cbf-cb")
    assert run["sitl"]["samples_lost"] == 0
    assert np.abs(res.position - off.position).max() <= 1e-5
    assert np.abs(res.position[-1] - off.position[-1]).max() <= EQUIVALENCE_TOL_M
    assert np.linalg.norm(res.position[-1] - sc.reference_at(sc.duration_s)[:2]) < 1.0


def test_flight_record_tlog_is_readable_by_pymavlink(flights):
    res, run = flights[("static-2d", "cbf-eb")]
    mavutil.mavlink = Codec().mav  # our dialect, for QUADCBF_* messages
    log = mavutil.mavlink_connection(run["sitl"]["tlog"])
    kinds = {}
    while (m := log.recv_match()) is not None:
        kinds[m.get_type()] = kinds.get(m.get_type(), 0) + 1
    assert kinds["LOCAL_POSITION_NED"] >= len(res.t)
    assert kinds["QUADCBF_CONTROLLER_STATUS"] >= len(res.decision_s)


def test_mpc_solver_failures_fly_the_fallback_and_are_announced(flights):
    res, run = flights[("static-2d", "mpc-dc")]
    assert run["metrics"]["fallbacks"] > 0
    assert any("flying the shifted previous" in s for s in run["sitl"]["statustext"])


def test_bad_vehicle_options_exit_with_a_message():
    r = subprocess.run([sys.executable, "-m", "firmware_sim", "--dim", "2", "--start", "1,2,3"],
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 2 and "start position needs 2 coordinates" in r.stderr
    r = subprocess.run([sys.executable, "-m", "firmware_sim", "--gcs-bind", "nonsense"],
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 2 and "HOST:PORT" in r.stderr
    assert cli.main(["sitl", "--lockstep", "--dim", "3", "--controller", "mpc-dc"]) == 2
    # outside the envelope, or a home no flat earth or int32 altitude holds: exit 2 before
    # the ready line (a real-time vehicle at home 1e12 m ended with exit 1 after it)
    for bad, says in ((["--start", "0,1"], "altitude -1 m outside"),
                      (["--start", "1e9,-1"], "more than 1000 m"),
                      (["--home", "90,0,0"], "latitude within"),
                      (["--home", "0,0,1e12"], "altitude in [-1000, 10000] m AMSL"),
                      (["--ground-depth", "-1"], "ground depth")):
        r = subprocess.run([sys.executable, "-m", "firmware_sim", "--no-api", "--gcs-bind",
                            "127.0.0.1:0", *bad], capture_output=True, text=True, timeout=60)
        assert r.returncode == 2 and says in r.stderr and not r.stdout, bad
    for bad in (["--rt-priority", "1"], ["--rt-priority", "100"],
                ["--rt-priority", "10", "--lockstep"]):
        r = subprocess.run([sys.executable, "-m", "firmware_sim", "--no-api", *bad],
                           capture_output=True, text=True, timeout=60)
        assert r.returncode == 2 and "SCHED_FIFO priority in 2..99" in r.stderr, bad


def test_a_half_signed_set_up_warns_and_binds_the_unsigned_link_to_loopback():
    """`--sign-gcs` alone left the API link unsigned on 0.0.0.0, with no warning (an
    unsigned ARM was accepted there): it binds to loopback by default, and start-up says
    so, or says it is open if told to bind elsewhere."""
    from firmware_sim import cli as sitl_cli
    bind, warning = sitl_cli.binds(sitl_cli.parser().parse_args(["--sign-gcs", "pw"]))
    assert bind == {"gcs": "0.0.0.0:18570", "api": "127.0.0.1:14580"}
    assert "API link is not" in warning and "on loopback only" in warning
    bind, warning = sitl_cli.binds(sitl_cli.parser().parse_args(["--sign-api", "pw"]))
    assert bind["gcs"] == "127.0.0.1:18570" and "GCS link is not" in warning
    assert sitl_cli.binds(sitl_cli.parser().parse_args([])) == (
        {"gcs": "0.0.0.0:18570", "api": "0.0.0.0:14580"}, None)
    proc, ready = spawn_vehicle("--lockstep", "--sign-gcs", "pw", "--gcs-bind", "127.0.0.1:0",
                                "--gcs-remote", "127.0.0.1:9", "--api-bind", "0.0.0.0:0",
                                "--api-remote", "127.0.0.1:9")
    stop = stop_vehicle(proc)
    assert ready["hosts"] == {"gcs": "127.0.0.1", "api": "0.0.0.0"}
    assert "warning: the GCS link is signed and the API link is not" in stop["stderr"]
    assert "open to the network at 0.0.0.0" in stop["stderr"]


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="SCHED_FIFO is Linux")
def test_rt_priority_runs_the_loop_above_the_controller_task_or_says_why_not():
    proc, ready = spawn_vehicle("--rt-priority", "10", "--no-api", "--gcs-bind", "127.0.0.1:0",
                                "--gcs-remote", "127.0.0.1:9")
    try:
        if ready["rt_priority"] == 10:  # granted: root or CAP_SYS_NICE
            assert os.sched_getscheduler(proc.pid) == os.SCHED_FIFO
            assert os.sched_getparam(proc.pid).sched_priority == 10
            (task,) = _children(proc.pid)  # the controller's process, ready before "ready"
            assert os.sched_getscheduler(task) == os.SCHED_FIFO
            assert os.sched_getparam(task).sched_priority == 9
    finally:
        stop = stop_vehicle(proc)
    if ready["rt_priority"] == 0:
        assert "SCHED_FIFO priority 10 not granted" in stop["stderr"]


def _children(pid: int) -> list[int]:
    with open(f"/proc/{pid}/task/{pid}/children") as f:
        return [int(c) for c in f.read().split()]


def _gone(pid: int) -> bool:
    """The process has exited (a zombie not yet reaped by its new parent counts)."""
    return process_state(pid) in (None, "Z")


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="PR_SET_PDEATHSIG is Linux")
def test_a_spawned_vehicle_dies_with_its_parent_even_on_sigkill():
    code = ("import time; from harness.ground import spawn_vehicle; "
            "p, _ = spawn_vehicle('--lockstep', '--no-api', '--gcs-bind', '127.0.0.1:0', "
            "'--gcs-remote', '127.0.0.1:9'); print(p.pid, flush=True); time.sleep(120)")
    parent = subprocess.Popen([sys.executable, "-c", code], cwd=ROOT, stdout=subprocess.PIPE,
                              text=True)
    try:
        ready, _, _ = select.select([parent.stdout], [], [], 60)
        assert ready, "the parent did not spawn its vehicle"
        vehicle = int(parent.stdout.readline())
        assert not _gone(vehicle)
    finally:
        parent.kill()
        parent.wait(timeout=10)
    wait_until(lambda: _gone(vehicle))


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="/proc is Linux")
def test_the_controller_task_dies_with_its_vehicle_even_stopped_and_on_sigkill():
    proc, _ = spawn_vehicle("--no-api", "--gcs-bind", "127.0.0.1:0", "--gcs-remote",
                            "127.0.0.1:9")
    try:
        (task,) = _children(proc.pid)
        os.kill(task, signal.SIGSTOP)  # it cannot read its pipe: only the kernel can end it
    finally:
        proc.kill()
        proc.communicate(timeout=10)
    wait_until(lambda: _gone(task))


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="/proc is Linux")
def test_a_stopped_controller_task_blocks_neither_the_links_nor_sigterm():
    """With the task stopped, ~300 PARAM_SETs filled its pipe: the loop blocked, with no
    heartbeat, no physics, no watchdog, and ignored SIGTERM. Every PARAM_SET is echoed,
    and SIGTERM stops the vehicle with its stop record."""
    raw = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    raw.bind(("127.0.0.1", 0))
    raw.settimeout(0.2)
    proc, ready = spawn_vehicle("--no-api", "--gcs-bind", "127.0.0.1:0",
                                "--gcs-remote", f"127.0.0.1:{raw.getsockname()[1]}")
    try:
        (task,) = _children(proc.pid)
        os.kill(task, signal.SIGSTOP)
        codec = Codec(255, 190)
        vehicle = ("127.0.0.1", ready["ports"]["gcs"])
        echoes = 0
        for burst in range(1, 5):  # bursts of 100, each within a station's queue
            for i in range(100):
                raw.sendto(codec.encode(codec.mav.MAVLink_param_set_message(
                    1, 1, b"EB_KP", 50.0 + i % 2, 9)), vehicle)
            deadline = time.monotonic() + 30
            while echoes < 100 * burst and time.monotonic() < deadline:
                with contextlib.suppress(TimeoutError):
                    echoes += sum(m.get_type() == "PARAM_VALUE"
                                  for m in codec.decode(raw.recv(65535)))
        assert echoes == 400
        proc.terminate()
        proc.wait(timeout=10)
    finally:
        raw.close()
        stop = stop_vehicle(proc)
    assert proc.returncode == 0 and stop["stopped"] and stop["internal_errors"] == 0


def test_sigterm_writes_the_stop_record_even_when_stdout_is_closed():
    proc, _ = spawn_vehicle("--lockstep", "--no-api", "--gcs-bind", "127.0.0.1:0",
                            "--gcs-remote", "127.0.0.1:9")
    proc.stdout.close()  # a parent that stopped listening
    proc.terminate()
    _, err = proc.communicate(timeout=10)
    assert proc.returncode == 0
    record = json.loads(next(ln for ln in err.splitlines() if ln.startswith("{")))
    assert record["stopped"] and record["internal_errors"] == 0
