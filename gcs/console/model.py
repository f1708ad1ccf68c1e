"""What the console shows, as one frozen snapshot, and the backend Protocol it drives (no Textual here).

The backend owns a `ConsoleState` (its `StateStore`) and publishes a new one whenever something changes;
the app only displays snapshots and calls `ConsoleBackend` actions, all on one event loop. Times in `ConsoleState` are
mission seconds (the Schedule's clock); heartbeat ages are computed by whoever builds the rows.
"""

from __future__ import annotations

import itertools
import math
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from typing import Any, Literal, Protocol, runtime_checkable

from gcs.console.jobs import Start
from missions.errors import ElaiaError
from missions.model import Mission
from missions.schedule import Schedule
from vehicles.firmware import BY_NAME, firmware_of
from vehicles.geo import to_local
from vehicles.items import MissionItem
from vehicles.link.registry import StatusText, VehicleState

Severity = Literal["info", "warning", "error"]
ProposalStatus = Literal["pending", "approved", "rejected"]
Health = Literal["ok", "late", "lost", "none"]

HEARTBEAT_LATE = 2.0  # s without a heartbeat before a vehicle is shown as late (1 Hz heartbeats)
HEARTBEAT_LOST = 5.0  # s: issue 6's default heartbeat timeout, after which the link counts as lost
MESSAGES_KEPT = 500  # vehicle messages (STATUSTEXT) the console keeps
REPEAT_S = 10.0  # wall seconds in which a vehicle's same text again is counted rather than shown again
TRACK_POINTS = 400  # live positions kept per vehicle for its track on the map
TRACK_STEP = 2.0  # metres a vehicle moves before its track gets a new point
PHOTOS_KEPT = 5000  # photo positions kept per vehicle for the map


class ConsoleActionError(ElaiaError):
    """A console action that failed or that this backend cannot do."""

    title = "console action"


class ActionUnavailable(ConsoleActionError):
    """The backend does not offer this action (e.g. starting a mission without a live fleet)."""

    title = "not available"


def health_of(age: float | None) -> Health:
    """The heartbeat health for an age in seconds (None: never heard)."""
    if age is None:
        return "none"
    if age < HEARTBEAT_LATE:
        return "ok"
    return "late" if age < HEARTBEAT_LOST else "lost"


@dataclass(frozen=True, kw_only=True)
class VehicleRow:
    """One fleet-table row: a mission vehicle and what its link last said (None where not heard)."""

    name: str
    sysid: int
    kind: str
    link: str
    mode: str | None = None
    armed: bool | None = None
    battery: int | None = None  # percent remaining
    heartbeat_age: float | None = None
    current_item: int | None = None
    total_items: int | None = None
    position: tuple[float, float] | None = None  # metres east, north of the mission origin
    link_up: bool | None = None  # None: no link yet
    altitude: float | None = None  # metres above home
    ground_speed: float | None = None  # m/s
    gps_fix: str | None = None  # "3D", "RTK fixed", "no fix"… (GPS_RAW_INT)
    satellites: int | None = None
    home_distance: float | None = None  # metres from home over the ground
    home: tuple[float, float] | None = None  # metres east, north of the mission origin (HOME_POSITION)
    firmware: str | None = None  # "ArduPilot", "PX4" (HEARTBEAT) or as the mission file states it
    items_from: int = 0  # the first plan item the vehicle is sent (PX4: 1, its mission holds no home)

    @property
    def health(self) -> Health:
        return health_of(self.heartbeat_age)

    @classmethod
    def planned(cls, mission: Mission, name: str) -> VehicleRow:
        """The row of a vehicle the mission lists but no link has seen."""
        v = mission.vehicles[name]
        fw = firmware_of(BY_NAME[v.firmware]) if v.firmware in BY_NAME else None
        return cls(
            name=name,
            sysid=v.sysid,
            kind=v.kind,
            link=v.link,
            firmware=fw.name if fw is not None else None,
            items_from=fw.seq_offset if fw is not None else 0,
        )

    @classmethod
    def from_state(
        cls, mission: Mission, name: str, state: VehicleState, *, link_now: float, link_up: bool = True
    ) -> VehicleRow:
        """The row for a vehicle from the registry's state; `link_now` is the registry's clock."""
        v = mission.vehicles[name]
        o = mission.origin
        p = state.position if state.position is not None and state.position.fixed else None
        pos = to_local(o.lat, o.lon, p.lat, p.lon) if p is not None else None
        home = to_local(o.lat, o.lon, state.home.lat, state.home.lon) if state.home is not None else None
        remaining = state.battery.remaining if state.battery is not None else None
        return cls(
            name=name,
            sysid=state.sysid,
            kind=state.kind,
            link=v.link,
            mode=state.mode,
            armed=state.armed,
            battery=remaining,
            heartbeat_age=state.heartbeat_age(link_now),
            current_item=state.current_seq,
            total_items=state.mission_total,
            position=pos,
            link_up=link_up,
            altitude=p.relative_alt if p is not None else None,
            ground_speed=p.ground_speed if p is not None else None,
            gps_fix=state.gps.fix_name if state.gps is not None else None,
            satellites=state.gps.satellites if state.gps is not None else None,
            home_distance=state.home_distance,
            home=home,
            firmware=state.firmware.name,
            items_from=state.firmware.seq_offset,
        )


