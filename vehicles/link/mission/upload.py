"""Uploading a list to a vehicle (MISSION_COUNT or MISSION_WRITE_PARTIAL_LIST, then the items it asks for), GCS
side, as a sans-IO state machine; a lost final ACK, or an error ACK after every item went out, is settled by
reading the list back.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from vehicles.firmware import GENERIC, Firmware, holds
from vehicles.items import MissionItem
from vehicles.link.codec import pack_item
from vehicles.link.mission.read import ACCEPTED, Download, mission_type_of
from vehicles.link.protocol import (
    DEFAULT_TIMEOUTS,
    NOTHING,
    Done,
    Ending,
    Failed,
    Progress,
    ProtocolTimeouts,
    Retrier,
    Step,
    Target,
    enum_name,
)

_REQUESTS = frozenset({"MISSION_REQUEST_INT", "MISSION_REQUEST"})


@dataclass(frozen=True, kw_only=True)
class TransferStats:
    """How an upload or download went: items moved, messages resent, seconds taken."""

    items: int
    resent: int
    seconds: float
    confirmed_by_download: bool = False  # the final ACK never came; a read-back showed the items arrived


def check_numbering(items: Sequence[MissionItem], first: int = 0) -> None:
    """Raise ValueError unless items are numbered first, first+1, ... of one mission type."""
    for i, item in enumerate(items):
        if item.seq != first + i:
            raise ValueError(f"item {i} has seq {item.seq}, expected {first + i}")
    if len({it.mission_type for it in items}) > 1:
        raise ValueError("items of several mission types in one transfer")


def _text(msg) -> str | None:
    """A STATUSTEXT's words if it is a warning or worse (INFO chatter such as "EKF3 IMU0 origin set" is no reason)."""
    if msg.get_type() != "STATUSTEXT" or msg.severity > mavlink.MAV_SEVERITY_WARNING:
        return None
    text = msg.text if isinstance(msg.text, str) else bytes(msg.text).decode("utf-8", "replace")
    return text.rstrip("\x00").strip() or None


def _gloss(result: int, item: MissionItem | None) -> str:
    """What a refusal means: the value refused for INVALID_PARAMn, the dialect's words otherwise."""
    param = _REFUSED_PARAM.get(result)
    if param is not None and item is not None:
        value = getattr(item, param)
        return f"{param} = {'NaN' if value is None else f'{value:g}'}"
    entry = mavlink.enums["MAV_MISSION_RESULT"].get(result)
    if entry is None or not entry.description or result == mavlink.MAV_MISSION_ERROR:
        return ""  # ERROR is "generic error / not accepting mission commands at all": no help
    return entry.description.rstrip(".").lower()


_REFUSED_PARAM = {
    mavlink.MAV_MISSION_INVALID_PARAM1: "param1",
    mavlink.MAV_MISSION_INVALID_PARAM2: "param2",
    mavlink.MAV_MISSION_INVALID_PARAM3: "param3",
    mavlink.MAV_MISSION_INVALID_PARAM4: "param4",
    mavlink.MAV_MISSION_INVALID_PARAM5_X: "x",
    mavlink.MAV_MISSION_INVALID_PARAM6_Y: "y",
    mavlink.MAV_MISSION_INVALID_PARAM7: "z",
}


