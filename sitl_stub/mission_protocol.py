"""Vehicle side of the MAVLink mission protocol, as ArduPilot 4.7 behaves, with no I/O.

`MissionServer.handle(msg, now)` takes one decoded pymavlink message and the wall-clock
time; `tick(now)` drives retries and timeouts. Both return a `Step`: the messages to send,
the STATUSTEXTs to say and the list changes the vehicle must apply.

As on ArduPilot, items are kept as `storage` packs them (a download returns that, not what was
sent) and written one by one as they arrive: MISSION_COUNT first truncates the list to the new
count, so an upload refused half-way leaves the new items before the refused one over the rest
of the old mission. Fences are validated and kept only once complete (AC_PolyFence_loader).

Timers are wall-clock on purpose: the GCS's own protocol timeouts are wall-clock, so they
do not shrink with `--speedup`.
"""

from __future__ import annotations

from dataclasses import replace

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from sitl_stub import storage
from sitl_stub.item import Item, from_legacy
from sitl_stub.mission_types import ListChanged, MissionRules, Step, Upload

__all__ = ["ALL", "FENCE", "MISSION", "RALLY", "Item", "ListChanged", "MissionRules", "MissionServer", "Step"]

RETRY_S = 1.0  # ArduPilot re-requests a missing item after 1 s...
TIMEOUT_S = 8.0  # ...and gives the upload up after 8 s without a word from the GCS.
RECENT_ACK_S = 3.0  # how long a finished upload's final ACK is repeated on a resent last item

MISSION = mavlink.MAV_MISSION_TYPE_MISSION
FENCE = mavlink.MAV_MISSION_TYPE_FENCE
RALLY = mavlink.MAV_MISSION_TYPE_RALLY
ALL = mavlink.MAV_MISSION_TYPE_ALL
LIST_TYPES = (MISSION, FENCE, RALLY)
MAX_ITEMS = storage.MAX_ITEMS  # 650 / 70 / 46 on 4.7 SITL, each refusal naming its size


_INFO, _WARNING = mavlink.MAV_SEVERITY_INFO, mavlink.MAV_SEVERITY_WARNING