@dataclass(frozen=True, kw_only=True)
class EventRow:
    """One line of the event log: an event, a diagnosis, a repair or an operator action."""

    time: float | None  # mission seconds; None before the mission starts
    kind: str  # e.g. plan, upload, event, diagnosis, repair, action
    text: str
    severity: Severity = "info"


_LEVELS: dict[str, Severity] = {
    "EMERGENCY": "error",
    "ALERT": "error",
    "CRITICAL": "error",
    "ERROR": "error",
    "WARNING": "warning",
}
# the vehicle messages that also go to the event log: NOTICE ("Mission Complete") and worse; INFO and DEBUG
# ("Mission: 7 WP", "Reached command #6", a few a second from a busy fleet) stay in the Messages tab
LOGGED = frozenset({"EMERGENCY", "ALERT", "CRITICAL", "ERROR", "WARNING", "NOTICE"})


@dataclass(frozen=True, kw_only=True)
class VehicleMessage:
    """A STATUSTEXT from a vehicle ("PreArm: Need Position Estimate", "Reached command #3", "Mission Complete")."""

    vehicle: str  # the mission's name for it ("sys 7" for a vehicle the mission does not list)
    severity: str  # EMERGENCY, ALERT, CRITICAL, ERROR, WARNING, NOTICE, INFO, DEBUG
    text: str
    time: float | None = None  # mission seconds when it was heard; None before the mission starts
    clock: str = ""  # the wall clock when it was heard, HH:MM:SS
    compid: int = 1
    at: float = 0.0  # wall seconds (epoch) when it was heard, for telling repeats apart
    repeats: int = 0  # the same text heard that many times since it was last shown (at `since`), not shown each
    since: str = ""

    @property
    def level(self) -> Severity:
        return _LEVELS.get(self.severity, "info")

    @property
    def shown(self) -> str:
        """The text as shown: with how often it came again in between, when it did."""
        return self.text + (f"  (+{self.repeats} more since {self.since})" if self.repeats else "")


def vehicle_messages(
    texts: Sequence[StatusText],
    names: Mapping[int, str],
    *,
    link_now: float,
    wall_now: float,
    mission_now: float | None = None,
    time_scale: float = 1.0,
) -> tuple[VehicleMessage, ...]:
    """A link's STATUSTEXTs as console messages; `names` maps sysid -> the mission's vehicle name, and the
    link's clock (`link_now`) dates each text on the wall clock and, once started, the mission's."""
    out = []
    for t in texts:
        ago = max(0.0, link_now - t.time)
        when = None if mission_now is None else mission_now - ago * time_scale
        out.append(
            VehicleMessage(
                vehicle=names.get(t.sysid, f"sys {t.sysid}"),
                severity=t.severity_name,
                text=t.text,
                time=when,
                compid=t.compid,
                at=wall_now - ago,
                clock=time.strftime("%H:%M:%S", time.localtime(wall_now - ago)),
            )
        )
    return tuple(out)


@dataclass(frozen=True, kw_only=True)
class RepairProposal:
    """A repair waiting for the operator: what it changes, and the objective before and after."""

    id: str
    summary: str
    tasks_changed: tuple[str, ...] = ()
    vehicles_changed: tuple[str, ...] = ()
    objective_before: float | None = None
    objective_after: float | None = None
    status: ProposalStatus = "pending"