class Upload:
    """Send items to a vehicle: MISSION_COUNT (or WRITE_PARTIAL_LIST), answer requests, await ACK.

    Items go on the wire as the vehicle's `firmware` accepts them. ArduPilot never repeats a lost
    final ACK, so when it does not come the upload reads the mission back and succeeds if the
    vehicle holds the items, as its firmware keeps them. A refusal names the item that was being
    sent, what the result means, and the vehicle's own words: its last warning STATUSTEXT during the
    transfer or in the `item_timeout` after the refusing ACK (ArduPilot sends it just after).
    """

    name = "upload"
    FINAL_RESENDS = 1  # re-sends of the last item (vehicles that repeat their ACK) before reading back

    def __init__(
        self,
        items: Sequence[MissionItem],
        *,
        target: Target,
        timeouts: ProtocolTimeouts = DEFAULT_TIMEOUTS,
        mission_type: int = mavlink.MAV_MISSION_TYPE_MISSION,
        partial: bool = False,
        firmware: Firmware = GENERIC,
    ) -> None:
        self.first = items[0].seq if (partial and items) else 0
        check_numbering(items, self.first)
        if partial and not items:
            raise ValueError("a partial write needs at least one item")
        self.target, self.timeouts, self.mission_type, self.partial = (
            target,
            timeouts,
            mission_type,
            partial,
        )
        self.firmware = firmware
        self.items = tuple(firmware.on_wire(it) for it in items)
        # Packed once: answering a request is then a dict lookup and a header, whatever the mission size.
        self._wire = {it.seq: pack_item(it, target.system, target.component, mission_type) for it in self.items}
        self._by_seq = {it.seq: it for it in self.items}
        self.said: str | None = None  # the vehicle's last warning (STATUSTEXT) during the transfer
        self._refused: tuple[int, float] | None = None  # (result, until when its words are awaited)
        self.count = len(items)
        self.last = self.first + self.count - 1
        self.end = Ending(self.name)
        self._confirm: Download | None = None
        self._after_error: int | None = None  # an error ACK after every item went out: settled by a read-back
        self._asked: set[int] = set()
        self._last_sent: int | None = None
        self._retry = Retrier(retries=timeouts.retries)
        self._started = 0.0

    def _opening(self):
        t = self.target
        if self.partial:
            return mavlink.MAVLink_mission_write_partial_list_message(
                t.system, t.component, self.first, self.last, self.mission_type
            )
        return mavlink.MAVLink_mission_count_message(t.system, t.component, self.count, self.mission_type)

    def start(self, now: float) -> Step:
        self._started = now
        self._retry.arm(now, self.timeouts.ack_timeout)
        return Step(send=(self._opening(),))

    def _finish(self, now: float, *, confirmed: bool = False) -> Step:
        stats = TransferStats(
            items=self.count,
            resent=self._retry.total_used,
            seconds=now - self._started,
            confirmed_by_download=confirmed,
        )
        return self.end.done(stats)

    def holds_items(self, got: Sequence[MissionItem]) -> bool:
        """Whether a read-back mission holds this upload's items, as the firmware keeps them."""
        if (len(got) != self.count) if not self.partial else (len(got) <= self.last):
            return False
        return holds(self.firmware, self.items, got)

    def _read_back(self, now: float) -> Step:
        """Settle the upload by what the vehicle holds: a lost final ACK, or an error ACK after the last item."""
        self._confirm = Download(
            target=self.target,
            timeouts=self.timeouts,
            mission_type=self.mission_type,
            expected=None if self.partial else self.count,
        )
        return self._confirmed(self._confirm.start(now), now)

    def _confirmed(self, step: Step, now: float) -> Step:
        """Relay the read-back's messages; turn its outcome into ours."""
        out = Step(send=step.send)
        for ev in step.events:
            if isinstance(ev, Done):
                self._confirm = None
                if self.holds_items(ev.value):
                    return out + self._finish(now, confirmed=True)
                if self._after_error is not None:
                    return out + self._rejected(self._after_error)  # a real refusal: the list is not on board
                return out + self.end.timed_out(
                    f"vehicle {self.target.system}: no MISSION_ACK after the "
                    "last item, and the mission read back is not the one sent"
                )
            if isinstance(ev, Failed):
                self._confirm = None
                if self._after_error is not None:
                    return out + self._rejected(self._after_error)
                return out + self.end.timed_out(
                    f"vehicle {self.target.system}: no MISSION_ACK after the "
                    f"last item, and reading the mission back failed: {ev.message}"
                )
        return out

    def receive(self, msg, now: float) -> Step:
        if self.end.finished:
            return NOTHING
        said = _text(msg)
        words = self.firmware.mission_reasons
        if said is not None and (not words or said.startswith(words)):
            self.said = said
            return self._rejected(self._refused[0]) if self._refused is not None else NOTHING
        if self._refused is not None or mission_type_of(msg) != self.mission_type:
            return NOTHING
        kind = msg.get_type()
        if self._confirm is not None:
            if kind in _REQUESTS and msg.seq in self._wire:
                # Still receiving after all, or a copy of a request answered before: send the item and read
                # on (a vehicle still receiving refuses the read, DENIED below; one done answers it).
                return Step(send=(self._wire[msg.seq],))
            if kind == "MISSION_ACK" and msg.type == ACCEPTED:
                return self._finish(now)
            elif kind == "MISSION_ACK" and msg.type not in (ACCEPTED, mavlink.MAV_MISSION_DENIED):
                return NOTHING  # the answer to a copy of the last item after the list was stored: not the read's
            elif kind == "MISSION_ACK" and msg.type == mavlink.MAV_MISSION_DENIED:
                # ArduPilot refuses reading while it is still receiving: it never got the last item.
                self._confirm = None
                if not self._retry.spend():
                    return self.end.timed_out(f"vehicle {self.target.system}: the last item never got through")
                self._retry.arm(now, self.timeouts.ack_timeout, progress=False)
                return Step(send=(self._wire[self.last],))
            else:
                return self._confirmed(self._confirm.receive(msg, now), now)
        if kind in _REQUESTS:
            item = self._wire.get(msg.seq)
            if item is None:
                return NOTHING  # a stale request from an earlier transfer
            self._last_sent = msg.seq
            # After the last item the vehicle stores the mission before acking: allow it the ack time.
            wait = self.timeouts.ack_timeout if msg.seq == self.last else self.timeouts.item_timeout
            self._retry.arm(now, wait)
            events: tuple[Progress, ...] = ()
            if msg.seq not in self._asked:
                self._asked.add(msg.seq)
                events = (Progress(op=self.name, done=len(self._asked), total=self.count),)
            return Step(send=(item,), events=events)
        if kind == "MISSION_ACK":
            if msg.type == ACCEPTED:
                # An ACCEPTED before the last item went out is a leftover of an earlier exchange.
                if self.count == 0 or self.last in self._asked:
                    return self._finish(now)
                return NOTHING
            if msg.type == mavlink.MAV_MISSION_INVALID_SEQUENCE:
                # ArduPilot's answer to a duplicate or out-of-order item: it keeps receiving.
                return NOTHING
            if msg.type == mavlink.MAV_MISSION_ERROR and self.last in self._asked and self._after_error is None:
                # Every item went out: the vehicle may have stored the list, lost its ACCEPTED and refused a
                # copy of the last item with the generic error (ArduRover: no upload runs). The list it holds
                # decides (issue 24, 5); a result naming what is wrong with an item is a refusal at once.
                self._after_error = msg.type
                return self._read_back(now)
            # ArduPilot queues its reason ("Only 650 items are supported") and sends it just after
            # the ACK: wait a moment for it before failing.
            # PX4 sends its "IGN MISSION_ITEM: Invalid item" with its telemetry, later (firmware.reason_wait)
            self._refused = (msg.type, now + max(self.timeouts.item_timeout, self.firmware.reason_wait))
            return NOTHING
        return NOTHING

    def _rejected(self, result: int) -> Step:
        name = enum_name("MAV_MISSION_RESULT", result)
        where = ""
        item = self._by_seq.get(self._last_sent) if self._last_sent is not None else None
        if item is not None and result not in (
            mavlink.MAV_MISSION_NO_SPACE,
            mavlink.MAV_MISSION_DENIED,
        ):
            serves = f", serves {item.ref}" if item.ref else ""
            where = f" at item {item.seq} ({item.command_name.removeprefix('MAV_CMD_')}{serves})"
        else:
            item = None
        gloss = _gloss(result, item)
        gloss = f" ({gloss})" if gloss else ""
        why = f': "{self.said}"' if self.said else ""
        return self.end.refused(
            f"vehicle {self.target.system} rejected the mission{where}: {name}{gloss}{why}",
            result=name,
            reason=self.said,
        )

    def tick(self, now: float) -> Step:
        if self._refused is not None and not self.end.finished:
            return self._rejected(self._refused[0]) if now >= self._refused[1] else NOTHING
        if self._confirm is not None and not self.end.finished:
            return self._confirmed(self._confirm.tick(now), now)
        if self.end.finished or not self._retry.expired(now):
            return NOTHING
        final = self._last_sent == self.last
        if final and self._retry.used >= self.FINAL_RESENDS:
            return self._read_back(now)
        mid = self._last_sent is not None and not final
        if not self._retry.spend(self.timeouts.item_retries if mid else None):
            if self._last_sent is None:
                what = "no MISSION_REQUEST after MISSION_COUNT"
            else:
                what = f"stopped requesting items after item {self._last_sent} of {self.count}"
            return self.end.timed_out(f"vehicle {self.target.system}: {what} ({self._retry.used} retries)")
        if self._last_sent is None:
            self._retry.arm(now, self.timeouts.ack_timeout, progress=False)
            return Step(send=(self._opening(),))
        # Re-sending the last item makes the vehicle repeat its request (or its ACK, if that was lost).
        wait = self.timeouts.ack_timeout if self._last_sent == self.last else self.timeouts.item_timeout
        self._retry.arm(now, wait, progress=False)
        return Step(send=(self._wire[self._last_sent],))
