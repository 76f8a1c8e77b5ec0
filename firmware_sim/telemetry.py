"""Telemetry of the SITL vehicle: one builder per MAVLink message, each a pure function of
the vehicle's state `v` (a firmware_sim.vehicle.Vehicle) at its current simulation time."""

from __future__ import annotations

import numpy as np

from firmware_sim import navigator
from harness.protocol import MODE_OF
from harness.simulate import seconds

def heartbeat(v):
    mav = v.mav
    base = mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | (
        mav.MAV_MODE_FLAG_SAFETY_ARMED if v.armed else 0)
    main, sub = v.mode
    status = (mav.MAV_STATE_CRITICAL if v.gcs_lost else
              mav.MAV_STATE_ACTIVE if v.armed else mav.MAV_STATE_STANDBY)
    return mav.MAVLink_heartbeat_message(mav.MAV_TYPE_QUADROTOR, v.autopilot, base,
                                         (main << 16) | (sub << 24), status, 3)


def sys_status(v):
    mav = v.mav
    sensors = (mav.MAV_SYS_STATUS_SENSOR_3D_GYRO | mav.MAV_SYS_STATUS_SENSOR_3D_ACCEL
               | mav.MAV_SYS_STATUS_SENSOR_GPS | mav.MAV_SYS_STATUS_AHRS
               | mav.MAV_SYS_STATUS_SENSOR_ATTITUDE_STABILIZATION
               | mav.MAV_SYS_STATUS_SENSOR_XY_POSITION_CONTROL
               | mav.MAV_SYS_STATUS_SENSOR_Z_ALTITUDE_CONTROL
               | mav.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS | mav.MAV_SYS_STATUS_SENSOR_BATTERY
               | mav.MAV_SYS_STATUS_PREARM_CHECK)
    dropped = sum(sum(link.codec.dropped.values()) for link in v.links)
    return mav.MAVLink_sys_status_message(sensors, sensors, sensors, 0, 12600, -1, 100,
                                          0, min(dropped, 65535), 0, 0, 0, 0)


def extended_sys_state(v):
    return v.mav.MAVLink_extended_sys_state_message(0, navigator.landed_state(v))


def system_time(v):
    return v.mav.MAVLink_system_time_message(0, v.boot_ms)


def attitude(v):
    ang, rate = v.euler()
    return v.mav.MAVLink_attitude_message(v.boot_ms, *ang, *rate)


def attitude_quaternion(v):
    (r, p, y), rate = v.euler()
    cr, sr, cp, sp, cy, sy = (np.cos(r / 2), np.sin(r / 2), np.cos(p / 2), np.sin(p / 2),
                              np.cos(y / 2), np.sin(y / 2))
    q = (cr * cp * cy + sr * sp * sy, sr * cp * cy - cr * sp * sy,
         cr * sp * cy + sr * cp * sy, cr * cp * sy - sr * sp * cy)
    return v.mav.MAVLink_attitude_quaternion_message(v.boot_ms, *q, *rate)


def local_position_ned(v):
    return v.mav.MAVLink_local_position_ned_message(
        v.boot_ms, *v.position_ned(), *v.velocity_ned())


def _global(v):
    n, e, d = v.position_ned()
    lat, lon = v.opts.home.to_global(n, e)
    return round(lat * 1e7), round(lon * 1e7), round((v.opts.home.alt_m - d) * 1e3)


def global_position_int(v):
    lat, lon, alt = _global(v)
    vel = v.velocity_ned()
    return v.mav.MAVLink_global_position_int_message(
        v.boot_ms, lat, lon, alt, round(-v.position_ned()[2] * 1e3),
        *(int(np.clip(round(c * 100), -32768, 32767)) for c in vel), 0)


def gps_raw_int(v):
    lat, lon, alt = _global(v)
    speed = float(np.linalg.norm(v.velocity_ned()[:2]))
    return v.mav.MAVLink_gps_raw_int_message(v.t_us, 3, lat, lon, alt, 50, 80,
                                             min(round(speed * 100), 65534), 0, 12)