@dataclass(frozen=True, kw_only=True)
class UploadProgress:
    """Items acknowledged by one vehicle during an upload."""

    done: int
    total: int
    failed: str | None = None  # why the upload stopped, when it did


@dataclass(frozen=True, kw_only=True)
class ConsoleState:
    """Everything the console shows at one instant; the backend replaces it, never mutates it."""

    mission: Mission
    schedule: Schedule | None = None
    net: Any = None  # missions.net.petri.PlanNet of the schedule
    hierarchy: Any = None  # missions.net.hierarchy.TeamPlan; None: the console groups tasks by subteam
    marking: dict[str, frozenset[str]] | None = None  # plan-net place -> vehicles there (highlighted)
    vehicles: tuple[VehicleRow, ...] = ()
    items: dict[str, tuple[MissionItem, ...]] = field(default_factory=dict)
    current_item: dict[str, int] = field(default_factory=dict)  # vehicle -> seq of its current item
    events: tuple[EventRow, ...] = ()
    proposals: tuple[RepairProposal, ...] = ()
    now: float | None = None  # mission time; None before start
    auto_repair: bool = False
    late_tasks: frozenset[str] = frozenset()  # tasks the monitor diagnosed late
    done_tasks: frozenset[str] = frozenset()
    blocked: tuple[tuple[str, str], ...] = ()  # roads found blocked during execution (beyond the map's)
    uploads: dict[str, UploadProgress] = field(default_factory=dict)
    activity: str | None = None  # what the backend is busy with ("solving…"), shown with a progress bar
    messages: tuple[VehicleMessage, ...] = ()  # the last MESSAGES_KEPT vehicle messages, oldest first
    tracks: dict[str, tuple[tuple[float, float], ...]] = field(default_factory=dict)  # live positions, oldest first
    # vehicle -> where its camera took photos (CAMERA_FEEDBACK / CAMERA_TRIGGER), E/N metres, oldest first
    photos: dict[str, tuple[tuple[float, float], ...]] = field(default_factory=dict)
    faults_injected: tuple[str, ...] = ()  # the simulated fleet's faults injected already (offered no more)
    # (vehicle, severity, text) -> (wall time it was last shown, repeats since, its clock then): see `heard`
    repeats: dict[tuple[str, str, str], tuple[float, int, str]] = field(default_factory=dict)

    def vehicle(self, name: str) -> VehicleRow | None:
        return next((v for v in self.vehicles if v.name == name), None)

    def pending(self) -> tuple[RepairProposal, ...]:
        return tuple(p for p in self.proposals if p.status == "pending")

    def log(self, kind: str, text: str, severity: Severity = "info") -> ConsoleState:
        """A copy with one more event, stamped with the current mission time."""
        return replace(self, events=(*self.events, EventRow(time=self.now, kind=kind, text=text, severity=severity)))

    def heard(self, messages: Sequence[VehicleMessage]) -> ConsoleState:
        """A copy with these vehicle messages in the messages pane and, those of NOTICE severity or worse, each
        as a line in the event log.

        A text a vehicle repeats (ArduPilot's pre-arm nag, a rover's "Field Elevation Set" every second on
        SITL) is shown once per REPEAT_S seconds, with the count of the repeats it stands for."""
        if not messages:
            return self
        repeats = dict(self.repeats)
        fresh = []
        for m in messages:
            key = (m.vehicle, m.severity, m.text)
            last, count, since = repeats.get(key, (None, 0, ""))
            if last is not None and m.at - last < REPEAT_S:
                repeats[key] = (last, count + 1, since)
                continue
            repeats[key] = (m.at, 0, m.clock)
            fresh.append(replace(m, repeats=count, since=since) if count else m)
        if len(repeats) > 4 * MESSAGES_KEPT:  # forget the oldest texts
            repeats = dict(sorted(repeats.items(), key=lambda kv: kv[1][0])[-2 * MESSAGES_KEPT :])
        lines = tuple(
            EventRow(time=m.time, kind="vehicle", text=f"{m.vehicle} {m.severity}: {m.shown}", severity=m.level)
            for m in fresh
            if m.severity in LOGGED
        )
        return replace(
            self, messages=(*self.messages, *fresh)[-MESSAGES_KEPT:], events=(*self.events, *lines), repeats=repeats
        )

    def with_vehicles(self, rows: Sequence[VehicleRow]) -> ConsoleState:
        """A copy with new fleet rows; each live position that moved TRACK_STEP metres joins its vehicle's track."""
        tracks = dict(self.tracks)
        for r in rows:
            if r.position is None:
                continue
            track = tracks.get(r.name, ())
            if not track or math.dist(track[-1], r.position) >= TRACK_STEP:
                tracks[r.name] = (*track, r.position)[-TRACK_POINTS:]
        return replace(self, vehicles=tuple(rows), tracks=tracks)

    def with_photos(self, taken: Mapping[str, Sequence[tuple[float, float]]]) -> ConsoleState:
        """A copy with these photo positions added to their vehicles' (the last PHOTOS_KEPT of each)."""
        if not any(taken.values()):
            return self
        photos = dict(self.photos)
        for name, spots in taken.items():
            if spots:
                photos[name] = (*photos.get(name, ()), *spots)[-PHOTOS_KEPT:]
        return replace(self, photos=photos)


