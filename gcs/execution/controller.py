"""The execution controller (paper, figure 10): execute the plan net; on an event react while diagnosing,
repair as locally as possible, adjust, execute again. Sans-IO: fed observations and the time, it returns
actions (release a vehicle, set a mode, upload items, request a repair, records for the journal).

Vehicles are tokens; a vehicle has arrived at a synchronisation transition when it executes the hold
item (NAV_LOITER_UNLIM) of that transition; the transition fires once every input vehicle has arrived
and its earliest time has come, and the controller releases them (set current past the hold). It does
not fire while one of its vehicles is lost (the repair decides without it) or silent, not heard for
`MonitorConfig.silent_after` wall seconds (what it last said of itself may no longer be true).

Two clocks: `now` is mission time (the plan's, scaled by --time-scale), `wall` the monotonic wall clock
of the links; link time-outs are wall seconds, windows and latencies mission seconds.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, fields

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from gcs.execution.active import ActivePlan, activate, without_waypoints_of_the_moment
from gcs.execution.adjust import adopt, plan_record, reaction, resume_point
from gcs.execution.diagnosis import point_of
from gcs.execution.evidence import photo_of, proven
from gcs.execution.firing import END, complete, fire_ready, running
from gcs.execution.monitor import Detection, Monitor, MonitorConfig, Progress
from gcs.execution.operator import OperatorCommands
from gcs.execution.phase import Course, Phase
from gcs.execution.reacting import Reactions
from gcs.execution.records import (
    AdoptedPlan,
    Notice,
    PhotoRecord,
    RunFinished,
    SendFailed,
    UploadSkipped,
    Warned,
)
from gcs.execution.repair_lifecycle import RepairLifecycle
from gcs.execution.repairing import ExecutionState, Failure, Pending, RepairResult
from gcs.execution.signals import (
    Action,
    ActionFailed,
    BatteryLevel,
    CurrentSet,
    Finished,
    Heartbeat,
    ItemReached,
    MissionCurrent,
    ModeCommanded,
    Observation,
    Outcome,
    PhotoTaken,
    PositionFix,
    RunStatus,
    SensorsHealth,
    SetCurrent,
    Upload,
)
from gcs.execution.stops import Stops
from gcs.fleetplan import FleetPlan, prepare
from missions.model import Mission
from missions.schedule import Schedule
from vehicles.items import MissionItem


@dataclass(frozen=True, kw_only=True)
class ControlConfig:
    monitor: MonitorConfig = field(default_factory=MonitorConfig)
    approve: bool = False  # a repair waits for approve() instead of being adopted at once


def next_nav(items: Sequence[MissionItem], seq: int) -> int:
    """The item a vehicle executes once item `seq` is reached: the next NAV command (DO and CONDITION items
    between are run as it starts); the last item if none follows."""
    for it in items[seq + 1 :]:
        if it.command < mavlink.MAV_CMD_NAV_LAST:
            return it.seq
    return seq + 1 if seq + 1 < len(items) else seq


class Controller:
    """The plan net as the controller's model, the monitor, and the parts that act on them: `reactions` to
    events, `repairs` (a repair back, approved, rejected, failed) and `operator` (pause, resume, hold, abort).

    It owns what the net executes from (progress, the stopped vehicles, each vehicle's items reached and
    seq commanded); the phase, the plan version and the pending repair are its `course` (gcs.execution.phase),
    which alone changes them."""

    def __init__(
        self,
        fleet: FleetPlan,
        *,
        config: ControlConfig | None = None,
        version: int = 1,
        contingencies: Mapping[str, RepairResult] | None = None,
        branches: Mapping[str, tuple[Schedule, Mission]] | None = None,
        failures: Sequence[Failure] = (),
    ) -> None:
        self.config = config or ControlConfig()
        self.course = Course(activate(fleet, version))
        self.progress = Progress()
        self.monitor = Monitor(self.config.monitor)
        self.stops = Stops()
        self.failures: list[Failure] = list(failures)  # what each plan version since the first repaired
        self.on_last: set[str] = set()  # vehicles that have reported their last item as current
        # vehicles heard armed: only armed -> disarmed is a vehicle disarming itself (ArduRover sits in AUTO,
        # disarmed, between the start sequence's mode change and its arming)
        self.armed_seen: set[str] = set()
        self.visited: dict[str, list[tuple[int, int]]] = {}  # wire x/y of the items each vehicle reached
        self.sensors: dict[str, bool] = {}
        self.commanded: dict[str, tuple[int, int]] = {}  # vehicle -> (seq made current, seq before), until seen
        self.wall: float | None = None  # the latest wall-clock time the controller was told of
        self.reactions = Reactions(
            self.course,
            self.progress,
            self.stops,
            adopt=self.adopt,
            state=self.execution_state,
            contingencies=contingencies or {},
            branches=branches or {},
        )
        self.operator = OperatorCommands(
            self.course,
            self.progress,
            self.monitor,
            self.stops,
            react=self.reactions.detected,
            fire_ready=self._fire_ready,
            check_finished=self._check_finished,
        )
        self.repairs = RepairLifecycle(
            self.course,
            self.stops,
            approve=self.config.approve,
            adopt=self.adopt,
            abort=self.operator.abort,
            state=self.execution_state,
        )

    @property
    def phase(self) -> Phase:
        return self.course.phase

    @property
    def plan(self) -> ActivePlan:
        return self.course.plan

    @property
    def pending(self) -> Pending | None:
        return self.course.pending

    # -- plan views ---------------------------------------------------------------------------

    @property
    def mission(self) -> Mission:
        return self.plan.fleet.mission

    def execution_state(self, now: float) -> ExecutionState:
        """What has been executed, for missions.repair."""
        at = {}
        for v, (e, n) in self.progress.positions.items():
            p = point_of(self.plan, e, n)
            if p is not None:
                at[v] = p
        consumed = {}
        for v, pct in self.progress.battery.items():
            cap = self.mission.vehicles[v].consumables.get("battery") if v in self.mission.vehicles else None
            if cap:
                consumed[v] = {"battery": round((100.0 - pct) / 100.0 * cap, 1)}
        return ExecutionState(
            now=now,
            done=frozenset(self.progress.done),
            running=frozenset(self.progress.running),
            positions=dict(self.progress.positions),
            at_point=at,
            consumed=consumed,
        )

    def unmeasured(self) -> list[str]:
        """Vehicles in the mission whose battery the plan tracks and which have not reported it yet: a repair
        planned now would take the mission file's full battery for them."""
        out = []
        for v, veh in self.mission.vehicles.items():
            gone = v in self.progress.lost or v in self.stops.aborted
            if "battery" in veh.consumables and v not in self.progress.battery and not gone:
                out.append(v)
        return out

    # -- start ------------------------------------------------------------------------------------

    def start(self, now: float, onboard: Mapping[str, str | None] | None = None) -> list[Action]:
        """The plan record and the uploads for every vehicle whose onboard digest differs from the plan.

        After `restore` (a resumed run), such a vehicle is also dispatched to where the plan needs it.
        """
        resumed = bool(self.progress.fired)
        out: list[Action] = [plan_record(self.plan, now, "resumed plan" if resumed else "initial plan")]
        for v, items in self.plan.items.items():
            have = (onboard or {}).get(v)
            if have != self.plan.digests[v]:
                out.append(
                    Upload(
                        vehicle=v, items=items, partial=False, version=self.plan.version, digest=self.plan.digests[v]
                    )
                )
                if resumed and v not in self.progress.lost:
                    seq, _ = resume_point(self.plan, self.plan, v, self.progress, self.visited)
                    self.commanded[v] = (seq, self.progress.current.get(v, 0))
                    self.progress.current[v] = seq
                    out.append(SetCurrent(vehicle=v, seq=seq, why="dispatch after the resumed upload"))
            else:
                out.append(
                    UploadSkipped(
                        time=now, vehicle=v, version=self.plan.version, digest=have, why="items unchanged on board"
                    )
                )
        return out

    # -- feeding --------------------------------------------------------------------------------

    def _clock(self, wall: float | None) -> None:
        if wall is not None and (self.wall is None or wall > self.wall):
            self.wall = wall

    def observe(self, obs: Observation, now: float, wall: float | None = None) -> list[Action]:
        """One observation at mission time `now` (and wall time `wall`); returns the actions it calls for."""
        self._clock(wall)
        if isinstance(obs, Heartbeat):
            self._clock(obs.wall)
        out: list[Action] = []
        p = self.progress
        match obs:
            case MissionCurrent(vehicle=v, seq=seq, complete=complete):
                # a report older than our last set-current would move the vehicle back: wait for the new one
                want, before = self.commanded.get(v, (0, 0))
                if v in self.plan.items and seq >= want and (want >= before or seq < before):
                    p.current[v] = seq
                    self.commanded.pop(v, None)
                if v in self.plan.items and seq == len(self.plan.items[v]) - 1 and seq == p.current.get(v):
                    self.on_last.add(v)
                if complete:
                    self._ended(v)
            case Heartbeat(vehicle=v, mode=mode, armed=armed):
                if armed is False:
                    # ArduPilot Copter lands at its last item, disarms and rewinds its mission, with no
                    # MISSION_ITEM_REACHED for the landing: disarmed there, its mission is over
                    self._ended(v)
                if mode == "AUTO" and v not in p.expected and v not in self.stops.paused and self.phase != Phase.DONE:
                    p.expected[v] = "AUTO"  # flying its plan: from now on, leaving AUTO unasked is an event
                if armed:
                    self.armed_seen.add(v)
                if armed is False and v in self.armed_seen:
                    for det in self._disarmed_mid_mission(v):
                        out += self.reactions.detected(det, now)
            case ModeCommanded(vehicle=v, mode=mode):
                p.expected[v] = mode  # what the vehicle's heartbeat should show from now on
            case CurrentSet(vehicle=v, seq=seq):
                if self.commanded.get(v, (None,))[0] == seq:
                    self.commanded.pop(v)
            case ItemReached(vehicle=v, seq=seq):
                items = self.plan.items.get(v, ())
                if 0 <= seq < len(items):
                    self.visited.setdefault(v, []).append(items[seq].wire_xy())
                    if seq >= p.current.get(v, 0):
                        # the vehicle is on the next NAV item at once: the firmware runs the DO items before it
                        # as it starts it, reporting neither (MISSION_CURRENT names it, up to a second later)
                        p.current[v] = next_nav(items, seq)
                    if seq == len(items) - 1:
                        self.visited[v].append(END)  # marks the vehicle's last item as reached
            case PhotoTaken(vehicle=v, message=msg):
                out.append(self._photo(v, msg, now))
            case PositionFix(vehicle=v, east=e, north=n):
                p.positions[v] = (e, n)
            case BatteryLevel(vehicle=v, remaining=pct):
                p.battery[v] = pct
            case SensorsHealth(vehicle=v, healthy=ok):
                # SYS_STATUS health names no service the plan uses: say it, the operator decides
                if self.sensors.get(v, True) != ok:
                    out.append(
                        Notice(
                            time=now,
                            id=None,
                            what="sensors_healthy" if ok else "sensors_unhealthy",
                            vehicle=v,
                            event_class="info",
                            detail="SYS_STATUS: every enabled sensor healthy"
                            if ok
                            else "SYS_STATUS: an enabled sensor is unhealthy",
                        )
                    )
                self.sensors[v] = ok
            case Outcome(event=name):
                return self.reactions.predicted(name, now)
            case ActionFailed(vehicle=v, action=a, error=err):
                out.append(SendFailed(time=now, vehicle=v, action=a, error=err))
        for det in self.monitor.observe(obs, self.plan, p):
            out += self.reactions.detected(det, now)
        out += self._fire_ready(now)
        out += self._check_finished(now)
        return out

    def tick(self, now: float, wall: float) -> list[Action]:
        """Timeouts (wall seconds) and windows (mission seconds); fires what the time now allows."""
        self._clock(wall)
        out: list[Action] = []
        if self.course.ended:
            return out
        for det in self.monitor.tick(now, wall, self.plan, self.progress):
            out += self.reactions.detected(det, now)
        out += self._fire_ready(now)
        out += self._check_finished(now)
        return out

    # -- the plan net -------------------------------------------------------------------------

    def _fire_ready(self, now: float) -> list[Action]:
        if self.course.ended:
            return []
        p = self.progress

        # a lost vehicle's place in the plan is the repair's to decide; a silent one (heartbeat older
        # than silent_after, maybe older than the time-out but not yet declared lost) may be gone
        def stopped(v: str) -> bool:
            return v in p.lost or self.monitor.silent(v, self.wall) or self.stops.stopped(v)

        return fire_ready(self.plan, p, self.mission, now, stopped=stopped, commanded=self.commanded)

    def _disarmed_mid_mission(self, v: str) -> list[Detection]:
        """A vehicle disarmed (by itself: a failsafe, a slow link's arming check) while it should fly its mission,
        off its last item: it no longer flies the plan, an event (it had been silence until --max-seconds)."""
        p, items = self.progress, self.plan.items.get(v, ())
        if (
            not items
            or self.phase == Phase.DONE
            or p.expected.get(v) != "AUTO"  # the operator's hold, disarm or RTL: asked for, no surprise
            or v in p.lost
            or v in self.stops.paused
            or v in self.stops.aborted
            or END in self.visited.get(v, [])  # disarmed at its last item: its mission is over
        ):
            return []
        return self.monitor.disarmed(v, f"disarmed by itself at item {p.current.get(v, 0)} of {len(items) - 1}")

    def _ended(self, v: str) -> None:
        """The vehicle says its mission is over: if it was on its last item, mark that item reached."""
        items = self.plan.items.get(v, ())
        last = len(items) - 1
        # ArduPilot Copter rewinds to item 1 as it disarms, and its MISSION_CURRENT may say so before the
        # heartbeat does: having been on the last item is what counts
        on_last = self.progress.current.get(v) == last or v in self.on_last
        if last > 0 and on_last and END not in self.visited.get(v, []):
            self.visited.setdefault(v, []).extend([items[last].wire_xy(), END])

    def _photo(self, v: str, message: str, now: float) -> PhotoRecord:
        """A photo is the evidence of the task that awaits it; that task is done once every photo it needs came
        (before its end fired: done as the end fires; after: done now)."""
        p = self.progress
        task = photo_of(self.plan.photos, p, v)
        if task is not None:
            p.photos.setdefault(task, set()).add(v)
        done = task is not None and task in p.unproven and proven(self.plan.photos, p, task)
        if done:
            assert task is not None
            p.unproven.pop(task)
            p.done.add(task)
        return PhotoRecord(time=now, vehicle=v, message=message, task=task, done=done)

    def unreachable(self, v: str) -> bool:
        """Diagnosed lost and still silent (a killed vehicle): nothing is sent to it, not even an RTL; one
        lost by leaving AUTO, or heard again, still hears the GCS."""
        return v in self.progress.lost and self.monitor.silent(v, self.wall)

    def recompute_running(self) -> None:
        self.progress.running = running(self.plan, self.progress)

    def _check_finished(self, now: float) -> list[Action]:
        if self.phase != Phase.EXECUTING or not complete(self.plan, self.progress, self.visited, self.stops.aborted):
            return []
        self.course.complete()
        done = sorted(self.progress.done)
        return [
            RunFinished(time=now, status=RunStatus.COMPLETE, version=self.plan.version, done=done),
            Finished(status=RunStatus.COMPLETE),
        ]

    # -- the adjustment ---------------------------------------------------------------------------

    def adopt(
        self,
        schedule: Schedule,
        mission: Mission,
        declared: Sequence[str] | None,
        now: float,
        *,
        why: str,
        event: int | None,
        failure: Failure | None = None,
    ) -> list[Action]:
        """Switch to a new plan (a repair of `failure`, a contingency, a branch or the operator's replan):
        dispatch and upload only the vehicles whose items changed (gcs.execution.adjust)."""
        if failure is not None:
            self.failures.append(failure)
        old = self.plan
        new = activate(prepare(mission, without_waypoints_of_the_moment(schedule)), old.version + 1)
        adj = adopt(
            old,
            new,
            self.progress,
            visited=self.visited,
            halted=self.stops.halted,
            paused=self.stops.paused,
            aborted=self.stops.aborted,
            declared=declared,
            reaction=lambda v: reaction(old.fleet.mission, v),
            now=now,
        )
        p = self.progress
        self.course.adopted(adj.plan)
        self.commanded.update(adj.commanded)
        p.current.update(adj.current)
        self.on_last -= set(adj.uploaded)
        p.fired = dict(adj.fired)
        self.recompute_running()
        self.stops.halted.clear()
        # a task whose photo never came is not done: the new plan has it again, or dropped it
        p.unproven.clear()
        self.monitor.forget("window")
        base = plan_record(self.plan, now, why)
        rec = AdoptedPlan(
            **{f.name: getattr(base, f.name) for f in fields(base)},
            event=event,
            uploaded=list(adj.uploaded),
            resumed=list(adj.resumed),
            untouched=sorted(v for v in adj.plan.net.colours if v not in adj.uploaded),
        )
        out: list[Action] = [rec]
        if adj.outside:
            out.append(
                Warned(
                    time=now,
                    detail="items changed for vehicles outside the repair's changed_vehicles; uploaded to stay "
                    "consistent",
                    vehicles=list(adj.outside),
                )
            )
        return [*out, *adj.actions, *self.reactions.replay_queued(now)]
