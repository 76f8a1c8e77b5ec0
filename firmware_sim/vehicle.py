"""The SITL vehicle: the generated plant and controller of the offline harness
(harness.simulate.Airframe) behind MAVLink links, one simulation clock in microseconds.

One loop, one thread: drain every link, serve the protocols, and when the clock allows,
run one physics period (1 ms) — a control step first when one is due, then the
telemetry due at that instant (so a sample stamped t carries the state at t), then the
plant. Modes, commands and encoding follow PX4 (docs/sitl.md).
"""

from __future__ import annotations

import math
import select
import time
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from firmware_sim import telemetry
from firmware_sim.codec import dialect
from firmware_sim.telemetry import MODE_OF, MODES
from firmware_sim.links import Clock, Link, LinkConfig
from firmware_sim.mission import Home, MissionStore, mission_reference
from firmware_sim.parameters import Parameter, ParameterError, ParameterTable
from harness.controllers import (CONTROLLERS, NMPC, ClosedFormCBF, NonFiniteInputError,
                                 with_overrides)
from harness.generated import load_manifest
from harness.scenario import AXES, WaypointReference, ned_index
from harness.simulate import Airframe, Diverged, seconds

FORCE_ARM = 21196  # param2 of MAV_CMD_COMPONENT_ARM_DISARM that skips checks
OFFBOARD_ENTRY_S = 0.5  # OFFBOARD needs a setpoint this fresh (setpoints streamed ≥ 2 Hz)
LANDED_Z_M = -0.05  # NED z above which (and slow) a landing vehicle is on the ground
PREFIX = {"cbf-eb": "EB", "cbf-cb": "CB", "mpc-dc": "DC", "mpc-cbf": "MCBF",
          "mpc-cbf-cont": "MCC"}
VEHICLE_SOLVERS = ("sqp", "rti", "ipopt-c")  # the MPC solvers a vehicle can carry (C only)
DLL_ACTIONS = ("none", "hold", "return", "land")  # NAV_DLL_ACT, PX4 numbering 0–3
PROFILES = ("linear", "quintic")  # QC_WP_PROFILE
STATUSTEXT_MAX = 50
REFUSAL_NOTICE_S = 5.0  # wall time between notices of refused unsigned frames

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


def param_name(controller: str, name: str) -> str:
    """The MAVLink parameter of a controller's runtime parameter: EB_DELTA, MCBF_GAMMA, …"""
    return f"{PREFIX[controller]}_{name.upper()}"


def controller_params(table: dict[str, float], controller: str) -> dict[str, float]:
    """A controller's runtime parameters, by their own names, from a parameter table."""
    prefix = PREFIX[controller] + "_"
    return {n[len(prefix):].lower(): v for n, v in table.items() if n.startswith(prefix)}


class Hold:
    """A reference that stays at one point."""

    def __init__(self, point):
        self.point = np.asarray(point, dtype=float)

    def evaluate(self, t: float, dim: int):
        return self.point, np.zeros(dim), np.zeros(dim)


@dataclass
class Setpoint:
    """One SET_POSITION_TARGET_LOCAL_NED, extrapolated at constant acceleration from its
    receipt; fields the type mask ignores are 0 (velocity, acceleration) or the position
    at receipt."""

    position: np.ndarray
    velocity: np.ndarray
    acceleration: np.ndarray
    received_us: int

    def evaluate(self, t: float, dim: int):
        return (self.position + self.velocity * t + 0.5 * self.acceleration * t * t,
                self.velocity + self.acceleration * t, self.acceleration)


@dataclass
class ObstacleState:
    position: np.ndarray  # (dim,), at stamp_us
    velocity: np.ndarray
    acceleration: np.ndarray
    radius: float
    stamp_us: int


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


