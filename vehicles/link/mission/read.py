"""Reading a vehicle's list back (MISSION_REQUEST_LIST, then every item) and clearing it (MISSION_CLEAR_ALL),
GCS side, as sans-IO state machines."""

from __future__ import annotations

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from vehicles.items import MissionItem
from vehicles.link.protocol import (
    DEFAULT_TIMEOUTS,
    NOTHING,
    Ending,
    Progress,
    ProtocolTimeouts,
    Retrier,
    Step,
    Target,
    enum_name,
)

ACCEPTED = mavlink.MAV_MISSION_ACCEPTED


def mission_type_of(msg) -> int:
    # MAVLink 1 frames and old senders leave the extension out: it then means the mission.
    return getattr(msg, "mission_type", 0) or 0


class Download:
    """Read a vehicle's items: MISSION_REQUEST_LIST, COUNT, REQUEST_INT for each, then ACK."""

    name = "download"

    def __init__(
        self,
        *,
        target: Target,
        timeouts: ProtocolTimeouts = DEFAULT_TIMEOUTS,
        mission_type: int = mavlink.MAV_MISSION_TYPE_MISSION,
    ) -> None:
        self.target, self.timeouts, self.mission_type = target, timeouts, mission_type
        self.count: int | None = None
        self.items: list[MissionItem] = []
        self.end = Ending(self.name)
        self._retry = Retrier(retries=timeouts.retries)
        self._started = 0.0

    def _request(self):
        t = self.target
        if self.count is None:
            return mavlink.MAVLink_mission_request_list_message(t.system, t.component, self.mission_type)
        return mavlink.MAVLink_mission_request_int_message(t.system, t.component, len(self.items), self.mission_type)

    def _ack(self):
        t = self.target
        return mavlink.MAVLink_mission_ack_message(t.system, t.component, ACCEPTED, self.mission_type)

    def start(self, now: float) -> Step:
        self._started = now
        self._retry.arm(now, self.timeouts.ack_timeout)
        return Step(send=(self._request(),))

    def _finish(self) -> Step:
        return self.end.done(tuple(self.items), send=(self._ack(),))

    def receive(self, msg, now: float) -> Step:
        if self.end.finished or mission_type_of(msg) != self.mission_type:
            return NOTHING
        kind = msg.get_type()
        if kind == "MISSION_COUNT" and self.count is None:
            self.count = msg.count
            if self.count == 0:
                return self._finish()
            self._retry.arm(now, self.timeouts.item_timeout)
            return Step(send=(self._request(),))
        if kind in ("MISSION_ITEM_INT", "MISSION_ITEM") and self.count is not None:
            if msg.seq != len(self.items):
                return NOTHING  # a duplicate or a late answer to an earlier request
            self.items.append(MissionItem.from_wire(msg))
            progress = Progress(op=self.name, done=len(self.items), total=self.count)
            if len(self.items) == self.count:
                return self._finish() + Step(events=(progress,))
            self._retry.arm(now, self.timeouts.item_timeout)
            return Step(send=(self._request(),), events=(progress,))
        if kind == "MISSION_ACK" and msg.type != ACCEPTED:
            name = enum_name("MAV_MISSION_RESULT", msg.type)
            return self.end.refused(f"vehicle {self.target.system} refused the download: {name}", result=name)
        return NOTHING

    def tick(self, now: float) -> Step:
        if self.end.finished or not self._retry.expired(now):
            return NOTHING
        if not self._retry.spend(None if self.count is None else self.timeouts.item_retries):
            what = (
                "no MISSION_COUNT after MISSION_REQUEST_LIST"
                if self.count is None
                else f"item {len(self.items)} of {self.count} never came"
            )
            return self.end.timed_out(f"vehicle {self.target.system}: {what} ({self._retry.used} retries)")
        wait = self.timeouts.ack_timeout if self.count is None else self.timeouts.item_timeout
        self._retry.arm(now, wait, progress=False)
        return Step(send=(self._request(),))


class Clear:
    """MISSION_CLEAR_ALL, answered by a MISSION_ACK."""

    name = "clear"

    def __init__(
        self,
        *,
        target: Target,
        timeouts: ProtocolTimeouts = DEFAULT_TIMEOUTS,
        mission_type: int = mavlink.MAV_MISSION_TYPE_MISSION,
    ) -> None:
        self.target, self.timeouts, self.mission_type = target, timeouts, mission_type
        self.end = Ending(self.name)
        self._retry = Retrier(retries=timeouts.retries)

    def _msg(self):
        return mavlink.MAVLink_mission_clear_all_message(self.target.system, self.target.component, self.mission_type)

    def start(self, now: float) -> Step:
        self._retry.arm(now, self.timeouts.ack_timeout)
        return Step(send=(self._msg(),))

    def receive(self, msg, now: float) -> Step:
        if self.end.finished or msg.get_type() != "MISSION_ACK" or mission_type_of(msg) != self.mission_type:
            return NOTHING
        if msg.type == ACCEPTED:
            return self.end.done()
        name = enum_name("MAV_MISSION_RESULT", msg.type)
        return self.end.refused(f"vehicle {self.target.system} refused to clear: {name}", result=name)

    def tick(self, now: float) -> Step:
        if self.end.finished or not self._retry.expired(now):
            return NOTHING
        if not self._retry.spend():
            return self.end.timed_out(f"vehicle {self.target.system}: no MISSION_ACK to MISSION_CLEAR_ALL")
        self._retry.arm(now, self.timeouts.ack_timeout, progress=False)
        return Step(send=(self._msg(),))
