"""The SITL vehicle: the generated plant and controller of the offline harness
(harness.simulate.Airframe) behind MAVLink links, one simulation clock in microseconds.

This module is the vehicle loop, which owns time and state; the roles PX4 gives separate
modules are separate here too: transport (links, codec), clock, message handlers
(handlers: one function per message, in a dispatch table), commander (arming, modes,
failsafes), navigator (missions, offboard, envelope checks), telemetry builders.

The loop serves the links within a bounded budget and, when the clock allows, runs one
physics period (1 ms): a control step when one is due, then the telemetry due at that
instant (so a sample stamped t carries the state at t), then the plant. In lockstep the
control step runs in the period itself, so a flight is the offline simulation bit for
bit. In real time it runs in its own task (control_task) at the controller's rate, and
the physics never waits for it: the latest finished command is applied at the period
after it finished. A task that fails (stuck, dead, raising) is restarted, and the
vehicle flies on with its own copy of the controller, in the period. Disarmed, the
vehicle falls (world), except on the stand it was spawned on, until its first arming.
Modes, commands and encoding follow PX4 (docs/sitl.md).
"""

from __future__ import annotations

import math
import select
import time
from dataclasses import dataclass, field

import numpy as np

from firmware_sim import commander, handlers, navigator, telemetry, world
from firmware_sim.clock import Clock
from firmware_sim.control_task import Config, ControlTask, Result, Step, run_step
from firmware_sim.envelope import MAX_ALTITUDE_M, check_position
from firmware_sim.links import Link, LinkConfig
from firmware_sim.mission import MissionStore
from firmware_sim.navigator import Hold, ObstacleState
from firmware_sim.parameters import Parameter, ParameterError, ParameterTable
from harness.controllers import (CONTROLLERS, NMPC, ClosedFormCBF, NonFiniteInputError,
                                 runtime_ranges)
from harness.generated import load_manifest
from harness.protocol import (DLL_ACTIONS, MODE_OF, MODES, PROFILES, VEHICLE_SOLVERS, Home,
                              controller_params, dialect, param_name)
from harness.scenario import AXES, ned_index, reference_at
from harness.simulate import Airframe, Diverged, SimulationError, seconds

STATUSTEXT_MAX = 50  # bytes of one chunk
STATUSTEXT_CHUNKS = 4  # a longer text is cut
REFUSAL_NOTICE_S = 5.0  # wall time between notices of refused unsigned frames
NOTICE_BURST = 10  # STATUSTEXT below CRITICAL: a burst of this many, then …
NOTICE_RATE_HZ = 5.0  # … this many per second of wall time, the rest counted; per station
TOLD_MAX = 64  # for the texts that answer a request (the stations they go to, at most)
# Per loop pass, the links are served for at most SERVICE_BUDGET_S of wall time (a
# datagram at a time, the links in turn), and in real time the telemetry due in a physics
# period is sent within TELEMETRY_BUDGET_S (the rest, in turn, at the next period): the
# period's own work is bounded in time, not in frames, however the links are flooded.
SERVICE_BUDGET_S = 250e-6
TELEMETRY_BUDGET_S = 250e-6
# PARAM_REQUEST_LIST: the values of the lists a link sends, to each requester, paced at
# PARAM_LIST_RATE_HZ after a burst of PARAM_LIST_BURST (wall time), at most
# MAX_PARAM_LISTS at once, a station's next list no sooner than PARAM_LIST_HOLDOFF_S after
# its last ended: list requests from spoofed addresses cannot make the vehicle a reflector
# (unpaced, one request was the whole table at once).
PARAM_LIST_RATE_HZ = 1000.0
PARAM_LIST_BURST = 16
MAX_PARAM_LISTS = 4
PARAM_LIST_HOLDOFF_S = 1.0
# A control step running longer than this many control periods, and at least this long,
# is a failed task (the command in force grows old): 50 ms for the closed form, 0.5 s for
# an MPC. A task not up and built this long after its start has failed too.
CONTROL_TIMEOUT_PERIODS = 5
CONTROL_TIMEOUT_MIN_US = 50_000
TASK_START_TIMEOUT_US = 5_000_000
IMPACT_NOTICE_M_S = 1.0  # a ground contact faster than this is announced (touchdown: 0.2)
# Changing these in flight is refused: the inner attitude loop's gains and the limits.
DISARMED_ONLY = frozenset({"k_att_p", "k_att_d", "k_yaw_p", "k_yaw_d", "tilt_max", "up_min"})

