"""The controller's reaction to an event (paper, figure 10): a prepared contingency when one is identified and
still fits, else the generic reaction at once, diagnosis and a repair request; a predicted event takes its branch."""

from __future__ import annotations

from gcs.execution.adjust import reaction, stale_contingency
from gcs.execution.diagnosis import diagnose
from gcs.execution.monitor import Detection
from gcs.execution.operator import ABORT_MODE
from gcs.execution.phase import Phase, Step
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
from gcs.execution.repairing import Pending
from gcs.execution.resume import state_json
from gcs.execution.signals import Action, RequestRepair, SetMode


class Reactions:
    """Mixed into Controller: events in, reaction and repair request out."""

    def _detected(self, det: Detection, now: float) -> list[Action]:
        p = self.progress
        if det.kind == "vehicle_back":
            out: list[Action] = [Notice(time=now, id=None, what="vehicle_back", vehicle=det.vehicle, detail=det.detail)]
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
            return [Queued(time=now, id=None, what=det.kind, vehicle=det.vehicle, detail=det.detail, queued=True)]
        if self.phase != Phase.EXECUTING:
            return []
        self.events += 1
        diag = diagnose(self.plan, p, det)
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
        key = key if key in self.contingencies else diag.event_name
        if diag.event_class == "identified" and key in self.contingencies:
            result = self.contingencies[key]
            stale = stale_contingency(result, self.plan.fleet.schedule, self.progress.done, now)
            if not stale:
                out.append(Diagnosed.of(now, {"id": self.events, **diag.to_json()}))
                out.append(ContingencyAdopted(time=now, id=self.events, event=key))
                self.failures.append(diag.failure)
                return out + self.adopt(
                    result.schedule,
                    result.mission,
                    result.changed_vehicles,
                    now,
                    why=f"contingency {diag.event_name}",
                    event=self.events,
                )
            out.append(ContingencyStale(time=now, id=self.events, event=key, why=stale))
        # unidentified (or no usable contingency): the generic reaction at once, then diagnosis and repair
        for v in diag.halted:
            self.halted.add(v)
            out.append(SetMode(vehicle=v, mode=reaction(self.mission, v), why=f"reaction to event {self.events}"))
        out.append(Diagnosed.of(now, {"id": self.events, **diag.to_json()}))
        self.move(Step.EVENT)
        self.pending = Pending(event=self.events, diagnosis=diag)
        state = self.execution_state(now)
        out.append(RepairRequested.of(now, {"id": self.events, **state_json(state)}))
        out.append(RequestRepair(event=self.events, failure=diag.failure, state=state))
        return out

    def _predicted(self, name: str, now: float) -> list[Action]:
        """A predicted event happened: take the branch the plan holds for it (no solving, no reaction)."""
        if name not in self.branches or self.phase != Phase.EXECUTING:
            return [OutcomeEvent(time=now, id=None, event=name, detail="no branch for this outcome in the plan")]
        self.events += 1
        schedule, mission = self.branches.pop(name)
        rec = OutcomeEvent(time=now, id=self.events, event=name, event_class="predicted")
        return [rec, *self.adopt(schedule, mission, None, now, why=f"branch {name}", event=self.events)]