def initial_state(mission: Mission) -> ConsoleState:
    """The state before anything happened: the mission's vehicles, not yet heard."""
    return ConsoleState(mission=mission, vehicles=tuple(VehicleRow.planned(mission, n) for n in mission.vehicles))


def planned_position(mission: Mission, schedule: Schedule, vehicle: str, t: float) -> tuple[float, float] | None:
    """Where the schedule has `vehicle` at mission time `t`, east/north metres (travel interpolated)."""
    v = mission.vehicles.get(vehicle)
    if v is None or v.start not in mission.map.points:
        return None
    here = mission.map.points[v.start]
    for leg in sorted((lg for lg in schedule.travel if lg.agent == vehicle), key=lambda lg: lg.start):
        pts = [mission.map.points[p] for p in leg.path if p in mission.map.points]
        if t < leg.start or not pts:
            break
        if t >= leg.end or leg.end <= leg.start:
            here = pts[-1]
            continue
        return _along(pts, (t - leg.start) / (leg.end - leg.start))
    return here


def _along(pts: list[tuple[float, float]], frac: float) -> tuple[float, float]:
    lengths = [math.dist(a, b) for a, b in itertools.pairwise(pts)]
    target = frac * sum(lengths)
    for (a, b), length in zip(itertools.pairwise(pts), lengths, strict=True):
        if target <= length and length > 0:
            f = target / length
            return a[0] + f * (b[0] - a[0]), a[1] + f * (b[1] - a[1])
        target -= length
    return pts[-1]


Publish = Callable[[ConsoleState], None]
UploadCallback = Callable[[str, int, int], None]  # (vehicle, items acknowledged, items total)


@runtime_checkable
class ConsoleBackend(Protocol):
    """What the console drives. Actions are coroutines run in the app's workers, on its event loop;
    they report through published states (events, activity) and raise ConsoleActionError
    (ActionUnavailable for what the backend does not offer) or another ElaiaError on failure."""

    def connect(self, publish: Publish, start: Start | None = None) -> ConsoleState:
        """Called once, on the loop: returns the first state; later states go to `publish`. `start` starts
        the backend's long jobs (the app's `run_worker`; asyncio tasks without it)."""
        ...

    def faults(self) -> tuple[str, ...]:
        """Names of the faults `inject_fault` accepts (empty when there is no simulated fleet)."""
        ...

    async def plan(self) -> None: ...
    async def upload(self, progress: UploadCallback) -> None: ...
    async def start(self) -> None: ...
    async def pause(self) -> None: ...
    async def resume(self) -> None: ...
    # hold (the mission's reaction mode), rtl, land, disarm: in every state, whenever a link is open
    async def hold(self, vehicle: str | None) -> None: ...  # None: every vehicle
    async def rtl(self, vehicle: str | None) -> None: ...
    async def land(self, vehicle: str | None) -> None: ...  # a rover: hold, then disarm
    # refused for a flying copter unless forced (ArduPilot's 21196: it disarms in flight, and falls)
    async def disarm(self, vehicle: str | None, *, force: bool = False) -> None: ...
    async def leave(self) -> None: ...  # make every armed vehicle safe before quitting (gcs.safety.leaving_steps)
    async def replan(self) -> None: ...
    async def approve(self, proposal: str) -> None: ...
    async def reject(self, proposal: str) -> tuple[str, ...] | None: ...  # the vehicles left holding
    async def set_auto_repair(self, on: bool) -> None: ...
    async def inject_fault(self, name: str) -> None: ...
    async def close(self) -> None: ...
