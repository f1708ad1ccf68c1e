"""Vehicle side of the MAVLink mission protocol, as ArduPilot 4.x behaves, with no I/O.

`MissionServer.handle(msg, now)` takes one decoded pymavlink message and the wall-clock
time; `tick(now)` drives retries and timeouts. Both return a `Step`: the messages to send
and the events (a list committed, cleared, partially rewritten) the vehicle must apply.

Timers are wall-clock on purpose: the GCS's own protocol timeouts are wall-clock, so they
do not shrink with `--speedup`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

from pymavlink.dialects.v20 import ardupilotmega as mavlink

RETRY_S = 1.0  # ArduPilot re-requests a missing item after 1 s...
TIMEOUT_S = 8.0  # ...and gives the upload up after 8 s without a word from the GCS.
RECENT_ACK_S = 3.0  # how long a finished upload's final ACK is repeated on a resent last item

MISSION = mavlink.MAV_MISSION_TYPE_MISSION
FENCE = mavlink.MAV_MISSION_TYPE_FENCE
RALLY = mavlink.MAV_MISSION_TYPE_RALLY
ALL = mavlink.MAV_MISSION_TYPE_ALL
LIST_TYPES = (MISSION, FENCE, RALLY)
MAX_ITEMS = 700  # ArduPilot's storage limit on a typical board


@dataclass(frozen=True, kw_only=True)
class Item:
    """One stored mission item, exactly as MISSION_ITEM_INT carries it (x, y in degE7)."""

    seq: int
    frame: int
    command: int
    current: int = 0
    autocontinue: int = 1
    param1: float = 0.0
    param2: float = 0.0
    param3: float = 0.0
    param4: float = 0.0
    x: int = 0
    y: int = 0
    z: float = 0.0
    mission_type: int = MISSION

    @classmethod
    def from_message(cls, msg: mavlink.MAVLink_message) -> Item:
        """Build from MISSION_ITEM_INT, or from legacy MISSION_ITEM (float degrees)."""
        x, y = msg.x, msg.y
        if msg.get_type() == "MISSION_ITEM":
            x, y = _deg_to_e7(x), _deg_to_e7(y)
        return cls(
            seq=msg.seq, frame=msg.frame, command=msg.command, current=msg.current,
            autocontinue=msg.autocontinue, param1=msg.param1, param2=msg.param2,
            param3=msg.param3, param4=msg.param4, x=int(x), y=int(y), z=msg.z,
            mission_type=msg.mission_type,
        )

    def to_message(
        self, target_system: int, target_component: int, *, legacy: bool = False
    ) -> mavlink.MAVLink_message:
        """MISSION_ITEM_INT (or MISSION_ITEM when answering a legacy MISSION_REQUEST)."""
        if legacy:
            return mavlink.MAVLink_mission_item_message(
                target_system, target_component, self.seq, self.frame, self.command,
                self.current, self.autocontinue, self.param1, self.param2, self.param3,
                self.param4, self.x / 1e7, self.y / 1e7, self.z, self.mission_type,
            )
        return mavlink.MAVLink_mission_item_int_message(
            target_system, target_component, self.seq, self.frame, self.command,
            self.current, self.autocontinue, self.param1, self.param2, self.param3,
            self.param4, self.x, self.y, self.z, self.mission_type,
        )


def _deg_to_e7(v: float) -> int:
    """Float degrees to degE7; NaN reads as 0 (unset), huge values stay out of range."""
    if not math.isfinite(v):
        return 0
    return max(-(2**31), min(2**31 - 1, round(v * 1e7)))


@dataclass(frozen=True, kw_only=True)
class ListChanged:
    """A list was replaced (upload), cleared, or rewritten from `start` to `end`."""

    mission_type: int
    how: str  # "uploaded" | "cleared" | "partial"
    start: int = 0
    end: int = 0


@dataclass(kw_only=True)
class Step:
    """What one call produced: messages to send and list changes to apply."""

    send: list[mavlink.MAVLink_message] = field(default_factory=list)
    events: list[ListChanged] = field(default_factory=list)


@dataclass(kw_only=True)
class _Upload:
    peer: tuple[int, int]
    mission_type: int
    first: int
    count: int  # one past the last seq expected
    items: list[Item]
    partial: bool
    expected: int
    last_request: float = 0.0
    last_heard: float = 0.0


class MissionServer:
    """Stores the mission, fence and rally lists of one vehicle and serves the protocol."""

    def __init__(self, *, sysid: int, compid: int = 1, legacy_requests: bool = False) -> None:
        self.sysid = sysid
        self.compid = compid
        self.legacy_requests = legacy_requests
        # Home is seq 0 of the mission list; the vehicle keeps it up to date.
        self.home = Item(seq=0, frame=mavlink.MAV_FRAME_GLOBAL, command=mavlink.MAV_CMD_NAV_WAYPOINT)
        # The vehicle's current nav index: ArduPilot marks that item current=1 on download.
        self.current = 0
        # Set by the vehicle while armed and running a mission: ArduPilot refuses to clear then.
        self.running = False
        self._lists: dict[int, list[Item]] = {t: [] for t in LIST_TYPES}
        self._upload: _Upload | None = None
        self._recent: tuple[tuple[int, int], int, int, float] | None = None  # peer, type, last seq, when
        self.stats = {"requests_sent": 0, "retries": 0, "dropped_out_of_order": 0, "cancelled": 0}

    # -- read access for the vehicle ------------------------------------------------

    def items(self, mission_type: int = MISSION) -> tuple[Item, ...]:
        """The list as a download returns it; the mission list always starts with home."""
        stored = self._lists[mission_type]
        if mission_type != MISSION:
            return tuple(stored)
        items = (replace(self.home, seq=0), *stored[1:])
        return tuple(replace(it, current=int(it.seq == self.current)) for it in items)

    def count(self, mission_type: int = MISSION) -> int:
        """Number of items (what MISSION_COUNT reports): at least 1, home, for the mission."""
        n = len(self._lists[mission_type])
        return max(n, 1) if mission_type == MISSION else n

    @property
    def busy(self) -> bool:
        """True while an upload is in progress."""
        return self._upload is not None

    def clear_all(self) -> None:
        """Forget every list (a reboot without storage) and any transfer in progress."""
        self._lists = {t: [] for t in LIST_TYPES}
        self._upload = None
        self._recent = None

    # -- protocol ---------------------------------------------------------------------

    def handle(self, msg: mavlink.MAVLink_message, now: float) -> Step:
        """Feed one decoded message addressed to this vehicle."""
        out = Step()
        kind = msg.get_type()
        peer = (msg.get_srcSystem(), msg.get_srcComponent())
        if kind in ("MISSION_REQUEST_LIST", "MISSION_COUNT", "MISSION_ITEM_INT", "MISSION_ITEM",
                    "MISSION_REQUEST_INT", "MISSION_REQUEST", "MISSION_ACK",
                    "MISSION_CLEAR_ALL", "MISSION_WRITE_PARTIAL_LIST"):
            mtype = getattr(msg, "mission_type", MISSION)
            if mtype not in LIST_TYPES and not (kind == "MISSION_CLEAR_ALL" and mtype == ALL):
                out.send.append(self._ack(peer, mavlink.MAV_MISSION_UNSUPPORTED, mtype))
                return out
            getattr(self, "_on_" + kind.lower())(msg, peer, mtype, now, out)
        return out

    def tick(self, now: float) -> Step:
        """Re-request a late item after RETRY_S; cancel after TIMEOUT_S of silence."""
        out = Step()
        up = self._upload
        if up is None:
            return out
        if now - up.last_heard >= TIMEOUT_S:
            self._upload = None
            self.stats["cancelled"] += 1
            out.send.append(self._ack(up.peer, mavlink.MAV_MISSION_OPERATION_CANCELLED, up.mission_type))
        elif now - up.last_request >= RETRY_S:
            self.stats["retries"] += 1
            out.send.append(self._request(up, now))
        return out

    # -- handlers (one per message type) -------------------------------------------------

    def _on_mission_request_list(self, msg, peer, mtype, now, out: Step) -> None:
        out.send.append(mavlink.MAVLink_mission_count_message(peer[0], peer[1], self.count(mtype), mtype))

    def _serve(self, msg, peer, mtype, out: Step, *, legacy: bool) -> None:
        items = self.items(mtype)
        if not 0 <= msg.seq < len(items):
            out.send.append(self._ack(peer, mavlink.MAV_MISSION_INVALID_SEQUENCE, mtype))
            return
        out.send.append(items[msg.seq].to_message(peer[0], peer[1], legacy=legacy))

    def _on_mission_request_int(self, msg, peer, mtype, now, out: Step) -> None:
        self._serve(msg, peer, mtype, out, legacy=False)

    def _on_mission_request(self, msg, peer, mtype, now, out: Step) -> None:
        self._serve(msg, peer, mtype, out, legacy=True)

    def _on_mission_ack(self, msg, peer, mtype, now, out: Step) -> None:
        # The GCS closing a download: nothing to do, downloads hold no state here.
        return

    def _on_mission_clear_all(self, msg, peer, mtype, now, out: Step) -> None:
        busy = self._upload is not None and self._upload.peer != peer
        if busy or (self.running and mtype in (MISSION, ALL)):
            out.send.append(self._ack(peer, mavlink.MAV_MISSION_DENIED, mtype))
            return
        self._upload = None
        for t in LIST_TYPES if mtype == ALL else (mtype,):
            self._lists[t] = []
            out.events.append(ListChanged(mission_type=t, how="cleared"))
        out.send.append(self._ack(peer, mavlink.MAV_MISSION_ACCEPTED, mtype))

    def _on_mission_count(self, msg, peer, mtype, now, out: Step) -> None:
        if self._upload is not None and self._upload.peer != peer:
            out.send.append(self._ack(peer, mavlink.MAV_MISSION_DENIED, mtype))
            return
        if msg.count > MAX_ITEMS:
            self._upload = None
            out.send.append(self._ack(peer, mavlink.MAV_MISSION_NO_SPACE, mtype))
            return
        if msg.count == 0:
            self._upload = None
            self._lists[mtype] = []
            out.events.append(ListChanged(mission_type=mtype, how="cleared"))
            out.send.append(self._ack(peer, mavlink.MAV_MISSION_ACCEPTED, mtype))
            return
        # A repeated MISSION_COUNT from the same GCS restarts its upload, as on ArduPilot.
        self._upload = _Upload(peer=peer, mission_type=mtype, first=0, count=msg.count,
                               items=[], partial=False, expected=0, last_heard=now)
        out.send.append(self._request(self._upload, now))

    def _on_mission_write_partial_list(self, msg, peer, mtype, now, out: Step) -> None:
        if self._upload is not None and self._upload.peer != peer:
            out.send.append(self._ack(peer, mavlink.MAV_MISSION_DENIED, mtype))
            return
        n = self.count(mtype)
        start, end = msg.start_index, msg.end_index
        if end == -1:
            end = n - 1
        if not (0 <= start <= end < n):
            out.send.append(self._ack(peer, mavlink.MAV_MISSION_ERROR, mtype))
            return
        self._upload = _Upload(peer=peer, mission_type=mtype, first=start, count=end + 1,
                               items=[], partial=True, expected=start, last_heard=now)
        out.send.append(self._request(self._upload, now))

    def _on_mission_item_int(self, msg, peer, mtype, now, out: Step) -> None:
        up = self._upload
        if up is None or up.peer != peer or up.mission_type != mtype:
            recent = self._recent
            if (recent is not None and recent[0] == peer and recent[1] == mtype
                    and recent[2] == msg.seq and now - recent[3] < RECENT_ACK_S):
                # The GCS missed our final ACK and resent its last item: ACK again.
                out.send.append(self._ack(peer, mavlink.MAV_MISSION_ACCEPTED, mtype))
            return
        up.last_heard = now
        if msg.seq != up.expected:
            # Out of order or duplicate: drop it and ask again for the one we need.
            self.stats["dropped_out_of_order"] += 1
            out.send.append(self._request(up, now))
            return
        item = Item.from_message(msg)
        problem = _check_item(item)
        if problem is not None:
            # ArduPilot rejects the whole upload on the first bad item, naming the field.
            self._upload = None
            out.send.append(self._ack(peer, problem, mtype))
            return
        up.items.append(replace(item, current=0))
        up.expected += 1
        if up.expected < up.count:
            out.send.append(self._request(up, now))
            return
        self._commit(up, out, now)

    # legacy MISSION_ITEM carries float degrees; Item.from_message converts
    _on_mission_item = _on_mission_item_int

    def _commit(self, up: _Upload, out: Step, now: float) -> None:
        self._upload = None
        self._recent = (up.peer, up.mission_type, up.count - 1, now)
        if up.partial:
            stored = self._lists[up.mission_type]
            if not stored and up.mission_type == MISSION:
                stored.append(self.home)  # rewriting seq 0 of a vehicle that holds home only
            for it in up.items:
                stored[it.seq] = it
            out.events.append(ListChanged(mission_type=up.mission_type, how="partial",
                                          start=up.first, end=up.count - 1))
        else:
            self._lists[up.mission_type] = list(up.items)
            out.events.append(ListChanged(mission_type=up.mission_type, how="uploaded",
                                          start=0, end=up.count - 1))
        out.send.append(self._ack(up.peer, mavlink.MAV_MISSION_ACCEPTED, up.mission_type))

    # -- message builders ---------------------------------------------------------------

    def _request(self, up: _Upload, now: float) -> mavlink.MAVLink_message:
        up.last_request = now
        self.stats["requests_sent"] += 1
        cls = (mavlink.MAVLink_mission_request_message if self.legacy_requests
               else mavlink.MAVLink_mission_request_int_message)
        return cls(up.peer[0], up.peer[1], up.expected, up.mission_type)

    def _ack(self, peer: tuple[int, int], result: int, mtype: int) -> mavlink.MAVLink_message:
        return mavlink.MAVLink_mission_ack_message(peer[0], peer[1], result, mtype)


def _check_item(item: Item) -> int | None:
    """The MAV_MISSION_RESULT for an item the vehicle cannot store, or None."""
    if item.frame not in _FRAMES_OK:
        return mavlink.MAV_MISSION_UNSUPPORTED_FRAME
    if item.frame in _GLOBAL_FRAMES:
        if not -900_000_000 <= item.x <= 900_000_000:
            return mavlink.MAV_MISSION_INVALID_PARAM5_X
        if not -1_800_000_000 <= item.y <= 1_800_000_000:
            return mavlink.MAV_MISSION_INVALID_PARAM6_Y
    if not math.isfinite(item.z) or abs(item.z) > 100_000:
        return mavlink.MAV_MISSION_INVALID_PARAM7
    return None


_GLOBAL_FRAMES = frozenset({
    mavlink.MAV_FRAME_GLOBAL, mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT,
    mavlink.MAV_FRAME_GLOBAL_INT, mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
    mavlink.MAV_FRAME_GLOBAL_TERRAIN_ALT, mavlink.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT,
})
_FRAMES_OK = frozenset({
    mavlink.MAV_FRAME_GLOBAL, mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT,
    mavlink.MAV_FRAME_GLOBAL_INT, mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
    mavlink.MAV_FRAME_GLOBAL_TERRAIN_ALT, mavlink.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT,
    mavlink.MAV_FRAME_MISSION, mavlink.MAV_FRAME_LOCAL_NED,
})
