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
from dataclasses import dataclass, field

from gcs.execution.active import ActivePlan, activate, without_waypoints_of_the_moment
from gcs.execution.adjust import (
    Adjustment,
    adopt,
    plan_record,
    reaction,
    resume_point,
    stale_contingency,
)
from gcs.execution.diagnosis import diagnose, point_of
from gcs.execution.firing import END, complete, fire_ready, running
from gcs.execution.monitor import Detection, Monitor, MonitorConfig, Progress
from gcs.execution.operator import ABORT_MODE, OperatorCommands
from gcs.execution.phase import Phase, Step, after
from gcs.execution.repairing import ExecutionState, Failure, Pending, RepairResult
from gcs.execution.resume import state_json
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
    PositionFix,
    Record,
    RequestRepair,
    SensorsHealth,
    SetCurrent,
    SetMode,
    Upload,
)
from gcs.fleetplan import FleetPlan, prepare
from missions.model import Mission
from missions.schedule import Schedule


@dataclass(frozen=True, kw_only=True)
class ControlConfig:
    monitor: MonitorConfig = field(default_factory=MonitorConfig)
    approve: bool = False  # a repair waits for approve() instead of being adopted at once


class Controller(OperatorCommands):
    """The plan net as the controller's model, the monitor, diagnosis and the adjustment after a repair."""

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
        self.plan: ActivePlan = activate(fleet, version)
        self.progress = Progress()
        self.monitor = Monitor(self.config.monitor)
        self.contingencies = dict(contingencies or {})
        self.branches = dict(branches or {})
        self.failures: list[Failure] = list(failures)
        self._phase = Phase.EXECUTING
        self.halted: set[str] = set()  # in their reaction mode, waiting for the repaired plan
        self.paused: set[str] = set()
        self.held: set[str] = set()  # paused by the operator's hold (a mode), resumed in AUTO (not DO_PAUSE_CONTINUE)
        self.aborted: set[str] = set()
        self.on_last: set[str] = set()  # vehicles that have reported their last item as current
        self.visited: dict[str, list[tuple[int, int]]] = {}  # wire x/y of the items each vehicle reached
        self.events = 0
        self.pending: Pending | None = None
        self.queued: list[Detection] = []
        self.sensors: dict[str, bool] = {}
        self.commanded: dict[str, tuple[int, int]] = {}  # vehicle -> (seq made current, seq before), until seen
        self.wall: float | None = None  # the latest wall-clock time the controller was told of

    @property
    def phase(self) -> Phase:
        return self._phase

    def move(self, step: Step) -> None:
        """Take one step of the phase table (gcs.execution.phase); a step it does not allow is a bug."""
        self._phase = after(self._phase, step)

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
                    Record(
                        kind="upload_skipped",
                        time=now,
                        data={
                            "vehicle": v,
                            "version": self.plan.version,
                            "digest": have,
                            "why": "items unchanged on board",
                        },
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
                if mode == "AUTO" and v not in p.expected and v not in self.paused and self.phase != Phase.DONE:
                    p.expected[v] = "AUTO"  # flying its plan: from now on, leaving AUTO unasked is an event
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
                        p.current[v] = seq + 1 if seq + 1 < len(items) else seq
                    if seq == len(items) - 1:
                        self.visited[v].append(END)  # marks the vehicle's last item as reached
            case PositionFix(vehicle=v, east=e, north=n):
                p.positions[v] = (e, n)
            case BatteryLevel(vehicle=v, remaining=pct):
                p.battery[v] = pct
            case SensorsHealth(vehicle=v, healthy=ok):
                # SYS_STATUS health names no service the plan uses: say it, the operator decides
                if self.sensors.get(v, True) != ok:
                    out.append(
                        Record(
                            kind="event",
                            time=now,
                            data={
                                "id": None,
                                "kind": "sensors_healthy" if ok else "sensors_unhealthy",
                                "vehicle": v,
                                "class": "info",
                                "detail": "SYS_STATUS: every enabled sensor healthy"
                                if ok
                                else "SYS_STATUS: an enabled sensor is unhealthy",
                            },
                        )
                    )
                self.sensors[v] = ok
            case Outcome(event=name):
                return self._predicted(name, now)
            case ActionFailed(vehicle=v, action=a, error=err):
                out.append(Record(kind="action_failed", time=now, data={"vehicle": v, "action": a, "error": err}))
        for det in self.monitor.observe(obs, self.plan, p):
            out += self._detected(det, now)
        out += self._fire_ready(now)
        out += self._check_finished(now)
        return out

    def tick(self, now: float, wall: float) -> list[Action]:
        """Timeouts (wall seconds) and windows (mission seconds); fires what the time now allows."""
        self._clock(wall)
        out: list[Action] = []
        if self.phase in (Phase.DONE, Phase.ABORTED):
            return out
        for det in self.monitor.tick(now, wall, self.plan, self.progress):
            out += self._detected(det, now)
        out += self._fire_ready(now)
        out += self._check_finished(now)
        return out

    # -- the plan net -------------------------------------------------------------------------

    def _fire_ready(self, now: float) -> list[Action]:
        if self.phase in (Phase.DONE, Phase.ABORTED):
            return []
        p = self.progress

        # a lost vehicle's place in the plan is the repair's to decide; a silent one (heartbeat older
        # than silent_after, maybe older than the time-out but not yet declared lost) may be gone
        def stopped(v: str) -> bool:
            return (
                v in p.lost
                or self.monitor.silent(v, self.wall)
                or v in self.halted
                or v in self.paused
                or v in self.aborted
            )

        return fire_ready(self.plan, p, self.mission, now, stopped=stopped, commanded=self.commanded)

    def _ended(self, v: str) -> None:
        """The vehicle says its mission is over: if it was on its last item, mark that item reached."""
        items = self.plan.items.get(v, ())
        last = len(items) - 1
        # ArduPilot Copter rewinds to item 1 as it disarms, and its MISSION_CURRENT may say so before the
        # heartbeat does: having been on the last item is what counts
        on_last = self.progress.current.get(v) == last or v in self.on_last
        if last > 0 and on_last and END not in self.visited.get(v, []):
            self.visited.setdefault(v, []).extend([items[last].wire_xy(), END])

    def recompute_running(self) -> None:
        self.progress.running = running(self.plan, self.progress)

    def _check_finished(self, now: float) -> list[Action]:
        if self.phase != Phase.EXECUTING or not complete(self.plan, self.progress, self.visited, self.aborted):
            return []
        self.move(Step.COMPLETE)
        return [
            Record(
                kind="finished",
                time=now,
                data={"status": "complete", "version": self.plan.version, "done": sorted(self.progress.done)},
            ),
            Finished(status="complete"),
        ]

    # -- events -----------------------------------------------------------------------------

    def _detected(self, det: Detection, now: float) -> list[Action]:
        p = self.progress
        if det.kind == "vehicle_back":
            out: list[Action] = [
                Record(
                    kind="event",
                    time=now,
                    data={"id": None, "kind": "vehicle_back", "vehicle": det.vehicle, "detail": det.detail},
                )
            ]
            if det.vehicle in p.lost:
                # its tasks went to others: it is out of the plan, bring it home
                kind = self.mission.vehicles[det.vehicle].kind
                out.append(
                    SetMode(vehicle=det.vehicle, mode=ABORT_MODE[kind], why="back after its tasks were reallocated")
                )
                self.aborted.add(det.vehicle)
            return out
        if det.kind == "vehicle_lost" and det.vehicle:
            p.lost.add(det.vehicle)
        if self.phase in (Phase.REPAIRING, Phase.APPROVAL):
            self.queued.append(det)
            return [
                Record(
                    kind="event",
                    time=now,
                    data={"id": None, "kind": det.kind, "vehicle": det.vehicle, "detail": det.detail, "queued": True},
                )
            ]
        if self.phase != Phase.EXECUTING:
            return []
        self.events += 1
        diag = diagnose(self.plan, p, det)
        out = [
            Record(
                kind="event",
                time=now,
                data={
                    "id": self.events,
                    "kind": det.kind,
                    "vehicle": det.vehicle,
                    "service": det.service,
                    "task": det.task,
                    "road": list(det.road) if det.road else None,
                    "detail": det.detail,
                    "class": diag.event_class,
                    "event": diag.event_name,
                },
            )
        ]
        key = f"{diag.event_name}@{det.vehicle}"  # missions.repair.contingencies: per vehicle, then per event
        key = key if key in self.contingencies else diag.event_name
        if diag.event_class == "identified" and key in self.contingencies:
            result = self.contingencies[key]
            stale = stale_contingency(result, self.plan.fleet.schedule, self.progress.done, now)
            if not stale:
                out.append(Record(kind="diagnosis", time=now, data={"id": self.events, **diag.to_json()}))
                out.append(Record(kind="contingency", time=now, data={"id": self.events, "event": key}))
                self.failures.append(diag.failure)
                return out + self.adopt(
                    result.schedule,
                    result.mission,
                    result.changed_vehicles,
                    now,
                    why=f"contingency {diag.event_name}",
                    event=self.events,
                )
            out.append(Record(kind="contingency_stale", time=now, data={"id": self.events, "event": key, "why": stale}))
        # unidentified (or no usable contingency): the generic reaction at once, then diagnosis and repair
        for v in diag.halted:
            self.halted.add(v)
            out.append(SetMode(vehicle=v, mode=reaction(self.mission, v), why=f"reaction to event {self.events}"))
        out.append(Record(kind="diagnosis", time=now, data={"id": self.events, **diag.to_json()}))
        self.move(Step.EVENT)
        self.pending = Pending(event=self.events, diagnosis=diag)
        state = self.execution_state(now)
        out.append(Record(kind="repair_request", time=now, data={"id": self.events, **state_json(state)}))
        out.append(RequestRepair(event=self.events, failure=diag.failure, state=state))
        return out

    def _predicted(self, name: str, now: float) -> list[Action]:
        """A predicted event happened: take the branch the plan holds for it (no solving, no reaction)."""
        if name not in self.branches or self.phase != Phase.EXECUTING:
            return [
                Record(
                    kind="event",
                    time=now,
                    data={
                        "id": None,
                        "kind": "outcome",
                        "event": name,
                        "detail": "no branch for this outcome in the plan",
                    },
                )
            ]
        self.events += 1
        schedule, mission = self.branches.pop(name)
        rec = Record(
            kind="event", time=now, data={"id": self.events, "kind": "outcome", "event": name, "class": "predicted"}
        )
        return [rec, *self.adopt(schedule, mission, None, now, why=f"branch {name}", event=self.events)]

    # -- repair ---------------------------------------------------------------------------------

    def repaired(self, event: int, result: RepairResult, now: float) -> list[Action]:
        """The repair for `event` came back: adopt it (or wait for approval). Ignored once the mission has
        ended meanwhile (the operator took every vehicle out of it)."""
        if self.pending is None or self.pending.event != event or self.phase not in (Phase.REPAIRING, Phase.APPROVAL):
            return [Record(kind="repair_ignored", time=now, data={"id": event})]
        out: list[Action] = [
            Record(
                kind="repair",
                time=now,
                data={
                    "id": event,
                    "scratch": self.pending.scratch,
                    "level": result.level,
                    "node": result.node,
                    "scope_tasks": list(result.scope_tasks),
                    "scope_vehicles": list(result.scope_vehicles),
                    "changed_tasks": list(result.changed_tasks),
                    "changed_vehicles": list(result.changed_vehicles),
                    "dropped": list(result.dropped),
                    "seconds": round(result.seconds, 3),
                    "attempts": [list(a) for a in result.attempts],
                    "widened": [list(w) for w in result.widened],
                },
            )
        ]
        self.pending.result = result
        if self.config.approve:
            self.move(Step.REPAIRED)
            return [*out, Record(kind="approval_needed", time=now, data={"id": event})]
        return out + self._accept(now)

    def approve(self, now: float) -> list[Action]:
        if self.phase != Phase.APPROVAL or self.pending is None:
            return []
        return [Record(kind="approved", time=now, data={"id": self.pending.event}), *self._accept(now)]

    def reject(self, now: float, *, abort: bool = False) -> list[Action]:
        """The operator refuses the repair: the halted vehicles keep holding in their reaction, out of the
        plan until the operator decides (hold, RTL, land, disarm, or a replan, which resumes them); with
        `abort` (nobody left to ask) they are aborted as before."""
        if self.phase != Phase.APPROVAL or self.pending is None:
            return []
        event, halted = self.pending.event, sorted(self.halted)
        self.pending = None
        self.move(Step.REJECTED)
        out: list[Action] = [
            Record(
                kind="rejected",
                time=now,
                data={
                    "id": event,
                    "holding": [] if abort else halted,
                    "modes": {} if abort else {v: reaction(self.mission, v) for v in halted},
                },
            )
        ]
        return [*out, *self.abort(halted, now)] if abort else out

    def _accept(self, now: float) -> list[Action]:
        pend = self.pending
        result = pend.result
        assert result is not None, "accepting a repair that has not come back"
        self.failures.append(pend.diagnosis.failure)
        return self.adopt(
            result.schedule,
            result.mission,
            result.changed_vehicles,
            now,
            why=f"repair of event {pend.event}",
            event=pend.event,
        )

    def repair_failed(self, event: int, error: str, now: float) -> list[Action]:
        """Local repair failed: ask for a from-scratch replan once; then give up and hold everyone."""
        if self.pending is None or self.pending.event != event or self.phase != Phase.REPAIRING:
            return []
        out: list[Action] = [
            Record(kind="repair_failed", time=now, data={"id": event, "scratch": self.pending.scratch, "error": error})
        ]
        if not self.pending.scratch:
            self.pending.scratch = True
            return [
                *out,
                RequestRepair(event=event, failure=self.pending.diagnosis.failure, state=self.execution_state(now)),
            ]
        self.pending = None
        self.move(Step.GIVE_UP)  # before the abort, so that it does not end the mission as "aborted"
        stop = self.abort(None, now)
        return [
            *out,
            *stop,
            Record(kind="finished", time=now, data={"status": "failed", "why": error}),
            Finished(status="failed", why=error),
        ]

    # -- adjust ------------------------------------------------------------------------------

    def adopt(
        self,
        schedule: Schedule,
        mission: Mission,
        declared: Sequence[str] | None,
        now: float,
        *,
        why: str,
        event: int | None,
    ) -> list[Action]:
        """Switch to a new plan (a repair, a contingency, a branch or the operator's replan): dispatch and
        upload only the vehicles whose items changed (gcs.execution.adjust)."""
        new = activate(prepare(mission, without_waypoints_of_the_moment(schedule)), self.plan.version + 1)
        adj = adopt(
            self.plan,
            new,
            self.progress,
            visited=self.visited,
            halted=self.halted,
            paused=self.paused,
            aborted=self.aborted,
            declared=declared,
            reaction=lambda v: reaction(self.mission, v),
            now=now,
        )
        return self._apply(adj, now, why=why, event=event)

    def _apply(self, adj: Adjustment, now: float, *, why: str, event: int | None) -> list[Action]:
        p = self.progress
        self.plan = adj.plan
        self.commanded.update(adj.commanded)
        p.current.update(adj.current)
        self.on_last -= set(adj.uploaded)
        p.fired = dict(adj.fired)
        self.recompute_running()
        self.halted.clear()
        self.monitor.forget("window")
        self.pending = None
        self.move(Step.ADOPTED)
        rec = plan_record(self.plan, now, why)
        rec.data.update(
            {
                "event": event,
                "uploaded": list(adj.uploaded),
                "resumed": list(adj.resumed),
                "untouched": sorted(v for v in adj.plan.net.colours if v not in adj.uploaded),
            }
        )
        out: list[Action] = [rec]
        if adj.outside:
            out.append(
                Record(
                    kind="warning",
                    time=now,
                    data={
                        "detail": "items changed for vehicles outside the repair's changed_vehicles; uploaded to stay "
                        "consistent",
                        "vehicles": list(adj.outside),
                    },
                )
            )
        out += adj.actions
        queued, self.queued = self.queued, []
        # a lateness was measured against the old plan's times: the monitor checks the new plan's windows
        # afresh (forget above), so only what still holds comes back
        for det in queued:
            if det.kind != "late":
                out += self._detected(det, now)
        return out