# Default stream rates [Hz, simulation time]. The API link carries what an onboard
# companion or a logging ground tool needs fast.
GCS_RATES = {"HEARTBEAT": 1, "SYS_STATUS": 1, "EXTENDED_SYS_STATE": 1, "SYSTEM_TIME": 1,
             "ATTITUDE": 10, "ATTITUDE_QUATERNION": 10, "LOCAL_POSITION_NED": 10,
             "GLOBAL_POSITION_INT": 5, "GPS_RAW_INT": 1, "BATTERY_STATUS": 1,
             "HOME_POSITION": 0.5, "VFR_HUD": 4, "MISSION_CURRENT": 1,
             "POSITION_TARGET_LOCAL_NED": 4, "QUADCBF_CONTROLLER_STATUS": 0}
API_RATES = GCS_RATES | {"ATTITUDE": 50, "ATTITUDE_QUATERNION": 50,
                         "LOCAL_POSITION_NED": 50, "GLOBAL_POSITION_INT": 50,
                         "POSITION_TARGET_LOCAL_NED": 50, "QUADCBF_CONTROLLER_STATUS": 1000}


@dataclass
class Options:
    controller: str = "cbf-eb"
    dim: int = 2
    start_m: tuple[float, ...] = (0.0, 0.0)  # spawn position, NED (x, z) or (x, y, z)
    lockstep: bool = False
    speed: float = 1.0
    system_id: int = 1
    component_id: int = 1
    autopilot: str = "px4"  # or "generic": MAVSDK decodes both the PX4 way
    home: Home = field(default_factory=Home)
    links: list[LinkConfig] = field(default_factory=list)
    control_task: bool = True  # real time: the controller in its own task (else in-period)
    ground_depth_m: float = 0.0  # how far below home the ground lies
    rt_priority: int = 0  # real time: SCHED_FIFO priority of the loop (0: ordinary scheduling)


class Bucket:
    """A rate limit: a token bucket on the wall clock, `burst` deep, refilled at `rate_hz`.
    What it holds back is counted (a text says the count with the next that passes)."""

    def __init__(self, burst: int = NOTICE_BURST, rate_hz: float = NOTICE_RATE_HZ):
        self.burst, self.rate_hz = burst, rate_hz
        self.tokens, self.stamp, self.suppressed = float(burst), time.monotonic(), 0

    def admit(self) -> bool:
        now = time.monotonic()
        self.tokens = min(self.burst, self.tokens + (now - self.stamp) * self.rate_hz)
        self.stamp = now
        if self.tokens < 1:
            self.suppressed += 1
            return False
        self.tokens -= 1
        return True


@dataclass
class ParamLists:
    """A link's PARAM_REQUEST_LISTs going out: requester address → [Sender, next index]."""

    going: dict = field(default_factory=dict)
    ended: dict = field(default_factory=dict)  # requester address → wall time its list ended
    pace: Bucket = field(default_factory=lambda: Bucket(PARAM_LIST_BURST, PARAM_LIST_RATE_HZ))


def utf8_chunks(text: str, size: int, count: int) -> list[bytes]:
    """`text` in UTF-8, in at most `count` chunks of at most `size` bytes, each cut at a
    character's boundary (a cut character's bytes would be invalid UTF-8 on both sides)."""
    data, chunks, at = text.encode(), [], 0
    while at < len(data) and len(chunks) < count:
        end = min(at + size, len(data))
        while end < len(data) and data[end] & 0xC0 == 0x80:  # a continuation byte
            end -= 1
        chunks.append(data[at:end])
        at = end
    return chunks