class Vehicle:
    """One simulated vehicle: state machine (armed, mode, failsafes), the airframe it flies,
    its links and the MAVLink services on them. :meth:`run` is the whole loop."""

    def __init__(self, opts: Options):
        self.mav = mav = dialect()
        self.opts = opts
        self.dim = opts.dim
        if opts.dim not in (2, 3):
            raise ValueError(f"dim must be 2 or 3, got {opts.dim}")
        if len(opts.start_m) != opts.dim:
            raise ValueError(f"start position needs {opts.dim} coordinates, got "
                             f"{len(opts.start_m)}")
        if not all(math.isfinite(v) for v in opts.start_m):
            raise ValueError(f"start position is not finite: {opts.start_m}")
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
        self.clock = Clock(round(self.air.physics_period_s * 1e6), opts.lockstep, opts.speed)
        self.params = self._parameter_table(manifest)
        self.links = [Link.open(cfg, opts.system_id, opts.component_id, i)
                      for i, cfg in enumerate(opts.links)]
        self.missions = MissionStore(mav, opts.home, self._send_to, self.say,
                                     self._mission_committed)
        sf = self.air.state_fields
        self.axes = [sf.index(a) for a in AXES[opts.dim]]  # position in the state
        self.ned = ned_index(opts.dim)  # position in a NED vector
        self.x = np.zeros(len(sf))
        self.x[self.axes] = opts.start_m
        self.armed = False
        self.mode = MODE_OF["LOITER"]
        self.landed_state = mav.MAV_LANDED_STATE_ON_GROUND
        self.trajectory = Hold(opts.start_m)
        self.trajectory_t0_us = 0
        self.mission_segments: list[int] = []  # mission seq each segment ends at
        self.mission_reached = 0
        self.mission_seq = 0
        self.land_after = False  # the trajectory ends in a landing
        self.setpoint: Setpoint | None = None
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
        self._wall_heartbeat = 0.0
        self._text_id = 0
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
            for name, value in defaults.items():
                params.append(Parameter(param_name(c, name), float(value),
                                        check=self._controller_check(c, name)))
        return ParameterTable(params)

    def _controller_check(self, controller: str, name: str):
        kind = NMPC if controller.startswith("mpc-") else ClosedFormCBF

        def check(value: float) -> None:
            update = {name: value}
            try:
                if controller == self.controller:
                    self.air.set_params(update)
                else:  # validate now, apply when selected
                    current = controller_params(self.params.values(), controller)
                    with_overrides(controller, current, update, kind.positive,
                                   kind.unit_interval)
            except ValueError as e:
                raise ParameterError(str(e)) from None
            self.overrides[controller][name] = value
        return check

    def _switch(self, controller: str, solver: str) -> None:
        mpc = controller.startswith("mpc-")
        try:
            air = Airframe(controller, self.dim, self.overrides[controller],
                           solver if mpc else None)
        except ValueError as e:
            raise ParameterError(str(e)) from None
        if air.state_fields != self.air.state_fields:
            raise ParameterError(f"{controller} flies another state")
        self.air, self.controller, self.solver = air, controller, solver
        self.next_control_us = self.clock.now_us

    # ---- output -----------------------------------------------------------------------

    def _send_to(self, peer, msg) -> None:
        peer[0].send(msg)

    def broadcast(self, msg) -> None:
        for link in self.links:
            link.send(msg)

    def say(self, severity: int, text: str) -> None:
        """STATUSTEXT on every link, split in 50-character chunks."""
        data = text.encode()[:STATUSTEXT_MAX * 4]
        chunks = [data[i:i + STATUSTEXT_MAX] for i in range(0, len(data), STATUSTEXT_MAX)]
        ident = 0  # 0: a single-chunk text
        if len(chunks) > 1:
            self._text_id = self._text_id % 65535 + 1
            ident = self._text_id
        for seq, chunk in enumerate(chunks):
            self.broadcast(self.mav.MAVLink_statustext_message(severity, chunk, ident, seq))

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
                    self._report_lockstep()
            else:
                select.select(socks, [], [], min(self.clock.wait_s(), 0.05))

    def service(self) -> None:
        for link in self.links:
            for msg in link.receive():
                self.handle(link, msg)
            self._announce_refusals(link)
        self.missions.service()
        if self.clock.lockstep and not self.clock.ready():
            now = time.monotonic()  # a paused clock still shows itself to clients
            if now - self._wall_heartbeat >= 1.0:
                self._wall_heartbeat = now
                self.broadcast(telemetry.heartbeat(self))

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
        if self.armed and t >= self.next_control_us:
            self._failsafes()
            self._control()
            self.next_control_us = t + round(self.air.ctrl.period_s * 1e6)
        self._telemetry()
        if self.armed:
            try:
                self.x = self.air.advance(self.x)
            except Diverged as e:
                self._terminate(f"plant diverged: {e}")
        self.clock.tick()
        if self.armed:
            self._progress()

    def _reference_at(self, t: float) -> np.ndarray:
        return np.concatenate(self.trajectory.evaluate(t, self.dim))

    def _obstacles_now(self):
        live = [o for s, o in sorted(self.obstacles.items()) if s < self.air.ctrl.slots]
        n = len(live)
        pos, vel, acc = (np.empty((n, self.dim)) for _ in range(3))
        for i, o in enumerate(live):
            dt = seconds(self.t_us - o.stamp_us)
            pos[i] = o.position + o.velocity * dt + 0.5 * o.acceleration * dt * dt
            vel[i] = o.velocity + o.acceleration * dt
            acc[i] = o.acceleration
        return pos, vel, acc, np.array([o.radius for o in live])

    def _control(self) -> None:
        t_rel = seconds(self.t_us - self.trajectory_t0_us)
        t0 = time.perf_counter_ns()
        try:
            self.air.decide(t_rel, self.x, self._reference_at, *self._obstacles_now())
        except NonFiniteInputError as e:
            self._terminate(f"controller refused its input: {e}")
            return
        self.step_us = (time.perf_counter_ns() - t0) * 1e-3
        self.decision_us = self.air.ctrl.call_ns * 1e-3
        out = self.air.ctrl.outputs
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
        self._send_status()

    def _send_status(self) -> None:
        out = self.air.ctrl.outputs
        h1 = float(out["h1"][0]) if "h1" in out else math.nan
        active = int(out["active"][0] > 0.5) if "active" in out else 0
        msg = self.mav.MAVLink_quadcbf_controller_status_message(
            self.t_us, self.decision_us, self.step_us, h1, CONTROLLERS.index(self.controller),
            active, self.control_status, min(self.control_iterations, 255), self.fallbacks,
            self.clock.deadline_misses)
        for link in self.links:  # every control step, or at the link's interval
            s = link.streams.get("QUADCBF_CONTROLLER_STATUS")
            if s and s.interval_us > 0 and self.t_us >= s.next_us:
                s.next_us = self.t_us + s.interval_us
                link.send(msg)

    def _terminate(self, why: str) -> None:
        self.say(self.mav.MAV_SEVERITY_EMERGENCY, f"terminated: {why}")
        self.armed = False

    def _progress(self) -> None:
        """Mission items reached, landings completed."""
        mav = self.mav
        t_rel = (self.t_us - self.trajectory_t0_us) * 1e-6
        if self.mode == MODE_OF["MISSION"] and self.mission_segments:
            ends = np.cumsum(self.trajectory.segment_duration_s)
            while self.mission_reached < len(ends) and t_rel >= ends[self.mission_reached]:
                seq = self.mission_segments[self.mission_reached]
                self.broadcast(mav.MAVLink_mission_item_reached_message(seq))
                self.mission_reached += 1
                self.mission_seq = min(seq + 1, len(self.mission_items()) - 1)
            if self.mission_reached == len(ends):
                self.missions.locked = False
                self.say(mav.MAV_SEVERITY_INFO, "mission complete")
                self.mission_segments = []
                if self.land_after:
                    self._begin("LAND")
                else:
                    self._hold_here("LOITER", at=self.trajectory.points_m[-1])
        if self.mode == MODE_OF["TAKEOFF"] and t_rel >= self._trajectory_end():
            self.landed_state = mav.MAV_LANDED_STATE_IN_AIR
            self._hold_here("LOITER", at=self.trajectory.points_m[-1])
        if self.mode in (MODE_OF["LAND"], MODE_OF["RTL"]) and t_rel >= self._trajectory_end():
            if self.mode == MODE_OF["RTL"]:
                self._begin("LAND")
            elif self.position_ned()[2] > LANDED_Z_M and np.linalg.norm(
                    self.velocity_ned()) < 0.2:
                self.armed = False
                self.landed_state = mav.MAV_LANDED_STATE_ON_GROUND
                self.say(mav.MAV_SEVERITY_INFO, "landed, disarmed")

    def _trajectory_end(self) -> float:
        d = getattr(self.trajectory, "segment_duration_s", None)
        return float(sum(d)) if d else 0.0

    def _report_lockstep(self) -> None:
        if self.lockstep_peer is not None:
            self.lockstep_peer.send(self.mav.MAVLink_quadcbf_lockstep_message(self.t_us, 0, 0))
            self.lockstep_peer = None

    # ---- modes, trajectories ----------------------------------------------------------

    def _fly(self, mode: str, trajectory, land_after: bool = False) -> None:
        self.mode = MODE_OF[mode]
        self.trajectory, self.trajectory_t0_us = trajectory, self.t_us
        self.land_after = land_after

    def _hold_here(self, mode: str = "LOITER", at=None) -> None:
        point = self.x[self.axes] if at is None else at
        self._fly(mode, Hold(np.array(point, dtype=float)))

    def _segment(self, target) -> WaypointReference | Hold:
        """Rest-to-rest from here to target at QC_CRUISE (a hold if already there)."""
        here = self.x[self.axes].copy()
        length = float(np.linalg.norm(np.asarray(target) - here))
        if length < 1e-6:
            return Hold(here)
        return WaypointReference(kind="waypoints", points_m=[list(here), list(target)],
                                 segment_duration_s=[length / self.params["QC_CRUISE"]])

    def _begin(self, mode: str, altitude_amsl: float = math.nan) -> str | None:
        """Enter `mode` while armed; returns why not, or None."""
        here = self.x[self.axes].copy()
        if mode == "LOITER":
            self._hold_here()
        elif mode == "TAKEOFF":
            up = (altitude_amsl - self.opts.home.alt_m if math.isfinite(altitude_amsl)
                  else self.params["MIS_TAKEOFF_ALT"])
            target = here.copy()
            target[-1] = -up
            self.landed_state = self.mav.MAV_LANDED_STATE_TAKEOFF
            self._fly("TAKEOFF", self._segment(target))
        elif mode == "LAND":
            target = here.copy()
            target[-1] = 0.0
            self.landed_state = self.mav.MAV_LANDED_STATE_LANDING
            self._fly("LAND", self._segment(target))
        elif mode == "RTL":
            target = here.copy()
            target[:-1] = 0.0
            self._fly("RTL", self._segment(target))
        elif mode == "MISSION":
            return self._start_mission()
        elif mode == "OFFBOARD":
            sp = self.setpoint
            if sp is None or (self.t_us - sp.received_us) * 1e-6 > OFFBOARD_ENTRY_S:
                return "OFFBOARD refused: stream setpoints (>= 2 Hz) first"
            self.mode, self.trajectory, self.trajectory_t0_us = (
                MODE_OF["OFFBOARD"], sp, sp.received_us)
        return None

    def mission_items(self) -> list:
        return self.missions.lists[self.mav.MAV_MISSION_TYPE_MISSION]

    def _start_mission(self) -> str | None:
        mav = self.mav
        items = self.mission_items()
        ref, self.mission_segments = mission_reference(
            mav, items, self.x[self.axes], self.opts.home, self.params["QC_CRUISE"],
            PROFILES[int(self.params["QC_WP_PROFILE"])], self.dim)
        if ref is None:
            return "MISSION refused: no mission waypoint away from here"
        self.mission_reached = 0
        self.missions.locked = True
        self.landed_state = mav.MAV_LANDED_STATE_IN_AIR
        self._fly("MISSION", ref,
                  land_after=bool(items) and items[-1].command == mav.MAV_CMD_NAV_LAND)
        self.say(mav.MAV_SEVERITY_INFO, f"mission started: {len(ref.segment_duration_s)} "
                                        f"segment(s), {self._trajectory_end():.1f} s")
        return None

    def _mission_committed(self, mission_type: int) -> None:
        if mission_type == self.mav.MAV_MISSION_TYPE_MISSION:
            self.mission_seq = 0

    def set_mode(self, mode: str) -> str | None:
        """Switch mode (armed: at once; disarmed: on arming). Returns why not, or None."""
        if self.mode == MODE_OF["MISSION"] and mode != "MISSION":
            self.missions.locked = False
            self.mission_segments = []
        if not self.armed:
            if mode == "OFFBOARD" and self.setpoint is None:
                return "OFFBOARD refused: stream setpoints (>= 2 Hz) first"
            self.mode = MODE_OF[mode]
            return None
        return self._begin(mode)

    def arm(self, arm: bool, force: bool) -> str | None:
        mav = self.mav
        if not arm:
            self.armed = False
            self.missions.locked = False
            self.say(mav.MAV_SEVERITY_INFO, "disarmed")
            return None
        if self.armed:
            return None
        if not force and not np.isfinite(self.x).all():
            return "arming refused: state not finite"
        self.armed = True
        self.fallbacks = 0
        self.in_fallback = False
        self.next_control_us = self.t_us
        self.say(mav.MAV_SEVERITY_INFO, f"armed, controller {self.controller}")
        why = self._begin(MODES[self.mode])
        if why is not None:
            self._hold_here()
            self.say(mav.MAV_SEVERITY_WARNING, why)
        return None

    # ---- failsafes --------------------------------------------------------------------

    def _failsafes(self) -> None:
        mav = self.mav
        if self.mode == MODE_OF["OFFBOARD"]:
            age = (self.t_us - self.setpoint.received_us) * 1e-6
            if age > self.params["COM_OF_LOSS_T"]:
                self._hold_here()
                self.say(mav.MAV_SEVERITY_CRITICAL,
                         f"failsafe: offboard setpoints lost for {age:.2f} s, holding")
        if self.last_gcs_heartbeat_us is None:
            return
        silent = (self.t_us - self.last_gcs_heartbeat_us) * 1e-6
        if not self.gcs_lost and silent > self.params["COM_DL_LOSS_T"]:
            self.gcs_lost = True
            action = DLL_ACTIONS[int(self.params["NAV_DLL_ACT"])]
            self.say(mav.MAV_SEVERITY_CRITICAL,
                     f"failsafe: no GCS heartbeat for {silent:.1f} s, action: {action}")
            if action != "none":
                self._begin({"hold": "LOITER", "return": "RTL", "land": "LAND"}[action])

    # ---- receive ----------------------------------------------------------------------

    def _addressed(self, msg) -> bool:
        ts = getattr(msg, "target_system", 0)
        tc = getattr(msg, "target_component", 0)
        return ts in (0, self.opts.system_id) and tc in (0, self.opts.component_id)

    def handle(self, link: Link, msg) -> None:
        kind = msg.get_type()
        if kind == "HEARTBEAT":
            if msg.type == self.mav.MAV_TYPE_GCS:
                self._gcs_alive()
            return
        if kind == "TIMESYNC":
            if msg.tc1 == 0:
                link.send(self.mav.MAVLink_timesync_message(self.t_us * 1000, msg.ts1))
            return
        if not self._addressed(msg):
            return
        peer = (link, msg.get_srcSystem(), msg.get_srcComponent())
        handler = self._handlers.get(kind)
        if handler is not None:
            handler(link, peer, msg)
        elif kind.startswith("MISSION_"):
            self.missions.handle(peer, msg)

    @cached_property
    def _handlers(self):
        """Message type → handler, for messages addressed to this vehicle."""
        return {"COMMAND_LONG": self._command, "COMMAND_INT": self._command,
                "PARAM_REQUEST_LIST": self._param_list, "PARAM_REQUEST_READ": self._param_read,
                "PARAM_SET": self._param_set, "SET_POSITION_TARGET_LOCAL_NED": self._setpoint,
                "QUADCBF_OBSTACLE": self._obstacle, "QUADCBF_LOCKSTEP": self._lockstep,
                "MISSION_SET_CURRENT": self._mission_set_current,
                "REQUEST_DATA_STREAM": lambda *a: None}  # legacy: streams are on already

    def _gcs_alive(self) -> None:
        self.last_gcs_heartbeat_us = self.t_us
        if self.gcs_lost:
            self.gcs_lost = False
            self.say(self.mav.MAV_SEVERITY_INFO, "GCS heartbeat regained")

    def _lockstep(self, link, peer, msg) -> None:
        """A grant is also a sign of life: the ground's 1 Hz heartbeat is wall time,
        which a lockstep clock may outrun many times over."""
        if self.clock.lockstep:
            self._gcs_alive()
            self.clock.granted_us = max(self.clock.granted_us, int(msg.time_usec))
            self.lockstep_peer = link
            if not self.clock.ready():
                self._report_lockstep()

    def _obstacle(self, link, peer, msg) -> None:
        p = np.array([msg.x, msg.y, msg.z])[self.ned]
        v = np.array([msg.vx, msg.vy, msg.vz])[self.ned]
        a = np.array([msg.ax, msg.ay, msg.az])[self.ned]
        slots = self.air.ctrl.slots
        if msg.slot >= slots:
            self.say(self.mav.MAV_SEVERITY_WARNING,
                     f"obstacle slot {msg.slot} refused: {self.controller} has {slots}")
            return
        if not msg.active:
            self.obstacles.pop(msg.slot, None)
            return
        if not (np.isfinite([*p, *v, *a, msg.radius]).all() and msg.radius >= 0):
            self.say(self.mav.MAV_SEVERITY_WARNING,
                     f"obstacle slot {msg.slot} refused: non-finite state or negative radius")
            return
        self.obstacles[msg.slot] = ObstacleState(p, v, a, float(msg.radius), int(msg.time_usec))

    def _setpoint(self, link, peer, msg) -> None:
        mav = self.mav
        if msg.coordinate_frame != mav.MAV_FRAME_LOCAL_NED:
            self.say(mav.MAV_SEVERITY_WARNING,
                     f"setpoint refused: frame {msg.coordinate_frame}, only LOCAL_NED (1)")
            return
        m = msg.type_mask

        def part(values, first_bit):
            ignored = [(m >> (first_bit + i)) & 1 for i in range(3)]
            out = np.array([0.0 if ig else v for v, ig in zip(values, ignored)])
            return out[self.ned], np.array(ignored, bool)[self.ned]

        p, p_ignored = part([msg.x, msg.y, msg.z], 0)
        v, _ = part([msg.vx, msg.vy, msg.vz], 3)
        a, _ = part([msg.afx, msg.afy, msg.afz], 6)
        p = np.where(p_ignored, self.x[self.axes], p)
        if not np.isfinite([*p, *v, *a]).all():
            self.say(mav.MAV_SEVERITY_WARNING, "setpoint refused: not finite")
            return
        self.setpoint = Setpoint(p, v, a, self.t_us)
        if self.armed and self.mode == MODE_OF["OFFBOARD"]:
            self.trajectory, self.trajectory_t0_us = self.setpoint, self.t_us

    def _mission_set_current(self, link, peer, msg) -> None:
        if 0 <= msg.seq < max(1, len(self.mission_items())):
            self.mission_seq = msg.seq
        link.send(telemetry.mission_current(self))

    # ---- commands ---------------------------------------------------------------------

    def _command(self, link, peer, msg) -> None:
        mav = self.mav
        cmd = msg.command
        tail = ((msg.param5, msg.param6, msg.param7) if msg.get_type() == "COMMAND_LONG"
                else (msg.x, msg.y, msg.z))  # COMMAND_INT
        p = [msg.param1, msg.param2, msg.param3, msg.param4, *tail]
        result, why, reply = mav.MAV_RESULT_ACCEPTED, None, None
        if cmd == mav.MAV_CMD_COMPONENT_ARM_DISARM:
            why = self.arm(p[0] > 0.5, p[1] == FORCE_ARM)
        elif cmd == mav.MAV_CMD_DO_SET_MODE:
            name = MODES.get((int(p[1]), int(p[2])))
            if not int(p[0]) & mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED or name is None:
                why = f"mode {int(p[1])}.{int(p[2])} not supported"
            else:
                why = self.set_mode(name)
        elif cmd in (mav.MAV_CMD_NAV_TAKEOFF, mav.MAV_CMD_NAV_LAND,
                     mav.MAV_CMD_NAV_RETURN_TO_LAUNCH, mav.MAV_CMD_MISSION_START):
            mode = {mav.MAV_CMD_NAV_TAKEOFF: "TAKEOFF", mav.MAV_CMD_NAV_LAND: "LAND",
                    mav.MAV_CMD_NAV_RETURN_TO_LAUNCH: "RTL",
                    mav.MAV_CMD_MISSION_START: "MISSION"}[cmd]
            if not self.armed and mode != "MISSION":
                why = f"{mode} refused: disarmed"
            elif mode == "TAKEOFF":
                why = self._begin("TAKEOFF", p[6])
            else:
                why = self.set_mode(mode)
        elif cmd == mav.MAV_CMD_SET_MESSAGE_INTERVAL:
            why = self._set_interval(link, int(p[0]), p[1])
        elif cmd == mav.MAV_CMD_GET_MESSAGE_INTERVAL:
            name = self._message_name(int(p[0]))
            s = link.streams.get(name)
            reply = mav.MAVLink_message_interval_message(
                int(p[0]), (s.interval_us if s and s.interval_us > 0 else -1) if name else 0)
        elif cmd in (mav.MAV_CMD_REQUEST_MESSAGE, mav.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES):
            msg_id = int(p[0]) if cmd == mav.MAV_CMD_REQUEST_MESSAGE else \
                mav.MAVLINK_MSG_ID_AUTOPILOT_VERSION
            builder = telemetry.BUILDERS.get(self._message_name(msg_id))
            if builder is None:
                result = mav.MAV_RESULT_UNSUPPORTED
            else:
                reply = builder(self)
        else:
            result = mav.MAV_RESULT_UNSUPPORTED
        if why is not None:
            result = mav.MAV_RESULT_DENIED
            self.say(mav.MAV_SEVERITY_WARNING, why)
        link.send(mav.MAVLink_command_ack_message(cmd, result, 0, 0, peer[1], peer[2]))
        if reply is not None:  # after the ACK, as the command protocol orders it
            link.send(reply)

    def _message_name(self, msg_id: int) -> str | None:
        cls = self.mav.mavlink_map.get(msg_id)
        return cls.msgname if cls is not None else None

    def _set_interval(self, link, msg_id: int, interval_us: float) -> str | None:
        name = self._message_name(msg_id)
        if name not in link.config.rates_hz:
            return f"message {msg_id} is not streamed by this vehicle"
        if interval_us == 0:
            hz = link.config.rates_hz[name]
            link.streams[name].interval_us = round(1e6 / hz) if hz > 0 else 0
        elif interval_us < 0:
            link.streams[name].interval_us = 0
        else:
            link.streams[name].interval_us = max(int(interval_us), self.clock.period_us)
        link.streams[name].next_us = self.t_us
        return None

    # ---- parameters over MAVLink ------------------------------------------------------

    def _param_value(self, name: str):
        return self.mav.MAVLink_param_value_message(
            name.encode(), self.params[name], self.mav.MAV_PARAM_TYPE_REAL32,
            len(self.params), self.params.index(name))

    def _param_list(self, link, peer, msg) -> None:
        for name in self.params.names:
            link.send(self._param_value(name))

    def _param_read(self, link, peer, msg) -> None:
        name = msg.param_id.rstrip("\0") if isinstance(msg.param_id, str) else \
            msg.param_id.decode(errors="replace").rstrip("\0")
        p = self.params.lookup(name, msg.param_index)
        if p is None:
            self.say(self.mav.MAV_SEVERITY_WARNING, f"no parameter {name or msg.param_index}")
            return
        link.send(self._param_value(p.name))

    def _param_set(self, link, peer, msg) -> None:
        name = msg.param_id.rstrip("\0") if isinstance(msg.param_id, str) else \
            msg.param_id.decode(errors="replace").rstrip("\0")
        try:
            self.params.set(name, float(msg.param_value))
        except ParameterError as e:
            self.say(self.mav.MAV_SEVERITY_WARNING, f"PARAM_SET refused: {e}")
            if self.params.lookup(name, -1) is None:
                return
        link.send(self._param_value(name))  # the echo is the ack (old value if refused)

    # ---- telemetry --------------------------------------------------------------------

    def _telemetry(self) -> None:
        for link in self.links:
            for name, s in link.streams.items():
                if name == "QUADCBF_CONTROLLER_STATUS" or s.interval_us <= 0:
                    continue
                if self.t_us >= s.next_us:
                    s.next_us = self.t_us + s.interval_us
                    link.send(telemetry.BUILDERS[name](self))

    def close(self) -> None:
        for link in self.links:
            link.close()