def battery_status(v):
    mav = v.mav
    return mav.MAVLink_battery_status_message(
        0, mav.MAV_BATTERY_FUNCTION_ALL, mav.MAV_BATTERY_TYPE_LIPO, 2500,
        [4200, 4200, 4200] + [65535] * 7, -1, -1, -1, 100)


def home_position(v):
    h = v.opts.home
    return v.mav.MAVLink_home_position_message(
        round(h.lat_deg * 1e7), round(h.lon_deg * 1e7), round(h.alt_m * 1e3),
        0.0, 0.0, 0.0, [1.0, 0.0, 0.0, 0.0], 0.0, 0.0, 0.0, v.t_us)


def vfr_hud(v):
    vel = v.velocity_ned()
    return v.mav.MAVLink_vfr_hud_message(
        0.0, float(np.linalg.norm(vel[:2])), 0, 50 if v.armed else 0,
        float(v.opts.home.alt_m - v.position_ned()[2]), float(-vel[2]))


def mission_current(v):
    mav = v.mav
    n = len(v.mission_items())
    state = (mav.MISSION_STATE_NO_MISSION if n == 0 else
             mav.MISSION_STATE_ACTIVE if v.mission_segments else
             mav.MISSION_STATE_COMPLETE if v.mission_finished else
             mav.MISSION_STATE_PAUSED if v.mission_seq > 0 else
             mav.MISSION_STATE_NOT_STARTED)
    return mav.MAVLink_mission_current_message(v.mission_seq, n, state,
                                               int(v.mode == MODE_OF["MISSION"]))


def position_target(v):
    t_rel = seconds(v.t_us - v.trajectory_t0_us)
    p, vel, a = (np.zeros(3) for _ in range(3))
    p[v.ned], vel[v.ned], a[v.ned] = v.trajectory.evaluate(t_rel, v.dim)
    mask = 0b110000000000  # yaw and yaw rate ignored
    return v.mav.MAVLink_position_target_local_ned_message(
        v.boot_ms, v.mav.MAV_FRAME_LOCAL_NED, mask, *p, *vel, *a, 0.0, 0.0)


def autopilot_version(v):
    mav = v.mav
    caps = (mav.MAV_PROTOCOL_CAPABILITY_MISSION_INT | mav.MAV_PROTOCOL_CAPABILITY_COMMAND_INT
            | mav.MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT | mav.MAV_PROTOCOL_CAPABILITY_MAVLINK2
            | mav.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED
            | mav.MAV_PROTOCOL_CAPABILITY_MISSION_FENCE
            | mav.MAV_PROTOCOL_CAPABILITY_MISSION_RALLY)
    version = (0 << 24) | (1 << 16) | (0 << 8) | 255  # 0.1.0, release
    return mav.MAVLink_autopilot_version_message(
        caps, version, 0, 0, 0, [0] * 8, [0] * 8, [0] * 8, 0, 0,
        v.opts.system_id)


BUILDERS = {
    "HEARTBEAT": heartbeat,
    "SYS_STATUS": sys_status,
    "EXTENDED_SYS_STATE": extended_sys_state,
    "SYSTEM_TIME": system_time,
    "ATTITUDE": attitude,
    "ATTITUDE_QUATERNION": attitude_quaternion,
    "LOCAL_POSITION_NED": local_position_ned,
    "GLOBAL_POSITION_INT": global_position_int,
    "GPS_RAW_INT": gps_raw_int,
    "BATTERY_STATUS": battery_status,
    "HOME_POSITION": home_position,
    "VFR_HUD": vfr_hud,
    "MISSION_CURRENT": mission_current,
    "POSITION_TARGET_LOCAL_NED": position_target,
    "AUTOPILOT_VERSION": autopilot_version,
}
