"""The MAVLink mission protocol (upload, download, clear; mission, fence and rally lists)
and the reference trajectory a mission becomes.

Transfers are timed on the wall clock: they are link business, and must work while a
lockstep clock is paused. An upload is checked item by item and replaces the stored list
only when complete, so a rejected or abandoned upload leaves the old mission in place.
Answers go to the station that asked (links.Sender).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from firmware_sim.envelope import MAX_SPEED_M_S, EnvelopeError, check_position
from firmware_sim.links import Sender
from harness.protocol import Home
from harness.scenario import WaypointReference, ned_index

RETRY_S = 0.25  # re-request an item not received after this long
ABORT_S = 5.0  # abandon a transfer that makes no progress for this long
MIN_SEGMENT_M = 1e-6  # shorter segments are dropped (a mission starting where the vehicle is)
MAX_ITEMS = 500  # per list; a longer MISSION_COUNT is answered MAV_MISSION_NO_SPACE


class MissionItemError(ValueError):
    """An item the vehicle cannot fly; carries the MAV_MISSION_RESULT to answer with."""

    def __init__(self, result: int, text: str):
        super().__init__(text)
        self.result = result


def item_position(mav, item, home: Home) -> np.ndarray:
    """Local NED [m] of a MISSION_ITEM_INT (or legacy MISSION_ITEM) position."""
    F = mav
    integer = item.get_type() == "MISSION_ITEM_INT"
    if item.frame == F.MAV_FRAME_LOCAL_NED:
        scale = 1e-4 if integer else 1.0  # MISSION_ITEM_INT local x, y are m · 1e4
        return np.array([item.x * scale, item.y * scale, item.z])
    relative = {F.MAV_FRAME_GLOBAL_RELATIVE_ALT, F.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT}
    amsl = {F.MAV_FRAME_GLOBAL, F.MAV_FRAME_GLOBAL_INT}
    if item.frame in relative | amsl:
        scale = 1e-7 if integer else 1.0
        north, east = home.to_local(item.x * scale, item.y * scale)
        up = item.z if item.frame in relative else item.z - home.alt_m
        return np.array([north, east, -up])
    raise MissionItemError(F.MAV_MISSION_UNSUPPORTED_FRAME,
                           f"mission item {item.seq}: frame {item.frame} not supported")


def check_item(mav, item, home: Home) -> None:
    """Raise MissionItemError unless `item` is one this vehicle flies."""
    flown = {mav.MAV_CMD_NAV_WAYPOINT, mav.MAV_CMD_NAV_TAKEOFF, mav.MAV_CMD_NAV_LAND}
    if item.command == mav.MAV_CMD_DO_CHANGE_SPEED:
        if not 0 < item.param2 <= MAX_SPEED_M_S:  # also NaN
            raise MissionItemError(mav.MAV_MISSION_INVALID_PARAM2,
                                   f"mission item {item.seq}: speed must be in "
                                   f"(0, {MAX_SPEED_M_S:g}] m/s")
        return
    if item.command not in flown:
        raise MissionItemError(mav.MAV_MISSION_UNSUPPORTED,
                               f"mission item {item.seq}: command {item.command} not supported")
    try:
        check_position(item_position(mav, item, home), f"mission item {item.seq}")
    except EnvelopeError as e:
        raise MissionItemError(mav.MAV_MISSION_INVALID, str(e)) from None


def mission_reference(mav, items, start: np.ndarray, home: Home, cruise_m_s: float,
                      profile: str, dim: int, first: int = 0
                      ) -> tuple[WaypointReference | None, list[int]]:
    """The reference the vehicle flies a mission on: from `start` through the position of
    every NAV item from item `first` on (the current one), each segment at the speed of
    the last DO_CHANGE_SPEED before it, earlier items' included (else `cruise_m_s`), with
    the segment `profile` ("linear": constant speed; "quintic": rest to rest). A planar
    (2D) vehicle drops the east coordinate. Returns the reference (None if no segment is
    left) and the seq of the item each segment ends at."""
    axes = ned_index(dim)
    points, durations, speed = [np.asarray(start, dtype=float)], [], cruise_m_s
    ends: list[int] = []
    for item in items:
        if item.command == mav.MAV_CMD_DO_CHANGE_SPEED:
            speed = float(item.param2)
            continue
        if item.seq < first:
            continue
        p = item_position(mav, item, home)[axes]
        length = float(np.linalg.norm(p - points[-1]))
        if length < MIN_SEGMENT_M:
            continue
        points.append(p)
        durations.append(length / speed)
        ends.append(item.seq)
    if not durations:
        return None, []
    return WaypointReference(kind="waypoints", points_m=[list(p) for p in points],
                             segment_duration_s=durations, profile=profile), ends


@dataclass
class _Transfer:
    sender: Sender  # the station, by link, address and MAVLink identity
    mission_type: int
    count: int
    items: list = field(default_factory=list)
    last_progress: float = field(default_factory=time.monotonic)
    last_request: float = 0.0


class MissionStore:
    """Stored lists per mission type and the one upload in progress, keyed by its sender
    (links.Sender: link, address, system and component), so that two stations with the
    same ids on two ports cannot mix their items into one list.

    The owner supplies `tell(sender, severity, text)`; `committed(type)` is called when an
    upload replaces a list; `flying()` is true while the mission list is being flown: a
    change is refused then, at the upload's start and again at its end (an upload begun
    on the ground does not land in flight), so a failsafe that leaves the mission
    unlocks it.
    """

    def __init__(self, mav, home: Home, tell, committed, flying):
        self.mav, self.home = mav, home
        self.lists: dict[int, list] = {t: [] for t in (mav.MAV_MISSION_TYPE_MISSION,
                                                       mav.MAV_MISSION_TYPE_FENCE,
                                                       mav.MAV_MISSION_TYPE_RALLY)}
        self.upload: _Transfer | None = None
        self._tell, self._committed, self._flying = tell, committed, flying

    def _ack(self, to: Sender, mission_type: int, result: int) -> None:
        to.reply(self.mav.MAVLink_mission_ack_message(to.system, to.component, result,
                                                      mission_type))

    def _request(self, t: _Transfer) -> None:
        t.sender.reply(self.mav.MAVLink_mission_request_int_message(
            t.sender.system, t.sender.component, len(t.items), t.mission_type))
        t.last_request = time.monotonic()

    def uploading(self, mission_type: int) -> bool:
        return self.upload is not None and self.upload.mission_type == mission_type

    def handle(self, sender: Sender, msg) -> None:
        kind = msg.get_type()
        mission_type = getattr(msg, "mission_type", 0)
        if mission_type not in self.lists and kind != "MISSION_ACK":
            self._ack(sender, mission_type, self.mav.MAV_MISSION_UNSUPPORTED)
            return
        if kind == "MISSION_COUNT":
            self._count(sender, msg)
        elif kind in ("MISSION_ITEM_INT", "MISSION_ITEM"):
            self._item(sender, msg)
        elif kind == "MISSION_REQUEST_LIST":
            sender.reply(self.mav.MAVLink_mission_count_message(
                sender.system, sender.component, len(self.lists[mission_type]), mission_type))
        elif kind in ("MISSION_REQUEST_INT", "MISSION_REQUEST"):
            stored = self.lists[mission_type]
            if msg.seq >= len(stored):
                self._ack(sender, mission_type, self.mav.MAV_MISSION_INVALID_SEQUENCE)
                return
            item = stored[msg.seq]
            item.target_system, item.target_component = sender.system, sender.component
            sender.reply(item)
        elif kind == "MISSION_CLEAR_ALL":
            if self._refuse_while_flying(sender, mission_type, "mission change"):
                return
            self.lists[mission_type] = []
            self._ack(sender, mission_type, self.mav.MAV_MISSION_ACCEPTED)
            self._committed(mission_type)

    def _refuse_while_flying(self, sender: Sender, mission_type: int, what: str) -> bool:
        if mission_type == self.mav.MAV_MISSION_TYPE_MISSION and self._flying():
            self._tell(sender, self.mav.MAV_SEVERITY_WARNING,
                       f"{what} refused: the mission is being flown")
            self._ack(sender, mission_type, self.mav.MAV_MISSION_DENIED)
            return True
        return False

    def _count(self, sender: Sender, msg) -> None:
        if self._refuse_while_flying(sender, msg.mission_type, "mission change"):
            return
        if self.upload is not None and self.upload.sender != sender:
            # one at a time, as PX4 answers: MAV_MISSION_ERROR
            self._tell(sender, self.mav.MAV_SEVERITY_WARNING, "mission upload refused: "
                                                              "another is in progress")
            self._ack(sender, msg.mission_type, self.mav.MAV_MISSION_ERROR)
            return
        if msg.count > MAX_ITEMS:
            self._tell(sender, self.mav.MAV_SEVERITY_WARNING,
                       f"mission upload refused: {msg.count} items, at most {MAX_ITEMS}")
            self._ack(sender, msg.mission_type, self.mav.MAV_MISSION_NO_SPACE)
            return
        if msg.count == 0:
            self.upload = None
            self.lists[msg.mission_type] = []
            self._ack(sender, msg.mission_type, self.mav.MAV_MISSION_ACCEPTED)
            self._committed(msg.mission_type)
            return
        self.upload = _Transfer(sender, msg.mission_type, msg.count)
        self._request(self.upload)

    def _item(self, sender: Sender, msg) -> None:
        t = self.upload
        if t is None or t.sender != sender or msg.mission_type != t.mission_type:
            return  # a stray or late item, or another station's: not this transfer's
        if msg.seq != len(t.items):
            self._request(t)  # out of order: ask again for the one we need
            return
        try:
            if t.mission_type == self.mav.MAV_MISSION_TYPE_MISSION:
                check_item(self.mav, msg, self.home)
        except MissionItemError as e:
            self.upload = None
            self._tell(sender, self.mav.MAV_SEVERITY_WARNING, f"mission upload rejected: {e}")
            self._ack(sender, t.mission_type, e.result)
            return
        t.items.append(msg)
        t.last_progress = time.monotonic()
        if len(t.items) < t.count:
            self._request(t)
            return
        self.upload = None
        if self._refuse_while_flying(sender, t.mission_type, "mission upload"):
            return  # armed in MISSION since the upload began: the old list stays
        self.lists[t.mission_type] = t.items
        self._ack(sender, t.mission_type, self.mav.MAV_MISSION_ACCEPTED)
        self._committed(t.mission_type)

    def service(self) -> None:
        """Re-request a late item; abandon a stalled upload (old list kept)."""
        t = self.upload
        if t is None:
            return
        now = time.monotonic()
        if now - t.last_progress > ABORT_S:
            self.upload = None
            self._tell(t.sender, self.mav.MAV_SEVERITY_WARNING,
                       f"mission upload abandoned at item {len(t.items)} of {t.count}: "
                       f"no progress for {ABORT_S:g} s")
            self._ack(t.sender, t.mission_type, self.mav.MAV_MISSION_OPERATION_CANCELLED)
        elif now - t.last_request > RETRY_S:
            self._request(t)
