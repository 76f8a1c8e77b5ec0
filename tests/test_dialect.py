"""The quadcbf MAVLink dialect and the vehicle's hardened decoder."""

import numpy as np
import pytest
from pymavlink.dialects.v20 import all as mavlink_all

from codegen.dialect import FIRST_ID, LAST_ID
from firmware_sim.codec import Codec, dialect


def test_dialect_ids_are_in_our_block_and_free_in_all_xml():
    mav = dialect()
    ours = {i for i, m in mav.mavlink_map.items() if m.msgname.startswith("QUADCBF_")}
    assert len(ours) == 3  # obstacle, controller status, lockstep
    assert all(FIRST_ID <= i <= LAST_ID for i in ours)
    assert not ours & set(mavlink_all.mavlink_map)
    assert set(mav.mavlink_map) - ours <= set(mavlink_all.mavlink_map)  # the rest is common.xml


def test_obstacle_round_trip():
    gcs, vehicle = Codec(255, 190), Codec(1, 1)
    msg = vehicle.mav.MAVLink_quadcbf_obstacle_message(
        123456, 1, 1, 2, 1, 6.0, 0.0, -1.8, 0.0, 0.0, 0.3, 0, 0, 0, 0.25)
    (got,) = vehicle.decode(gcs.encode(msg))
    assert got.get_type() == "QUADCBF_OBSTACLE" and got.slot == 2
    np.testing.assert_allclose([got.x, got.z, got.vz, got.radius], [6.0, -1.8, 0.3, 0.25],
                               rtol=1e-6)
    assert got.get_srcSystem() == 255


def arm_command(codec: Codec) -> bytes:
    return codec.encode(codec.mav.MAVLink_command_long_message(1, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0))


@pytest.mark.parametrize("junk", [b"\xfd\x09\x00\x00\x00\xff", b"\x00" * 40, bytes(range(256)),
                                  b"\xfd" * 300])
def test_junk_datagram_never_loses_the_next_valid_command(junk):
    gcs, vehicle = Codec(255, 190), Codec()
    assert all(m.get_type() != "COMMAND_LONG" for m in vehicle.decode(junk))
    (cmd,) = vehicle.decode(arm_command(gcs))
    assert cmd.command == 400 and cmd.param1 == 1


def test_bad_crc_and_unknown_ids_are_dropped_and_counted():
    gcs, vehicle = Codec(255, 190), Codec()
    good = bytearray(arm_command(gcs))
    corrupt = bytes(good[:-1]) + bytes([good[-1] ^ 0xFF])  # last CRC byte flipped
    assert vehicle.decode(corrupt) == []
    assert vehicle.dropped == {"bad_crc": 1}
    unknown = bytearray(good)
    unknown[7:10] = (43999).to_bytes(3, "little")  # an id no dialect defines
    assert vehicle.decode(bytes(unknown)) == []
    assert vehicle.dropped == {"bad_crc": 1, "unknown_id": 1}
    (cmd,) = vehicle.decode(bytes(good))
    assert cmd.command == 400


def test_signed_codec_refuses_unsigned_and_forged_frames_without_locking_out_the_sender():
    key = bytes(range(32))
    vehicle, gcs = Codec(1, 1, signing_key=key), Codec(255, 190, signing_key=key)
    cmd = gcs.mav.MAVLink_command_long_message(1, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0)
    (got,) = vehicle.decode(gcs.encode(cmd))
    assert got.get_signed()
    assert vehicle.decode(Codec(255, 190).encode(cmd)) == []  # unsigned
    v1 = vehicle.mav.MAVLink(None, srcSystem=255, srcComponent=190)
    assert vehicle.decode(cmd.pack(v1, force_mavlink1=True)) == []  # MAVLink 1
    forger = Codec(255, 190, signing_key=bytes(32))
    forger.signing.timestamp += 10**9  # far ahead of the real sender's clock
    assert vehicle.decode(forger.encode(cmd)) == []
    assert vehicle.dropped == {"unsigned": 3}
    (again,) = vehicle.decode(gcs.encode(cmd))  # the real sender still gets through
    assert again.command == 400


def test_a_datagram_of_bad_frames_is_looked_at_only_up_to_the_limit():
    gcs, vehicle = Codec(255, 190), Codec()
    bad = bytearray(arm_command(gcs))
    bad[-1] ^= 0xFF
    flood = bytes(bad) * (65000 // len(bad))  # ~1500 bad-CRC frames in one datagram
    assert vehicle.decode(flood + arm_command(gcs), limit=32) == []
    assert vehicle.dropped == {"bad_crc": 32, "overflow": 1}  # the rest never examined