class Vehicle:
    """One simulated vehicle: its state (armed, mode, trajectory, obstacles), the airframe
    it flies, its links and parameters. :meth:`run` is the whole loop."""

    def __init__(self, opts: Options):
        self.mav = mav = dialect()
        self.opts = opts
        self.dim = opts.dim
        if opts.dim not in (2, 3):
            raise ValueError(f"dim must be 2 or 3, got {opts.dim}")
        if len(opts.start_m) != opts.dim:
            raise ValueError(f"start position needs {opts.dim} coordinates, got "
                             f"{len(opts.start_m)}")
        start = np.zeros(3)
        start[ned_index(opts.dim)] = opts.start_m
        check_position(start, "start position")  # a ValueError: finite, within the envelope
        opts.home.check()
        if not 0.0 <= opts.ground_depth_m <= MAX_ALTITUDE_M:
            raise ValueError(f"ground depth {opts.ground_depth_m:g} m outside "
                             f"[0, {MAX_ALTITUDE_M:g}] m below home")
        self.ground_z = opts.ground_depth_m  # NED z of the ground
        manifest = load_manifest()
        self.controllers = [c for c in CONTROLLERS if f"{c}/{opts.dim}d" in
                            manifest["controllers"]]
        if opts.controller not in self.controllers:
            raise ValueError(f"no controller {opts.controller!r} for a {opts.dim}D vehicle "
                             f"(have: {', '.join(self.controllers)})")
        self.autopilot = {"px4": mav.MAV_AUTOPILOT_PX4,
                          "generic": mav.MAV_AUTOPILOT_GENERIC}[opts.autopilot]
        self.overrides = {c: {} for c in self.controllers}
        self.solver = "sqp"
        self.air = Airframe(opts.controller, opts.dim)
        self.controller = opts.controller
        self.airframes = 0  # airframe switches so far: a step for an earlier one is dropped
        # Airframes built but never flown, by (controller, solver): switching back and forth
        # while disarmed builds each once (an MPC's build takes 0.1 s)
        self.spares: dict[tuple, Airframe] = {}
        self.flown = False  # the airframe in use has run a control step
        self.clock = Clock(round(self.air.physics_period_s * 1e6), opts.lockstep, opts.speed)
        self.params = self._parameter_table(manifest)
        replay: dict[bytes, dict] = {}  # one replay table per signing key, across links
        self.links = [Link.open(cfg, opts.system_id, opts.component_id, i,
                                replay.setdefault(cfg.signing_key, {})
                                if cfg.signing_key is not None else None)
                      for i, cfg in enumerate(opts.links)]
        self.missions = MissionStore(mav, opts.home, self.tell, self._mission_committed,
                                     lambda: self.armed and self.mode == MODE_OF["MISSION"])
        self.commands = handlers.command_table(mav)
        sf = self.air.state_fields
        self.axes = [sf.index(a) for a in AXES[opts.dim]]  # position in the state
        self.ned = ned_index(opts.dim)  # position in a NED vector
        self.x = np.zeros(len(sf))
        self.x[self.axes] = opts.start_m
        self.armed = False
        self.on_stand = True  # held where it was spawned until first armed (not falling)
        self.airborne = False  # left the ground since it last touched it
        self.mode = MODE_OF["LOITER"]
        self.trajectory = Hold(opts.start_m)
        self.trajectory_t0_us = 0
        self.mission_segments: list[int] = []  # mission seq each segment ends at
        self.mission_reached = 0
        self.mission_seq = 0  # the current item (PX4's current_seq): a resume starts there
        self.mission_disarmed = False  # disarmed since the mission was last started
        self.mission_finished = False  # its last item reached since it was last started
        self.land_after = False  # the trajectory ends in a landing
        self.fence_breached = False  # the vehicle is outside the envelope (geofence)
        self.setpoint = None  # the last valid offboard setpoint (navigator.Setpoint)
        self.obstacles: dict[int, ObstacleState] = {}
        self.last_gcs_heartbeat_us: int | None = None
        self.gcs_lost = False
        self.fallbacks = 0
        self.in_fallback = False
        self.decision_us = self.step_us = math.nan
        self.control_status = mav.QUADCBF_SOLVER_STATUS_CONVERGED
        self.control_iterations = 0
        self.next_control_us = 0
        self.lockstep_peer: Link | None = None
        self.internal_errors = 0  # handler exceptions caught (a bug if ever non-zero)
        self.control_steps = 0  # control steps run (inline) or handed to the task
        self._inline_step = False  # the next control step runs in the period (see arming)
        self.task_lost = False  # the task failed in this flight: the loop runs the steps
        self.task = (ControlTask(self._config(), max(opts.rt_priority - 1, 0))
                     if opts.control_task and not opts.lockstep else None)
        self.notices = Bucket()  # the announcements'
        self.told: dict[tuple, Bucket] = {}  # the answers', by station (oldest first)
        self.param_lists = {link: ParamLists() for link in self.links}
        self._streams = [(link, name, s) for link in self.links
                         for name, s in link.streams.items()
                         if name != "QUADCBF_CONTROLLER_STATUS"]
        self._stream_turn = 0  # where the telemetry of the next period starts
        self._wall_heartbeat = 0.0
        self._text_id = 0
        self._busy = False  # the last service pass left datagrams waiting
        self._listing = False  # … or values of parameter lists
        self.stopped = False

    # ---- parameters -------------------------------------------------------------------

    def _parameter_table(self, manifest) -> ParameterTable:
        def disarmed_only(name):
            def check(_):
                if self.armed:
                    raise ParameterError(f"{name} can only change while disarmed")
            return check

        def select_controller(v):
            disarmed_only("QC_CTRL")(v)
            self._switch(self.controllers[int(v)], self.solver)

        def select_solver(v):
            disarmed_only("QC_SOLVER")(v)
            self._switch(self.controller, VEHICLE_SOLVERS[int(v)])

        params = [
            Parameter("QC_CTRL", float(self.controllers.index(self.controller)), 0,
                      len(self.controllers) - 1, True, select_controller),
            Parameter("QC_SOLVER", 0.0, 0, len(VEHICLE_SOLVERS) - 1, True, select_solver),
            Parameter("QC_WP_PROFILE", 0.0, 0, len(PROFILES) - 1, True),
            Parameter("QC_CRUISE", 1.0, 0.01, 20.0),  # m/s, mission speed by default
            Parameter("MIS_TAKEOFF_ALT", 2.0, 0.1, 100.0),  # m above home
            Parameter("COM_OF_LOSS_T", 1.0, 0.1, 60.0),  # s
            Parameter("COM_DL_LOSS_T", 10.0, 1.0, 300.0),  # s
            Parameter("NAV_DLL_ACT", 1.0, 0, len(DLL_ACTIONS) - 1, True),
        ]
        for c in self.controllers:
            defaults = manifest["controllers"][f"{c}/{self.dim}d"]["p"]
            kind = NMPC if c.startswith("mpc-") else ClosedFormCBF
            ranges = runtime_ranges(defaults)  # the harness's too
            for name, value in defaults.items():
                params.append(Parameter(param_name(c, name), float(value), *ranges[name],
                                        integer=name in kind.switches,
                                        check=self._controller_check(c, name, kind, ranges)))
        return ParameterTable(params)

    def _controller_check(self, controller: str, name: str, kind, ranges: dict):
        def check(value: float) -> None:
            if self.armed and controller == self.controller and name in DISARMED_ONLY:
                raise ParameterError(f"{param_name(controller, name)} can only change "
                                     f"while disarmed")
            update = {name: value}
            try:
                if controller == self.controller:
                    self.air.set_params(update)
                else:  # validate now, apply when selected
                    current = controller_params(self.params.values(), controller)
                    kind.validated(controller, current, update, ranges)
            except ValueError as e:
                raise ParameterError(str(e)) from None
            self.overrides[controller][name] = value
            if controller == self.controller:
                self._reconfigure()
        return check

    def _key(self, controller: str, solver: str) -> tuple:
        return controller, solver if controller.startswith("mpc-") else None

    def _switch(self, controller: str, solver: str) -> None:
        key = self._key(controller, solver)
        air = self.spares.pop(key, None)
        try:
            if air is None:  # a running step keeps the old one
                air = Airframe(controller, self.dim, self.overrides[controller], key[1])
            else:
                air.set_params(self.overrides[controller])
        except (ValueError, SimulationError) as e:
            raise ParameterError(str(e)) from None
        if air.state_fields != self.air.state_fields:
            self.spares[key] = air
            raise ParameterError(f"{controller} flies another state")
        if not self.flown:
            self.spares[self._key(self.controller, self.solver)] = self.air
        self.air, self.controller, self.solver = air, controller, solver
        self.flown = False
        self.airframes += 1
        self._reconfigure()
        self.obstacles = {s: o for s, o in self.obstacles.items()
                          if s < air.ctrl.obstacles_max}
        self.next_control_us = self.clock.now_us

    def _config(self) -> Config:
        """What the controller task needs to build the controller this vehicle flies."""
        return Config(self.airframes, self.controller, self.dim,
                      self.solver if self.controller.startswith("mpc-") else None,
                      dict(self.overrides[self.controller]))

    def _reconfigure(self) -> None:
        if self.task is not None:
            self.task.configure(self._config(), self.t_us, idle=not self.armed)

    def prepare_control(self) -> None:
        """On arming: a controller task that died is started afresh, and the first control
        step runs in the period itself, so that the plant never flies without a command
        while the task delivers its first (as a flight computer runs its controller
        before it arms). The task flies the steps again from here."""
        if self.task is not None and not self.task.alive:
            self.task.restart(self.t_us)
        self._inline_step = True
        self.task_lost = False

    def param_value(self, name: str):
        return self.mav.MAVLink_param_value_message(
            name.encode(), self.params[name], self.mav.MAV_PARAM_TYPE_REAL32,
            len(self.params), self.params.index(name))

    # ---- output -----------------------------------------------------------------------

    def broadcast(self, msg) -> None:
        for link in self.links:
            link.send(msg)

    def say(self, severity: int, text: str) -> None:
        """An announcement: STATUSTEXT to every station of every link; below CRITICAL,
        rate limited."""
        for msg in self._statustexts(severity, text, self.notices):
            self.broadcast(msg)

    def tell(self, to, severity: int, text: str) -> None:
        """The text that answers a request (why it was refused): to its sender (a
        links.Sender) only, rate limited per station, so that one station's flood of
        refusals neither reaches the others nor silences their answers."""
        key = (to.link.config.name, to.address)
        bucket = self.told.pop(key, None) or Bucket()
        self.told[key] = bucket
        if len(self.told) > TOLD_MAX:
            del self.told[next(iter(self.told))]
        for msg in self._statustexts(severity, text, bucket):
            to.reply(msg)

    def _statustexts(self, severity: int, text: str, bucket: Bucket) -> list:
        """STATUSTEXT chunks of `text` (none if `bucket` holds a text below CRITICAL
        back); chunks of one text share a non-zero id."""
        if severity > self.mav.MAV_SEVERITY_CRITICAL:
            if not bucket.admit():
                return []
            if bucket.suppressed:
                text += f" ({bucket.suppressed} more notice(s) suppressed)"
                bucket.suppressed = 0
        chunks = utf8_chunks(text, STATUSTEXT_MAX, STATUSTEXT_CHUNKS)
        ident = 0  # 0: a single-chunk text
        if len(chunks) > 1:
            self._text_id = self._text_id % 65535 + 1
            ident = self._text_id
        return [self.mav.MAVLink_statustext_message(severity, chunk, ident, seq)
                for seq, chunk in enumerate(chunks)]

    # ---- time, state ------------------------------------------------------------------

    @property
    def t_us(self) -> int:
        return self.clock.now_us

    @property
    def boot_ms(self) -> int:
        return self.t_us // 1000

    def position_ned(self) -> np.ndarray:
        p = np.zeros(3)
        p[self.ned] = self.x[self.axes]
        return p

    def velocity_ned(self) -> np.ndarray:
        sf = self.air.state_fields
        v = np.zeros(3)
        for i, a in enumerate("xyz"):
            if f"v{a}" in sf:
                v[i] = self.x[sf.index(f"v{a}")]
        return v

    def euler(self) -> tuple[np.ndarray, np.ndarray]:
        """(roll, pitch, yaw) and their rates; the planar θ is pitch."""
        sf = self.air.state_fields
        ang, rate = np.zeros(3), np.zeros(3)
        for i, a in enumerate(("phi", "theta", "psi")):
            if a in sf:
                ang[i], rate[i] = self.x[sf.index(a)], self.x[sf.index(f"{a}_dot")]
        return ang, rate

    def mission_items(self) -> list:
        return self.missions.lists[self.mav.MAV_MISSION_TYPE_MISSION]

    def _mission_committed(self, mission_type: int) -> None:
        if mission_type == self.mav.MAV_MISSION_TYPE_MISSION:
            self.mission_seq, self.mission_finished = 0, False

    def set_obstacle(self, slot: int, obstacle: ObstacleState) -> None:
        """Store an obstacle; announce it if the vehicle is inside its safety boundary
        (there the closed form's filter holds the vehicle: documented in docs/sitl.md)."""
        self.obstacles[slot] = obstacle
        dt = seconds(self.t_us - obstacle.stamp_us)
        centre = obstacle.position + obstacle.velocity * dt + 0.5 * obstacle.acceleration * dt * dt
        here = self.x[self.axes]
        ctrl = self.air.ctrl
        if isinstance(ctrl, ClosedFormCBF):
            reference = self._reference_at(seconds(self.t_us - self.trajectory_t0_us))
            h1 = ctrl.h1_each(self.x, reference, centre[None], obstacle.velocity[None],
                              obstacle.acceleration[None], np.array([obstacle.radius]))[0]
            inside, margin = h1 < ctrl.params["delta"], f"h1 = {h1:.3g} < delta"
        else:
            gap = float(np.linalg.norm(here - centre)) - obstacle.radius
            inside, margin = gap < ctrl.params["delta"], f"clearance {gap:.3g} m < delta"
        if inside:
            self.say(self.mav.MAV_SEVERITY_WARNING,
                     f"obstacle slot {slot} is inside the safety boundary ({margin}): "
                     f"the filter will hold the vehicle against it")

    # ---- the loop ---------------------------------------------------------------------

    def run(self, until_us: int | None = None) -> None:
        """Serve links and fly until stopped (or the clock reaches until_us)."""
        socks = [link.sock for link in self.links]
        self.clock.start()
        while not self.stopped and (until_us is None or self.t_us < until_us):
            self.service()
            if self.clock.ready():
                self.step()
                if self.clock.lockstep and self.t_us >= self.clock.granted_us:
                    self.report_lockstep()
            elif not self._busy:  # a list going out is paced at PARAM_LIST_RATE_HZ
                idle_s = 1.0 / PARAM_LIST_RATE_HZ if self._listing else 0.05
                select.select(socks, [], [], min(self.clock.wait_s(), idle_s))

    def service(self) -> None:
        """One pass over the links, bounded in time (SERVICE_BUDGET_S): a datagram from
        each link in turn, its messages answered, until none waits or the time is up (at
        least one round); then the next PARAM_VALUEs of the lists going out."""
        end = time.perf_counter() + SERVICE_BUDGET_S
        waiting = list(self.links)
        while waiting:
            for link in list(waiting):
                got = link.receive()
                if got is None:
                    waiting.remove(link)
                    continue
                for address, msg in got:
                    try:
                        handlers.handle(self, link, address, msg)
                    except Exception as e:  # noqa: BLE001 — a handler bug must not stop the flight
                        self.internal_errors += 1
                        self.say(self.mav.MAV_SEVERITY_ERROR,
                                 f"internal error on {msg.get_type()}: {type(e).__name__}: {e}")
            if time.perf_counter() >= end:
                break
        self._busy = bool(waiting)
        self._listing = False
        for link in self.links:
            self._announce_refusals(link)
            self._listing |= self._send_params(link)
        self.missions.service()
        if self.clock.lockstep and not self.clock.ready():
            now = time.monotonic()  # a paused clock still shows itself to clients
            if now - self._wall_heartbeat >= 1.0:
                self._wall_heartbeat = now
                self.broadcast(telemetry.heartbeat(self))

    def request_param_list(self, sender) -> None:
        """PARAM_REQUEST_LIST from `sender` (a links.Sender): its list starts unless it is
        going out (a request then continues it: a flood of requests costs one list), or
        ended less than PARAM_LIST_HOLDOFF_S ago, or MAX_PARAM_LISTS are going out."""
        lists = self.param_lists[sender.link]
        now = time.monotonic()
        if sender.address in lists.going or now - lists.ended.get(
                sender.address, -math.inf) < PARAM_LIST_HOLDOFF_S:
            return
        if len(lists.going) >= MAX_PARAM_LISTS:
            self.tell(sender, self.mav.MAV_SEVERITY_WARNING,
                      f"parameter list refused: {MAX_PARAM_LISTS} going out already")
            return
        lists.going[sender.address] = [sender, 0]

    def _send_params(self, link: Link) -> bool:
        """The next values of the lists going out, one list after the other, as the pace
        admits; True while values remain."""
        lists = self.param_lists[link]
        names = self.params.names
        for address, entry in list(lists.going.items()):
            sender, at = entry
            while at < len(names) and lists.pace.admit():
                sender.reply(self.param_value(names[at]))
                at += 1
            entry[1] = at
            if at < len(names):
                return True
            del lists.going[address]
            lists.ended[address] = now = time.monotonic()
            if len(lists.ended) > 4 * TOLD_MAX:  # forget the holdoffs that are over
                lists.ended = {a: t for a, t in lists.ended.items()
                               if now - t < PARAM_LIST_HOLDOFF_S}
        return False

    def _announce_refusals(self, link: Link) -> None:
        """STATUSTEXT for frames a signed link refused, at most every REFUSAL_NOTICE_S."""
        refused = link.codec.dropped["unsigned"]
        if refused == link.refusals_announced:  # the usual case, every tick
            return
        now = time.monotonic()
        if now - link.refusal_notice >= REFUSAL_NOTICE_S:
            self.say(self.mav.MAV_SEVERITY_WARNING,
                     f"{link.config.name} link is signed: refused "
                     f"{refused - link.refusals_announced} unsigned or MAVLink 1 frame(s)")
            link.refusals_announced, link.refusal_notice = refused, now

    def step(self) -> None:
        """One physics period."""
        t = self.t_us
        if self.task is not None:
            if (done := self.task.take(self.air.ctrl.outputs, t, idle=not self.armed)) \
                    is not None:
                self._apply(done, inline=False)
            self._watch_task()
        if self.armed and t >= self.next_control_us:
            commander.failsafes(self)
            self._control()
            self.next_control_us = t + round(self.air.ctrl.period_s * 1e6)
        self._telemetry()
        if self.armed:
            try:
                self.x = self.air.advance(self.x)
            except Diverged as e:
                commander.terminate(self, f"plant diverged: {e}")
        elif not self.on_stand:
            self.x = world.fall(self.x, self.air.state_fields, self.air.physics_period_s)
        self._touch_ground()
        self.clock.tick()
        if self.armed:
            commander.progress(self)

    def _touch_ground(self) -> None:
        """The ground at home altitude stops the vehicle; an impact, or a contact while
        flying anything but a landing, is announced."""
        impact = world.ground(self.x, self.air.state_fields, not self.armed, self.ground_z)
        if impact is None:
            self.airborne |= self.x[self.axes[-1]] < self.ground_z + navigator.LANDED_Z_M
            return
        if impact > IMPACT_NOTICE_M_S:
            self.say(self.mav.MAV_SEVERITY_CRITICAL, f"ground impact at {impact:.1f} m/s")
        elif self.airborne and self.armed and self.mode != MODE_OF["LAND"]:
            self.say(self.mav.MAV_SEVERITY_WARNING,
                     f"ground contact in {MODES[self.mode]}, not landing")
        self.airborne = False

    def _reference_at(self, t: float) -> np.ndarray:
        return reference_at(self.trajectory, t, self.dim)

    def _obstacles_now(self):
        live = [o for s, o in sorted(self.obstacles.items()) if s < self.air.ctrl.obstacles_max]
        n = len(live)
        pos, vel, acc = (np.empty((n, self.dim)) for _ in range(3))
        for i, o in enumerate(live):
            dt = seconds(self.t_us - o.stamp_us)
            pos[i] = o.position + o.velocity * dt + 0.5 * o.acceleration * dt * dt
            vel[i] = o.velocity + o.acceleration * dt
            acc[i] = o.acceleration
        return pos, vel, acc, np.array([o.radius for o in live])

    def _control(self) -> None:
        """A control step on a snapshot of now (state, time, obstacles). Lockstep: run now,
        applied now. Real time: handed to the task, unless it is not up and built yet or
        has failed in this flight (then run now, from the vehicle's own copy)."""
        step = Step(self.t_us, seconds(self.t_us - self.trajectory_t0_us), self.x.copy(),
                    self._obstacles_now())
        self.flown = True
        task = self.task
        if task is not None and task.stepping and not self._inline_step and not self.task_lost:
            if task.submit(step, self.trajectory):
                self.control_steps += 1
        else:
            self._inline_step = False
            self.control_steps += 1
            self._apply(run_step(self.air.ctrl, self.airframes, step, self.trajectory,
                                 self.dim), inline=True)

    def _watch_task(self) -> None:
        """A task that has not answered a step within the controller's timeout, or is not
        up within TASK_START_TIMEOUT_US, has failed: the command in force would otherwise
        grow ever older."""
        task = self.task
        if task.waiting is None:
            return
        limit = (max(CONTROL_TIMEOUT_PERIODS * round(self.air.ctrl.period_s * 1e6),
                     CONTROL_TIMEOUT_MIN_US) if task.waiting == "step"
                 else TASK_START_TIMEOUT_US)
        if self.t_us - task.since_us > limit:
            self._task_failed(f"controller task not responding for "
                              f"{seconds(self.t_us - task.since_us):.2f} s")

    def _task_failed(self, why: str) -> None:
        """The task is started afresh; a flight goes on, its steps run in the loop from the
        vehicle's own copy of the controller (the same generated code and parameters)."""
        self.task.restart(self.t_us)
        if self.armed:
            self.task_lost = True
            self.say(self.mav.MAV_SEVERITY_CRITICAL, f"{why}: flying on with the vehicle's "
                                                     f"own controller; task restarted")
        else:
            self.say(self.mav.MAV_SEVERITY_WARNING, f"{why}; task restarted")

    def _apply(self, done: Result, inline: bool) -> None:
        """Latch a finished step's command into the plant; report it. A failed step
        terminates the flight only if the vehicle's own controller failed, or refused its
        input (a state not finite, which no controller flies)."""
        if done.error is not None:
            e = done.error
            if isinstance(e, NonFiniteInputError):
                if self.armed:
                    commander.terminate(self, f"controller refused its input: {e}")
            elif inline:
                if self.armed:
                    commander.terminate(self, f"controller failed: {type(e).__name__}: {e}")
            else:
                self._task_failed(f"controller task failed: {type(e).__name__}: {e}")
            return
        if not self.armed or done.airframe != self.airframes:  # disarmed or switched meanwhile
            return
        self.air.latch(done.outputs)
        self.step_us, self.decision_us = done.step_us, done.call_ns * 1e-3
        out = done.outputs
        if "fallback" in out:
            self.control_status = int(out["status"][0])
            self.control_iterations = int(out["iterations"][0])
            fallback = bool(out["fallback"][0])
            self.fallbacks += fallback
            if fallback and not self.in_fallback:
                name = self.air.ctrl.status_names[str(self.control_status)]
                self.say(self.mav.MAV_SEVERITY_WARNING,
                         f"MPC solver {name}: flying the shifted previous plan")
            self.in_fallback = fallback
        self._send_status(done)

    def _send_status(self, done: Result) -> None:
        out = done.outputs
        h1 = float(out["h1"][0]) if "h1" in out else math.nan
        active = int(out["active"][0] > 0.5) if "active" in out else 0
        msg = self.mav.MAVLink_quadcbf_controller_status_message(
            done.t_us, self.decision_us, self.step_us, h1, CONTROLLERS.index(self.controller),
            active, self.control_status, min(max(self.control_iterations, 0), 255),
            self.fallbacks,
            self.clock.deadline_misses)
        for link in self.links:  # every control step, or at the link's interval
            s = link.streams.get("QUADCBF_CONTROLLER_STATUS")
            if s and s.interval_us > 0 and self.t_us >= s.next_us:
                s.next_us = self.t_us + s.interval_us
                link.send(msg)

    def report_lockstep(self) -> None:
        if self.lockstep_peer is not None:
            self.lockstep_peer.reply(self.mav.MAVLink_quadcbf_lockstep_message(self.t_us, 0, 0))
            self.lockstep_peer = None

    def _telemetry(self) -> None:
        """The streams due now. In real time within TELEMETRY_BUDGET_S: the streams left
        over stay due, and the next period starts with them (all streams at 1 kHz on two
        links ran the vehicle slower than real time)."""
        streams, n = self._streams, len(self._streams)
        end = math.inf if self.clock.lockstep else time.perf_counter() + TELEMETRY_BUDGET_S
        for k in range(n):
            i = (self._stream_turn + k) % n
            link, name, s = streams[i]
            if s.interval_us <= 0 or self.t_us < s.next_us:
                continue
            s.next_us = self.t_us + s.interval_us
            link.send(telemetry.BUILDERS[name](self))
            if time.perf_counter() >= end:
                self._stream_turn = (i + 1) % n
                return

    def close(self) -> None:
        if self.task is not None:
            self.task.close()
        for link in self.links:
            link.close()
