"""The controller's reaction to an event (paper, figure 10): a prepared contingency when one is identified and
still fits, else the generic reaction at once, diagnosis and a repair request; a predicted event takes its branch."""

from __future__ import annotations

from collections.abc import Callable, Mapping

from gcs.execution.adjust import Adopt, reaction, stale_contingency
from gcs.execution.diagnosis import diagnose
from gcs.execution.monitor import Detection, DetectionKind, Progress
from gcs.execution.operator import ABORT_MODE
from gcs.execution.phase import Course, Phase
from gcs.execution.records import (
    ContingencyAdopted,
    ContingencyStale,
    Detected,
    Diagnosed,
    Notice,
    OutcomeEvent,
    Queued,
    RepairRequested,
)
from gcs.execution.repairing import ExecutionState, Pending, RepairResult
from gcs.execution.resume import state_json
from gcs.execution.signals import Action, RequestRepair, SetMode
from gcs.execution.stops import Stops
from missions.model import Mission
from missions.schedule import Schedule


class Reactions:
    """The controller's part that reacts to events: it owns the events' count, the events queued while a
    repair is under way, the prepared contingencies and the predicted events' branches. Its ports: the
    course (phase, plan), what the controller knows (progress, stops), `adopt` a plan and the execution
    `state` a repair starts from."""

    def __init__(
        self,
        course: Course,
        progress: Progress,
        stops: Stops,
        *,
        adopt: Adopt,
        state: Callable[[float], ExecutionState],
        contingencies: Mapping[str, RepairResult],
        branches: Mapping[str, tuple[Schedule, Mission]],
    ) -> None:
        self.course, self.progress, self.stops = course, progress, stops
        self.adopt, self.state = adopt, state
        self.contingencies = dict(contingencies)
        self.branches = dict(branches)
        self.events = 0  # the number of the last event diagnosed
        self.queued: list[Detection] = []

    @property
    def mission(self) -> Mission:
        return self.course.plan.fleet.mission

    def detected(self, det: Detection, now: float) -> list[Action]:
        p, phase = self.progress, self.course.phase
        if det.kind == DetectionKind.VEHICLE_BACK:
            out: list[Action] = [Notice(time=now, id=None, what=det.kind, vehicle=det.vehicle, detail=det.detail)]
            if det.vehicle is not None and det.vehicle in p.lost:
                # its tasks went to others: it is out of the plan, bring it home
                kind = self.mission.vehicles[det.vehicle].kind
                out.append(
                    SetMode(vehicle=det.vehicle, mode=ABORT_MODE[kind], why="back after its tasks were reallocated")
                )
                self.stops.aborted.add(det.vehicle)
            return out
        if det.kind == DetectionKind.VEHICLE_LOST and det.vehicle:
            p.lost.add(det.vehicle)
        if phase in (Phase.REPAIRING, Phase.APPROVAL):
            self.queued.append(det)
            return [Queued(time=now, id=None, what=det.kind, vehicle=det.vehicle, detail=det.detail, queued=True)]
        if phase != Phase.EXECUTING:
            return []
        self.events += 1
        plan = self.course.plan
        diag = diagnose(plan, p, det)
        out = [
            Detected(
                time=now,
                id=self.events,
                what=det.kind,
                vehicle=det.vehicle,
                service=det.service,
                task=det.task,
                road=list(det.road) if det.road else None,
                detail=det.detail,
                event_class=diag.event_class,
                event=diag.event_name,
            )
        ]
        key = f"{diag.event_name}@{det.vehicle}"  # missions.repair.contingencies: per vehicle, then per event
        key = key if key in self.contingencies or diag.event_name is None else diag.event_name
        if diag.event_class == "identified" and key in self.contingencies:
            result = self.contingencies[key]
            stale = stale_contingency(result, plan.fleet.schedule, p.done, now)
            if not stale:
                out.append(Diagnosed.of(now, {"id": self.events, **diag.to_json()}))
                out.append(ContingencyAdopted(time=now, id=self.events, event=key))
                return out + self.adopt(
                    result.schedule,
                    result.mission,
                    result.changed_vehicles,
                    now,
                    why=f"contingency {diag.event_name}",
                    event=self.events,
                    failure=diag.failure,
                )
            out.append(ContingencyStale(time=now, id=self.events, event=key, why=stale))
        # unidentified (or no usable contingency): the generic reaction at once, then diagnosis and repair
        for v in diag.halted:
            self.stops.halted.add(v)
            out.append(SetMode(vehicle=v, mode=reaction(self.mission, v), why=f"reaction to event {self.events}"))
        out.append(Diagnosed.of(now, {"id": self.events, **diag.to_json()}))
        self.course.repair_requested(Pending(event=self.events, diagnosis=diag))
        state = self.state(now)
        out.append(RepairRequested.of(now, {"id": self.events, **state_json(state)}))
        out.append(RequestRepair(event=self.events, failure=diag.failure, state=state))
        return out

    def predicted(self, name: str, now: float) -> list[Action]:
        """A predicted event happened: take the branch the plan holds for it (no solving, no reaction)."""
        if name not in self.branches or self.course.phase != Phase.EXECUTING:
            return [OutcomeEvent(time=now, id=None, event=name, detail="no branch for this outcome in the plan")]
        self.events += 1
        schedule, mission = self.branches.pop(name)
        rec = OutcomeEvent(time=now, id=self.events, event=name, event_class="predicted")
        return [rec, *self.adopt(schedule, mission, None, now, why=f"branch {name}", event=self.events)]

    def replay_queued(self, now: float) -> list[Action]:
        """The events queued during a repair, once its plan is adopted. A lateness was measured against the
        old plan's times: the monitor checks the new plan's windows afresh, so only what still holds comes back."""
        out: list[Action] = []
        queued, self.queued = self.queued, []
        for det in queued:
            if det.kind != DetectionKind.LATE:
                out += self.detected(det, now)
        return out
