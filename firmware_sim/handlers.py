"""The SITL vehicle's MAVLink message handlers: one function per message, in the dispatch
table MESSAGES (BROADCAST for the unaddressed ones), and one per command, in the table
command_table() builds.

Every numeric field is validated before use (NaN, ±Inf, float32 extremes, ranges, enums),
and a refusal answers in protocol terms: COMMAND_ACK with a result, the PARAM_VALUE echo
of the value kept, MISSION_ACK with a MAV_MISSION_RESULT (firmware_sim.mission), each
with a STATUSTEXT saying why (rate-limited by the vehicle). Answers go to the request's
sender (a links.Sender), not to the link's other stations.
"""

from __future__ import annotations

import math

import numpy as np

from firmware_sim import commander, navigator, telemetry
from firmware_sim.envelope import EnvelopeError, check_obstacle
from firmware_sim.links import Sender
from firmware_sim.navigator import ObstacleState
from firmware_sim.parameters import ParameterError
from harness.protocol import FORCE_ARM, MODE_OF, MODES
from harness.simulate import seconds

MSG_ID_MAX = 65535  # MESSAGE_INTERVAL carries message ids as uint16 (found by the fuzzer)
INTERVAL_MAX_US = 100e6  # SET_MESSAGE_INTERVAL: at most one message per 100 s
# A lockstep grant may reach at most this far past the vehicle's clock: one of 2^62 µs
# ran the clock away for good, whatever the real ground granted after it.
GRANT_MAX_US = 60_000_000


class Refused(Exception):
    """A command the vehicle will not run: its MAV_RESULT, and why (None: no STATUSTEXT)."""

    def __init__(self, result: int, why: str | None = None):
        super().__init__(why)
        self.result, self.why = result, why


def whole(v, value: float, low: int, high: int, what: str) -> int:
    """A command parameter that carries an integer, or Refused (DENIED)."""
    if not (math.isfinite(value) and value == round(value) and low <= value <= high):
        raise Refused(v.mav.MAV_RESULT_DENIED,
                      f"{what} must be a whole number in [{low}, {high}], got {value:g}")
    return int(value)


# ---- commands: fn(v, sender, p, msg) -> reply message or None; p = param1..param7 -----

def cmd_arm_disarm(v, sender, p, msg):
    arm = p[0] == 1.0
    if not arm and p[0] != 0.0:
        raise Refused(v.mav.MAV_RESULT_DENIED, f"arm/disarm: param1 must be 0 or 1, got {p[0]:g}")
    _run(v, commander.arm(v, arm, p[1] == FORCE_ARM))


def cmd_set_mode(v, sender, p, msg):
    base = whole(v, p[0], 0, 255, "DO_SET_MODE base mode")
    key = (whole(v, p[1], 0, 255, "DO_SET_MODE main mode"),
           whole(v, p[2], 0, 255, "DO_SET_MODE sub mode"))
    name = MODES.get(key)
    if not base & v.mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED or name is None:
        raise Refused(v.mav.MAV_RESULT_DENIED, f"mode {key[0]}.{key[1]} not supported")
    _run(v, commander.set_mode(v, name))


def cmd_takeoff(v, sender, p, msg):
    altitude = p[6]
    if msg.get_type() == "COMMAND_INT" and msg.frame in (
            v.mav.MAV_FRAME_GLOBAL_RELATIVE_ALT, v.mav.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT):
        altitude += v.opts.home.alt_m
    if math.isinf(altitude):
        raise Refused(v.mav.MAV_RESULT_DENIED, "TAKEOFF refused: altitude not finite")
    _require_armed(v, "TAKEOFF")
    _run(v, commander.begin(v, "TAKEOFF", altitude))


def _mode_command(mode: str, armed_only: bool = True):
    def run(v, sender, p, msg):
        if armed_only:
            _require_armed(v, mode)
        _run(v, commander.set_mode(v, mode))
    run.__name__ = f"cmd_{mode.lower()}"
    return run


def cmd_set_message_interval(v, sender, p, msg):
    link = sender.link
    msg_id = whole(v, p[0], 0, MSG_ID_MAX, "SET_MESSAGE_INTERVAL message id")
    interval_us = p[1]
    if not (interval_us in (-1.0, 0.0) or 0 < interval_us <= INTERVAL_MAX_US):
        raise Refused(v.mav.MAV_RESULT_DENIED, f"SET_MESSAGE_INTERVAL: interval "
                      f"{interval_us:g} us not -1, 0 or in (0, {INTERVAL_MAX_US:g}]")
    name = _message_name(v, msg_id)
    if name not in link.config.rates_hz:
        raise Refused(v.mav.MAV_RESULT_DENIED,
                      f"message {msg_id} is not streamed by this vehicle")
    s = link.streams[name]
    if interval_us == 0:
        hz = link.config.rates_hz[name]
        s.interval_us = round(1e6 / hz) if hz > 0 else 0
    elif interval_us < 0:
        s.interval_us = 0
    else:
        s.interval_us = max(int(interval_us), v.clock.period_us)
    s.next_us = v.t_us


