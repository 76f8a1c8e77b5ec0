"""Property-based fuzzing of the SITL vehicle (hypothesis).

Valid MAVLink 2 frames of every message the vehicle handles, with adversarial field
values (NaN, ±Inf, ±FLT_MAX, integer extremes, the vehicle's own parameter names and
command ids), are sent in bursts to an in-process vehicle in each flight state. After
every burst the vehicle must have caught no handler exception and must obey one valid
command. The codec is fed random and mutated datagrams.

The default run is bounded (the "quadcbf" profile of tests/conftest.py); the long run is
`pytest tests/test_fuzz.py --hypothesis-profile=quadcbf-long` (docs/sitl.md).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from conftest import VehicleBench
from firmware_sim import commander, navigator
from firmware_sim.codec import Codec
from harness.ground import mission_item
from harness.protocol import MODE_OF, signing_key

FLT_MAX = 3.4028234663852886e38
HANDLED = ["HEARTBEAT", "TIMESYNC", "COMMAND_LONG", "COMMAND_INT", "PARAM_REQUEST_LIST",
           "PARAM_REQUEST_READ", "PARAM_SET", "SET_POSITION_TARGET_LOCAL_NED",
           "QUADCBF_OBSTACLE", "QUADCBF_LOCKSTEP", "MISSION_SET_CURRENT",
           "REQUEST_DATA_STREAM", "MISSION_COUNT", "MISSION_ITEM_INT", "MISSION_ITEM",
           "MISSION_REQUEST_LIST", "MISSION_REQUEST_INT", "MISSION_REQUEST",
           "MISSION_CLEAR_ALL", "MISSION_ACK"]
STATES = ["disarmed", "takeoff", "mission", "offboard", "hold"]
INT_RANGE = {"uint8_t": (0, 255), "int8_t": (-128, 127), "uint16_t": (0, 65535),
             "int16_t": (-32768, 32767), "uint32_t": (0, 2**32 - 1),
             "int32_t": (-2**31, 2**31 - 1), "uint64_t": (0, 2**64 - 1),
             "int64_t": (-2**63, 2**63 - 1)}
MAV = Codec(255, 190).mav
COMMANDS = [400, 176, 22, 21, 20, 300, 511, 510, 512, 520]

adversarial_float = st.one_of(
    st.sampled_from([math.nan, math.inf, -math.inf, FLT_MAX, -FLT_MAX, 0.0, -0.0, 1.0, -1.0,
                     0.5, 2.0, -2.0, 1e-45, 21196.0, 4.0, 6.0, 129.0, 1e7]),
    st.floats(width=32))


def integer(kind: str):
    low, high = INT_RANGE[kind]
    return st.one_of(st.sampled_from([low, high, 0, 1]), st.integers(low, high))


def field_values(name: str, kind: str, length: int, param_names: list[str]):
    """A strategy for one field: adversarial values, some aimed at what the vehicle uses."""
    if kind == "char":
        return st.one_of(st.sampled_from([n.encode() for n in param_names]),
                         st.binary(max_size=length))
    if kind == "float":
        return adversarial_float
    if name == "target_system":
        return st.sampled_from([1, 1, 1, 0, 2])
    if name == "target_component":
        return st.sampled_from([1, 1, 0, 190])
    if name == "command":
        return st.one_of(st.sampled_from(COMMANDS), integer(kind))
    if name == "param_type":
        return st.one_of(st.just(MAV.MAV_PARAM_TYPE_REAL32), integer(kind))
    return integer(kind)


@st.composite
def frames(draw, param_names: list[str]):
    """One valid message of a handled type with adversarial fields."""
    name = draw(st.sampled_from(HANDLED))
    cls = getattr(MAV, f"MAVLink_{name.lower()}_message")
    values = [draw(field_values(f, t, n, param_names))
              for f, t, n in zip(cls.fieldnames, cls.fieldtypes, cls.array_lengths)]
    return cls(*values)


def vehicle_in(state: str) -> VehicleBench:
    """A bench vehicle flying in `state`."""
    b = VehicleBench(start=(0.0, -2.0) if state == "hold" else (0.0, 0.0))
    v, mav = b.v, b.mav
    if state == "takeoff":
        commander.arm(v, True, False)
        commander.begin(v, "TAKEOFF")
    elif state == "mission":
        v.missions.lists[0] = [mission_item(mav, 0, 16, (5.0, 0.0, -2.0))]
        commander.set_mode(v, "MISSION")
        commander.arm(v, True, False)
    elif state == "offboard":
        v.setpoint = navigator.Setpoint(v.x[v.axes].copy(), np.zeros(2), np.zeros(2), v.t_us)
        commander.arm(v, True, False)
        commander.begin(v, "OFFBOARD")
    elif state == "hold":
        commander.arm(v, True, False)
    b.run(periods=20)
    return b


def obeys_one_valid_command(b: VehicleBench) -> None:
    """REQUEST_MESSAGE(AUTOPILOT_VERSION) is acknowledged and answered, and LOITER is set."""
    assert b.command(512, MAV.MAVLINK_MSG_ID_AUTOPILOT_VERSION) == MAV.MAV_RESULT_ACCEPTED
    assert b.command(176, 1, 4, 3) == MAV.MAV_RESULT_ACCEPTED  # AUTO.LOITER
    assert b.v.mode == MODE_OF["LOITER"]


@pytest.mark.parametrize("state", STATES)
@settings(suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
@given(data=st.data())
def test_adversarial_frames_never_stop_the_vehicle(state, data):
    b = vehicle_in(state)
    try:
        burst = data.draw(st.lists(frames(b.v.params.names), min_size=1, max_size=24),
                          label="burst")
        packed = data.draw(st.booleans(), label="one datagram")
        if packed:
            b.sendraw(b"".join(b.codec.encode(m) for m in burst))
        else:
            b.send(*burst)
        b.run(periods=data.draw(st.integers(1, 150), label="periods"))
        errors = [m.text for m in b.received() if m.get_type() == "STATUSTEXT"
                  and m.severity == MAV.MAV_SEVERITY_ERROR]
        assert b.v.internal_errors == 0, (errors, burst)
        obeys_one_valid_command(b)
        assert b.v.internal_errors == 0
    finally:
        b.close()


def _valid_datagram(codec: Codec) -> bytes:
    return codec.encode(MAV.MAVLink_command_long_message(1, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0))


SIGNED_KEY = signing_key("fuzz")


def pymavlink_decode(codec: Codec, datagram: bytes) -> list:
    """What pymavlink's robust parser alone accepts of `datagram`, counted in
    codec.dropped by the codec's reasons: the codec's CRC pre-check must change nothing."""
    parser = codec.mav.MAVLink(None)
    parser.robust_parsing = True
    parser.signing = codec.signing or parser.signing
    out, m = [], codec._verified(parser, datagram)
    while m is not None:
        if codec._accept(m):
            out.append(m)
        m = codec._verified(parser, b"")
    if parser.buf_len() > 0:
        codec.dropped["truncated"] += 1
    return out


@pytest.mark.parametrize("signed", [False, True], ids=["unsigned", "signed"])
@settings(suppress_health_check=[HealthCheck.too_slow])
@given(data=st.data())
def test_the_codec_survives_random_and_mutated_datagrams(signed, data):
    key = SIGNED_KEY if signed else None
    sender, receiver = Codec(255, 190, key), Codec(1, 1, key)
    valid = _valid_datagram(sender)
    if data.draw(st.booleans(), label="MAVLink 1 frame"):  # the other framing
        valid = MAV.MAVLink_command_long_message(1, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0).pack(
            MAV.MAVLink(None, srcSystem=255, srcComponent=190), force_mavlink1=True)
    kind = data.draw(st.sampled_from(["random", "mutated", "spliced"]), label="kind")
    if kind == "random":
        datagram = data.draw(st.binary(max_size=2048), label="bytes")
    else:
        base = bytearray(valid * data.draw(st.integers(1, 4), label="copies"))
        for _ in range(data.draw(st.integers(1, 8), label="mutations")):
            i = data.draw(st.integers(0, len(base) - 1), label="at")
            if kind == "mutated":
                base[i] = data.draw(st.integers(0, 255), label="byte")
            else:
                cut = data.draw(st.integers(i, len(base)), label="cut")
                base[i:cut] = data.draw(st.binary(max_size=64), label="splice")
                if not base:
                    base = bytearray(b"\xfd")
        datagram = bytes(base)
    msgs = receiver.decode(datagram)
    reference = Codec(1, 1, key)
    expected = pymavlink_decode(reference, datagram)
    assert [m.get_msgbuf() for m in msgs] == [m.get_msgbuf() for m in expected]
    assert receiver.dropped == reference.dropped
    assert all(m.get_msgId() in MAV.mavlink_map for m in msgs)
    assert all(m.get_srcSystem() != 1 for m in msgs)
    assert not signed or all(m.get_signed() for m in msgs)
    fresh = receiver.decode(_valid_datagram(sender))  # and the next valid frame decodes
    assert [m.get_type() for m in fresh] == ["COMMAND_LONG"]
