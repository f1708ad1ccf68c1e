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
READ_BACK_MOST = 10_000  # items a read-back takes: MISSION_COUNT is a uint16, and 65535 from a hostile or
# broken vehicle must not cost 65,535 requests (ArduPilot SITL keeps 650 at most, PX4 a few thousand)


def mission_type_of(msg) -> int:
    # MAVLink 1 frames and old senders leave the extension out: it then means the mission.
    return getattr(msg, "mission_type", 0) or 0


class Download:
    """Read a vehicle's items: MISSION_REQUEST_LIST, COUNT, REQUEST_INT for each, then ACK.

    `expected`: how many items were uploaded, when a read-back checks them: a larger count fails at once
    (as one over READ_BACK_MOST always does). An item no MISSION_ITEM_INT carries fails it too."""

    name = "download"

    def __init__(
        self,
        *,
        target: Target,
        timeouts: ProtocolTimeouts = DEFAULT_TIMEOUTS,
        mission_type: int = mavlink.MAV_MISSION_TYPE_MISSION,
        expected: int | None = None,
    ) -> None:
        self.target, self.timeouts, self.mission_type = target, timeouts, mission_type
        self.expected = expected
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
            too_many = self._too_many()
            if too_many is not None:
                return self.end.invalid(too_many)
            if self.count == 0:
                return self._finish()
            self._retry.arm(now, self.timeouts.item_timeout)
            return Step(send=(self._request(),))
        if kind in ("MISSION_ITEM_INT", "MISSION_ITEM") and self.count is not None:
            if msg.seq != len(self.items):
                return NOTHING  # a duplicate or a late answer to an earlier request
            item = MissionItem.from_wire(msg)
            if kind == "MISSION_ITEM":  # float x/y: any value; MISSION_ITEM_INT's int32 always fit
                try:
                    item.wire_xy()
                except ValueError:
                    return self.end.invalid(
                        f"vehicle {self.target.system} sent back item {msg.seq} with x = {item.x:g}, y = {item.y:g}, "
                        "which no MISSION_ITEM_INT carries"
                    )
            self.items.append(item)
            progress = Progress(op=self.name, done=len(self.items), total=self.count)
            if len(self.items) == self.count:
                return self._finish() + Step(events=(progress,))
            self._retry.arm(now, self.timeouts.item_timeout)
            return Step(send=(self._request(),), events=(progress,))
        if kind == "MISSION_ACK" and msg.type != ACCEPTED:
            name = enum_name("MAV_MISSION_RESULT", msg.type)
            return self.end.refused(f"vehicle {self.target.system} refused the download: {name}", result=name)
        return NOTHING

    def _too_many(self) -> str | None:
        """Why the vehicle's count is not read (None: it is)."""
        who = f"vehicle {self.target.system}"
        assert self.count is not None  # asked once MISSION_COUNT came
        if self.expected is not None and self.count > self.expected:
            return f"{who} holds {self.count} items, {self.expected} were uploaded (none read back)"
        if self.count > READ_BACK_MOST:
            return f"{who} says it holds {self.count} items; a read-back takes at most {READ_BACK_MOST}"
        return None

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