def cmd_get_message_interval(v, sender, p, msg):
    msg_id = whole(v, p[0], 0, MSG_ID_MAX, "GET_MESSAGE_INTERVAL message id")
    name = _message_name(v, msg_id)
    s = sender.link.streams.get(name)
    interval = (s.interval_us if s and s.interval_us > 0 else -1) if name else 0
    return v.mav.MAVLink_message_interval_message(msg_id, interval)


def cmd_request_message(v, sender, p, msg):
    msg_id = whole(v, p[0], 0, MSG_ID_MAX, "REQUEST_MESSAGE message id")
    return _requested(v, msg_id)


def cmd_request_capabilities(v, sender, p, msg):
    return _requested(v, v.mav.MAVLINK_MSG_ID_AUTOPILOT_VERSION)


def _requested(v, msg_id: int):
    builder = telemetry.BUILDERS.get(_message_name(v, msg_id))
    if builder is None:
        raise Refused(v.mav.MAV_RESULT_UNSUPPORTED)
    return builder(v)


def _message_name(v, msg_id: int) -> str | None:
    cls = v.mav.mavlink_map.get(msg_id)
    return cls.msgname if cls is not None else None


def _require_armed(v, what: str) -> None:
    if not v.armed:
        raise Refused(v.mav.MAV_RESULT_DENIED, f"{what} refused: disarmed")


def _run(v, why: str | None) -> None:
    if why is not None:
        raise Refused(v.mav.MAV_RESULT_DENIED, why)


def command_table(mav) -> dict:
    return {mav.MAV_CMD_COMPONENT_ARM_DISARM: cmd_arm_disarm,
            mav.MAV_CMD_DO_SET_MODE: cmd_set_mode,
            mav.MAV_CMD_NAV_TAKEOFF: cmd_takeoff,
            mav.MAV_CMD_NAV_LAND: _mode_command("LAND"),
            mav.MAV_CMD_NAV_RETURN_TO_LAUNCH: _mode_command("RTL"),
            mav.MAV_CMD_MISSION_START: _mode_command("MISSION", armed_only=False),
            mav.MAV_CMD_SET_MESSAGE_INTERVAL: cmd_set_message_interval,
            mav.MAV_CMD_GET_MESSAGE_INTERVAL: cmd_get_message_interval,
            mav.MAV_CMD_REQUEST_MESSAGE: cmd_request_message,
            mav.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES: cmd_request_capabilities}


# ---- messages: fn(v, sender, msg) -------------------------------------------------------

def command(v, sender, msg):
    """COMMAND_LONG and COMMAND_INT: exactly one COMMAND_ACK, then any reply."""
    mav = v.mav
    tail = ((msg.param5, msg.param6, msg.param7) if msg.get_type() == "COMMAND_LONG"
            else (float(msg.x), float(msg.y), msg.z))
    p = [msg.param1, msg.param2, msg.param3, msg.param4, *tail]
    run = v.commands.get(msg.command)
    result, reply = mav.MAV_RESULT_ACCEPTED, None
    try:
        if run is None:
            raise Refused(mav.MAV_RESULT_UNSUPPORTED)
        reply = run(v, sender, p, msg)
    except Refused as r:
        result = r.result
        if r.why is not None:
            v.tell(sender, mav.MAV_SEVERITY_WARNING, r.why)
    sender.reply(mav.MAVLink_command_ack_message(msg.command, result, 0, 0, sender.system,
                                                 sender.component))
    if reply is not None:  # after the ACK, as the command protocol orders it
        sender.reply(reply)


def param_request_list(v, sender, msg):
    """Paced, to the requester (Vehicle.request_param_list)."""
    v.request_param_list(sender)


def param_request_read(v, sender, msg):
    name = _param_id(msg)
    p = v.params.lookup(name, msg.param_index)
    if p is None:
        v.tell(sender, v.mav.MAV_SEVERITY_WARNING, f"no parameter {name or msg.param_index}")
        return
    sender.reply(v.param_value(p.name))


def param_set(v, sender, msg):
    mav = v.mav
    name = _param_id(msg)
    if v.params.lookup(name, -1) is None:
        v.tell(sender, mav.MAV_SEVERITY_WARNING, f"PARAM_SET refused: no parameter {name!r}")
        return
    try:
        if msg.param_type != mav.MAV_PARAM_TYPE_REAL32:
            raise ParameterError(f"{name} is REAL32, got type {msg.param_type}")
        v.params.set(name, float(msg.param_value))
    except ParameterError as e:
        v.tell(sender, mav.MAV_SEVERITY_WARNING, f"PARAM_SET refused: {e}")
    sender.reply(v.param_value(name))  # the echo is the ack (old value if refused)


def _param_id(msg) -> str:
    raw = msg.param_id
    text = raw if isinstance(raw, str) else raw.decode(errors="replace")
    return text.rstrip("\0")


def set_position_target_local_ned(v, sender, msg):
    try:
        sp = navigator.setpoint_of(v, msg)
    except EnvelopeError as e:
        v.tell(sender, v.mav.MAV_SEVERITY_WARNING, str(e))
        return
    v.setpoint = sp
    if v.armed and v.mode == MODE_OF["OFFBOARD"]:
        v.trajectory, v.trajectory_t0_us = sp, sp.received_us