class MissionServer:
    """Stores the mission, fence and rally lists of one vehicle and serves the protocol.

    Over 25 methods for a reason: one handler per MAVLink mission message (`_on_<message>`, dispatched by
    name, as h11 keeps one per event), beside the read access the vehicle needs; splitting them would
    spread one state machine over several classes.
    """

    def __init__(
        self,
        *,
        sysid: int,
        compid: int = 1,
        legacy_requests: bool = False,
        home: Item | None = None,
        rules: MissionRules | None = None,
    ) -> None:
        self.sysid = sysid
        self.rules = rules or MissionRules()
        self.compid = compid
        self.legacy_requests = legacy_requests
        # Home is seq 0 of the mission: all zeros until the vehicle has a position (None).
        self.home = home
        # AP_Mission's current nav index (None: no command loaded), see `items`.
        self.nav_index: int | None = None
        # Set by the vehicle while AP_Mission runs (in AUTO): ArduPilot refuses to clear then.
        self.running = False
        # Set by the vehicle while it boots: its mission store is not up yet.
        self.booting = False
        self._lists: dict[int, list[Item]] = {t: [] for t in LIST_TYPES}
        self._fence_hidden = False
        if home is not None:
            self._lists[MISSION].append(home)
        self.version = 0  # bumped on every write, so the vehicle sees items as they arrive
        self._upload: Upload | None = None
        self._recent: tuple[tuple[int, int], int, int, float] | None = None  # peer, type, last seq, when
        self.stats = {"requests_sent": 0, "retries": 0, "dropped_out_of_order": 0, "cancelled": 0}

    # -- read access for the vehicle ------------------------------------------------

    def home_set(self, home: Item) -> None:
        """The vehicle has a home: it is item 0, and an empty mission now counts it (count 1)."""
        self.home = home
        stored = self._lists[MISSION]
        if not stored:
            stored.append(home)
            self.version += 1

    def _home_item(self) -> Item:
        if self.home is None:
            return Item(seq=0, frame=mavlink.MAV_FRAME_GLOBAL, command=mavlink.MAV_CMD_NAV_WAYPOINT)
        return replace(self.home, seq=0, frame=mavlink.MAV_FRAME_GLOBAL, current=0, autocontinue=1)

    def items(self, mission_type: int = MISSION) -> tuple[Item, ...]:
        """The list as a download returns it; a mission starts with home (when it has items)."""
        stored = self._lists[mission_type]
        if mission_type == FENCE and self._fence_hidden:
            return ()
        if mission_type != MISSION:
            return tuple(stored)
        if not stored:
            return ()
        off = self.rules.seq_offset
        if off:
            return tuple(self._wire_item(i) for i in range(off, len(stored)))
        # ArduPilot marks an item current when its *command id* equals the current nav index
        # (MissionItemProtocol_Waypoints::get_item compares cmd.id with the index), so in
        # practice downloads read current=0; reproduced as it is.
        nav = self.nav_index
        return tuple(
            replace(it, current=int(nav is not None and it.command == nav)) for it in (self._home_item(), *stored[1:])
        )

    def stored(self, mission_type: int = MISSION) -> tuple[Item, ...]:
        """The list as kept inside: a mission with home at 0 whatever goes on the wire."""
        if mission_type != MISSION:
            return self.items(mission_type)
        stored = self._lists[MISSION]
        return (self._home_item(), *stored[1:]) if stored else ()

    def _wire_item(self, i: int) -> Item:
        """Stored item `i` as a download reads it, with `seq_offset` (PX4: `current` marks the current item)."""
        nav = self.nav_index if self.nav_index is not None else self.rules.seq_offset
        return replace(self._lists[MISSION][i], seq=i - self.rules.seq_offset, current=int(i == nav))

    def wire_count(self, mission_type: int = MISSION) -> int:
        """What MISSION_COUNT reports (the mission without home where home is not sent)."""
        n = self.count(mission_type)
        return max(0, n - self.rules.seq_offset) if mission_type == MISSION else n

    def item(self, seq: int) -> Item | None:
        """One stored mission item (seq 0: home), or None past the end."""
        stored = self._lists[MISSION]
        if not 0 <= seq < len(stored):
            return None
        return self._home_item() if seq == 0 else stored[seq]

    def count(self, mission_type: int = MISSION) -> int:
        """Number of items (what MISSION_COUNT reports): 0 until home is set or after a clear."""
        if mission_type == FENCE and self._fence_hidden:
            return 0
        return len(self._lists[mission_type])

    @property
    def busy(self) -> bool:
        """True while an upload is in progress."""
        return self._upload is not None

    def clear_all(self) -> None:
        """Forget every list (a reboot without storage) and any transfer in progress."""
        self._lists = {t: [] for t in LIST_TYPES}
        self._fence_hidden = False
        self.home = None
        self.nav_index = None
        self._upload = None
        self._recent = None
        self.version += 1

    # -- protocol ---------------------------------------------------------------------

    def handle(self, msg: mavlink.MAVLink_message, now: float) -> Step:
        """Feed one decoded message addressed to this vehicle."""
        out = Step()
        kind = msg.get_type()
        peer = (msg.get_srcSystem(), msg.get_srcComponent())
        if kind in (
            "MISSION_REQUEST_LIST",
            "MISSION_COUNT",
            "MISSION_ITEM_INT",
            "MISSION_ITEM",
            "MISSION_REQUEST_INT",
            "MISSION_REQUEST",
            "MISSION_ACK",
            "MISSION_CLEAR_ALL",
            "MISSION_WRITE_PARTIAL_LIST",
        ):
            mtype = getattr(msg, "mission_type", MISSION)
            if mtype not in LIST_TYPES and not (kind == "MISSION_CLEAR_ALL" and mtype == ALL):
                out.send.append(ack(peer, mavlink.MAV_MISSION_UNSUPPORTED, mtype))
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
            self._end_upload(up, out)
            self.stats["cancelled"] += 1
            out.send.append(ack(up.peer, mavlink.MAV_MISSION_OPERATION_CANCELLED, up.mission_type))
            if up.mission_type == MISSION:
                out.texts.append((_WARNING, "Mission upload timeout"))
        elif now - up.last_request >= RETRY_S:
            self.stats["retries"] += 1
            out.send.append(self._request(up, now))
        return out

    # -- handlers (one per message type) -------------------------------------------------

    def _on_mission_request_list(self, msg, peer, mtype, now, out: Step) -> None:
        if self._upload is not None:
            out.send.append(ack(peer, mavlink.MAV_MISSION_DENIED, mtype))
            return
        out.send.append(mavlink.MAVLink_mission_count_message(peer[0], peer[1], self.wire_count(mtype), mtype))

    def _serve(self, msg, peer, mtype, out: Step, *, legacy: bool) -> None:
        if self._upload is not None:  # no downloads while an upload runs
            out.send.append(ack(peer, mavlink.MAV_MISSION_DENIED, mtype))
            return
        n = self.count(mtype)
        off = self.rules.seq_offset if mtype == MISSION else 0
        if off:
            if not 0 <= msg.seq < n - off:
                out.send.append(mavlink.MAVLink_mission_count_message(peer[0], peer[1], max(0, n - off), mtype))
                out.send.append(ack(peer, mavlink.MAV_MISSION_INVALID_SEQUENCE, mtype))
                return
            out.send.append(self._wire_item(msg.seq + off).to_message(peer[0], peer[1], legacy=legacy))
            return
        if mtype == MISSION and msg.seq == 0:
            home = replace(self._home_item(), current=int(self.nav_index == mavlink.MAV_CMD_NAV_WAYPOINT))
            out.send.append(home.to_message(peer[0], peer[1], legacy=legacy))
            return  # home can always be read, even with no mission
        if not 0 <= msg.seq < n:
            # ArduPilot tells the GCS the real size first, then refuses
            out.send.append(mavlink.MAVLink_mission_count_message(peer[0], peer[1], n, mtype))
            out.send.append(ack(peer, mavlink.MAV_MISSION_INVALID_SEQUENCE, mtype))
            return
        it = self._lists[mtype][msg.seq]  # one item, not the whole list per request
        if mtype == MISSION:
            it = replace(it, current=int(self.nav_index is not None and it.command == self.nav_index))
        out.send.append(it.to_message(peer[0], peer[1], legacy=legacy))

    def _on_mission_request_int(self, msg, peer, mtype, now, out: Step) -> None:
        self._serve(msg, peer, mtype, out, legacy=False)

    def _on_mission_request(self, msg, peer, mtype, now, out: Step) -> None:
        self._serve(msg, peer, mtype, out, legacy=True)

    def _on_mission_ack(self, msg, peer, mtype, now, out: Step) -> None:
        # The GCS closing a download: nothing to do, downloads hold no state here.
        return

    def _on_mission_clear_all(self, msg, peer, mtype, now, out: Step) -> None:
        # ArduPilot answers ERROR (not DENIED) while any upload runs or while the mission runs
        running = self.running and not self.rules.clear_while_running
        if self._upload is not None or (running and mtype in (MISSION, ALL)):
            out.send.append(ack(peer, mavlink.MAV_MISSION_ERROR, mtype))
            return
        for t in LIST_TYPES if mtype == ALL else (mtype,):
            self._lists[t] = []
            if t == FENCE:
                self._fence_hidden = False
            out.events.append(ListChanged(mission_type=t, how="cleared"))
        self.version += 1
        out.send.append(ack(peer, mavlink.MAV_MISSION_ACCEPTED, mtype))

    def _on_mission_count(self, msg, peer, mtype, now, out: Step) -> None:
        if self._upload is not None and self._upload.peer != peer:
            out.send.append(ack(peer, mavlink.MAV_MISSION_DENIED, mtype))
            return
        limit = 0 if self.booting else MAX_ITEMS[mtype]
        if msg.count > limit:
            if self._upload is not None:
                self._end_upload(self._upload, out)
            out.send.append(ack(peer, mavlink.MAV_MISSION_NO_SPACE, mtype))
            # "0" while booting: the store is not up yet (the GCS retries on exactly this)
            out.texts.append((_WARNING, f"Only {limit} items are supported"))
            return
        # A repeated MISSION_COUNT from the same GCS restarts its upload, as on ArduPilot.
        self._upload = None
        staged = mtype == FENCE or (mtype == MISSION and self.rules.staged)
        if not staged:
            self._truncate(mtype, msg.count, out)
        if msg.count == 0:
            if staged:
                self._lists[mtype] = []
                self._fence_hidden = False
                self.version += 1
            out.events.append(ListChanged(mission_type=mtype, how="cleared"))
            out.send.append(ack(peer, mavlink.MAV_MISSION_ACCEPTED, mtype))
            complete_texts(self.rules, mtype, out)
            return
        off = self.rules.seq_offset if mtype == MISSION else 0
        self._upload = Upload(
            peer=peer, mission_type=mtype, first=off, count=msg.count + off, partial=False, expected=off, last_heard=now
        )
        if mtype == MISSION and staged:
            self._upload.staged = [self._home_item()]  # written after the home that is never sent
        out.send.append(self._request(self._upload, now))

    def _truncate(self, mtype: int, count: int, out: Step) -> None:
        stored = self._lists[mtype]
        if len(stored) > count:
            del stored[count:]
            self.version += 1

    def _on_mission_write_partial_list(self, msg, peer, mtype, now, out: Step) -> None:
        if not self.rules.partial_writes:
            return  # measured on PX4: no answer at all
        if self._upload is not None and self._upload.peer != peer:
            out.send.append(ack(peer, mavlink.MAV_MISSION_DENIED, mtype))
            return
        n = self.count(mtype)
        start, end = msg.start_index, msg.end_index
        # As ArduPilot checks it: end may be the current count (one item appended); -1 is refused.
        if start < 0 or end < start or start > n or end > n:
            out.send.append(ack(peer, mavlink.MAV_MISSION_ERROR, mtype))
            out.texts.append((_WARNING, "Flight plan update rejected"))
            return
        self._upload = Upload(
            peer=peer, mission_type=mtype, first=start, count=end + 1, partial=True, expected=start, last_heard=now
        )
        if mtype == FENCE:  # rewritten in a copy, kept once complete and valid
            self._upload.staged = list(self._lists[FENCE])
        out.send.append(self._request(self._upload, now))

    def _on_mission_item_int(self, msg, peer, mtype, now, out: Step) -> None:
        up = self._upload
        if up is None or up.peer != peer or up.mission_type != mtype:
            recent = self._recent
            if (
                recent is not None
                and recent[0] == peer
                and recent[1] == mtype
                and recent[2] == msg.seq + offset(self.rules, mtype)
                and now - recent[3] < RECENT_ACK_S
            ):
                # The GCS missed our final ACK and resent its last item: ACK again.
                out.send.append(ack(peer, mavlink.MAV_MISSION_ACCEPTED, mtype))
            return
        up.last_heard = now
        seq = msg.seq + offset(self.rules, mtype)
        if seq != up.expected:
            # Out of order or duplicate: drop it and ask again for the one we need.
            self.stats["dropped_out_of_order"] += 1
            out.send.append(self._request(up, now))
            return
        got = from_legacy(msg) if msg.get_type() == "MISSION_ITEM" else Item.from_message(msg)
        if not isinstance(got, int):
            store = self.rules.store if mtype == MISSION and self.rules.store is not None else storage.STORE[mtype]
            got = store(got)
        if (
            not isinstance(got, int)
            and mtype == MISSION
            and self.rules.jump_checks
            and got.command == mavlink.MAV_CMD_DO_JUMP
        ):
            target = int(got.param1)
            # MissionItemProtocol_Waypoints: a jump to item 0, or past what will be there, is an error
            if target == 0 or (target >= self.count(MISSION) and target > up.count - 1):
                got = mavlink.MAV_MISSION_ERROR
        if isinstance(got, int):
            # ArduPilot ends the upload on the first bad item, naming the field; what it had
            # written so far stays.
            self._end_upload(up, out)
            out.send.append(ack(peer, got, mtype))
            if mtype == MISSION and self.rules.refused_text:
                out.texts.append((_WARNING, self.rules.refused_text))
            return
        self._write(up, replace(got, seq=seq, mission_type=mtype))
        up.expected += 1
        if up.expected < up.count:
            out.send.append(self._request(up, now))
            return
        self._commit(up, out, now)

    # legacy MISSION_ITEM carries float degrees; from_legacy converts it as ArduPilot does
    _on_mission_item = _on_mission_item_int

    def _write(self, up: Upload, it: Item) -> None:
        if staged(self.rules, up.mission_type):
            if it.seq < len(up.staged):
                up.staged[it.seq] = it
            else:
                up.staged.append(it)
            return
        stored = self._lists[up.mission_type]
        if it.seq < len(stored):
            stored[it.seq] = it
        else:
            stored.append(it)
        self.version += 1

    def _end_upload(self, up: Upload, out: Step) -> None:
        """An upload stopped before its end: the list holds what was written (a mix)."""
        self._upload = None
        if not staged(self.rules, up.mission_type) and (up.expected > up.first or not up.partial):
            out.events.append(
                ListChanged(
                    mission_type=up.mission_type, how="refused", start=up.first, end=max(up.first, up.expected - 1)
                )
            )

    def _commit(self, up: Upload, out: Step, now: float) -> None:
        self._upload = None
        self._recent = (up.peer, up.mission_type, up.count - 1, now)
        if up.mission_type == FENCE:
            why = storage.check_fence(up.staged)
            if why is not None:
                out.send.append(ack(up.peer, mavlink.MAV_MISSION_ERROR, FENCE))
                out.texts += [(_WARNING, why), (_WARNING, "Fence validation failed")]
                self._recent = None
                return
            # Measured on 4.7 SITL: a fence without a polygon stored over one with a polygon reads
            # back empty (MISSION_COUNT 0) until the next fence upload; reproduced as it is.
            had = any(it.command in storage.VERTICES for it in self._lists[FENCE])
            has = any(it.command in storage.VERTICES for it in up.staged)
            self._fence_hidden = had and not has and bool(up.staged)
            self._lists[FENCE] = up.staged
            self.version += 1
        elif staged(self.rules, up.mission_type):
            self._lists[up.mission_type] = up.staged
            self.version += 1
        how = "partial" if up.partial else "uploaded"
        out.events.append(ListChanged(mission_type=up.mission_type, how=how, start=up.first, end=up.count - 1))
        out.send.append(ack(up.peer, mavlink.MAV_MISSION_ACCEPTED, up.mission_type))
        complete_texts(self.rules, up.mission_type, out)

    # -- message builders ---------------------------------------------------------------

    def _request(self, up: Upload, now: float) -> mavlink.MAVLink_message:
        up.last_request = now
        self.stats["requests_sent"] += 1
        cls = (
            mavlink.MAVLink_mission_request_message
            if self.legacy_requests
            else mavlink.MAVLink_mission_request_int_message
        )
        return cls(up.peer[0], up.peer[1], up.expected - offset(self.rules, up.mission_type), up.mission_type)


def ack(peer: tuple[int, int], result: int, mtype: int) -> mavlink.MAVLink_message:
    """MISSION_ACK to `peer` (sysid, compid)."""
    return mavlink.MAVLink_mission_ack_message(peer[0], peer[1], result, mtype)


def offset(rules: MissionRules, mtype: int) -> int:
    """Wire seq + offset = internal seq (PX4's mission has no home)."""
    return rules.seq_offset if mtype == MISSION else 0


def staged(rules: MissionRules, mtype: int) -> bool:
    """Whether an upload of `mtype` is written aside and switched to on its last ACK."""
    return mtype == FENCE or (mtype == MISSION and rules.staged)


def complete_texts(rules: MissionRules, mtype: int, out: Step) -> None:
    """What the firmware says when a list is complete."""
    if mtype == MISSION and rules.received_text:
        out.texts.append((_INFO, rules.received_text))
    elif mtype == FENCE:
        out.texts.append((_INFO, "Fence Indexed OK"))