def quadcbf_obstacle(v, sender, msg):
    mav = v.mav
    slots = v.air.ctrl.obstacles_max  # the onboard step ranks them into its K
    if msg.slot >= slots:
        v.tell(sender, mav.MAV_SEVERITY_WARNING, f"obstacle slot {msg.slot} refused: "
                                                 f"{v.controller} takes slots 0..{slots - 1}")
        return
    if msg.active > 1:
        v.tell(sender, mav.MAV_SEVERITY_WARNING, f"obstacle slot {msg.slot} refused: active "
                                                 f"must be 0 or 1, got {msg.active}")
        return
    if not msg.active:
        v.obstacles.pop(msg.slot, None)
        return
    p, vel, a = (np.array(xyz, dtype=float) for xyz in (
        (msg.x, msg.y, msg.z), (msg.vx, msg.vy, msg.vz), (msg.ax, msg.ay, msg.az)))
    try:
        check_obstacle(p, vel, a, msg.radius, seconds(v.t_us - msg.time_usec))
    except EnvelopeError as e:
        v.tell(sender, mav.MAV_SEVERITY_WARNING, f"obstacle slot {msg.slot} refused: {e}")
        return
    v.set_obstacle(msg.slot, ObstacleState(p[v.ned], vel[v.ned], a[v.ned],
                                           float(msg.radius), int(msg.time_usec)))


def quadcbf_lockstep(v, sender, msg):
    """A grant is also a sign of life: the ground's 1 Hz heartbeat is wall time, which a
    lockstep clock may outrun many times over."""
    if not v.clock.lockstep:
        return
    if msg.time_usec > v.t_us + GRANT_MAX_US:
        v.tell(sender, v.mav.MAV_SEVERITY_WARNING,
               f"lockstep grant refused: {msg.time_usec} us is more than "
               f"{GRANT_MAX_US * 1e-6:g} s past the clock ({v.t_us} us)")
        return
    commander.gcs_alive(v)
    v.clock.granted_us = max(v.clock.granted_us, int(msg.time_usec))
    v.lockstep_peer = sender
    if not v.clock.ready():
        v.report_lockstep()


def mission_set_current(v, sender, msg):
    """As PX4: refused during an upload, or for an item the mission does not have."""
    mav = v.mav
    n = len(v.mission_items())
    if v.missions.uploading(mav.MAV_MISSION_TYPE_MISSION):
        v.tell(sender, mav.MAV_SEVERITY_WARNING,
               "MISSION_SET_CURRENT refused: a mission upload is in progress")
    elif msg.seq >= n:
        v.tell(sender, mav.MAV_SEVERITY_WARNING,
               f"MISSION_SET_CURRENT refused: no item {msg.seq} (the mission has {n})")
    else:
        commander.set_current_item(v, msg.seq)
    sender.reply(telemetry.mission_current(v))


def mission(v, sender, msg):
    v.missions.handle(sender, msg)


def ignored(v, sender, msg):
    """REQUEST_DATA_STREAM: legacy; the streams are on already."""


MESSAGES = {"COMMAND_LONG": command, "COMMAND_INT": command,
            "PARAM_REQUEST_LIST": param_request_list, "PARAM_REQUEST_READ": param_request_read,
            "PARAM_SET": param_set,
            "SET_POSITION_TARGET_LOCAL_NED": set_position_target_local_ned,
            "QUADCBF_OBSTACLE": quadcbf_obstacle, "QUADCBF_LOCKSTEP": quadcbf_lockstep,
            "MISSION_SET_CURRENT": mission_set_current, "REQUEST_DATA_STREAM": ignored,
            **{k: mission for k in ("MISSION_COUNT", "MISSION_ITEM_INT", "MISSION_ITEM",
                                    "MISSION_REQUEST_LIST", "MISSION_REQUEST_INT",
                                    "MISSION_REQUEST", "MISSION_CLEAR_ALL", "MISSION_ACK")}}


def heartbeat(v, sender, msg):
    if msg.type == v.mav.MAV_TYPE_GCS:
        commander.gcs_alive(v)


def timesync(v, sender, msg):
    if msg.tc1 == 0:
        sender.reply(v.mav.MAVLink_timesync_message(v.t_us * 1000, msg.ts1))


BROADCAST = {"HEARTBEAT": heartbeat, "TIMESYNC": timesync}  # not addressed to anyone


def handle(v, link, address, msg) -> None:
    """Dispatch one message received on `link` from `address`."""
    kind = msg.get_type()
    handler = BROADCAST.get(kind)
    if handler is None:
        handler = MESSAGES.get(kind)
        if handler is None or not _addressed(v, msg):
            return
    handler(v, Sender(link, address, msg.get_srcSystem(), msg.get_srcComponent()), msg)


def _addressed(v, msg) -> bool:
    ts = getattr(msg, "target_system", 0)
    tc = getattr(msg, "target_component", 0)
    return ts in (0, v.opts.system_id) and tc in (0, v.opts.component_id)
