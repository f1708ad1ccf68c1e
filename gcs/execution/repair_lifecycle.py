"""The controller's repair lifecycle: a repair back, approved or rejected, failed (once more from scratch,
then everyone held)."""

from __future__ import annotations

from collections.abc import Callable, Iterable

from gcs.execution.adjust import Adopt, reaction
from gcs.execution.phase import Course, Phase
from gcs.execution.records import (
    ApprovalNeeded,
    Approved,
    Rejected,
    Repaired,
    RepairFailed,
    RepairIgnored,
    RunFinished,
)
from gcs.execution.repairing import ExecutionState, RepairResult
from gcs.execution.signals import Action, Finished, RequestRepair, RunStatus
from gcs.execution.stops import Stops


class RepairLifecycle:
    """The controller's part that takes repair results in and gives the adjustment out. It owns nothing but
    its rule (`approve`: the operator approves every repair); its ports: the course (phase, pending repair),
    the halted vehicles, `adopt` a plan, `abort` vehicles and the execution `state` a repair starts from."""

    def __init__(
        self,
        course: Course,
        stops: Stops,
        *,
        approve: bool,
        adopt: Adopt,
        abort: Callable[[Iterable[str] | None, float], list[Action]],
        state: Callable[[float], ExecutionState],
    ) -> None:
        self.course, self.stops = course, stops
        self.approve_each = approve
        self.adopt, self.abort, self.state = adopt, abort, state

    def repaired(self, event: int, result: RepairResult, now: float) -> list[Action]:
        """The repair for `event` came back: adopt it (or wait for approval). Ignored once the mission has
        ended meanwhile (the operator took every vehicle out of it)."""
        pend = self.course.pending
        if pend is None or pend.event != event or self.course.phase not in (Phase.REPAIRING, Phase.APPROVAL):
            return [RepairIgnored(time=now, id=event)]
        out: list[Action] = [
            Repaired(
                time=now,
                id=event,
                scratch=pend.scratch,
                level=result.level,
                node=result.node,
                scope_tasks=list(result.scope_tasks),
                scope_vehicles=list(result.scope_vehicles),
                changed_tasks=list(result.changed_tasks),
                changed_vehicles=list(result.changed_vehicles),
                dropped=list(result.dropped),
                seconds=round(result.seconds, 3),
                attempts=[list(a) for a in result.attempts],
                widened=[list(w) for w in result.widened],
            )
        ]
        self.course.repair_back(result, approve=self.approve_each)
        if self.approve_each:
            return [*out, ApprovalNeeded(time=now, id=event)]
        return out + self._accept(now)

    def approve(self, now: float) -> list[Action]:
        pend = self.course.pending
        if self.course.phase != Phase.APPROVAL or pend is None:
            return []
        return [Approved(time=now, id=pend.event), *self._accept(now)]

    def reject(self, now: float, *, abort: bool = False) -> list[Action]:
        """The operator refuses the repair: the halted vehicles keep holding in their reaction, out of the
        plan until the operator decides (hold, RTL, land, disarm, or a replan, which resumes them); with
        `abort` (nobody left to ask) they are aborted as before."""
        pend = self.course.pending
        if self.course.phase != Phase.APPROVAL or pend is None:
            return []
        event, halted = pend.event, sorted(self.stops.halted)
        self.course.rejected()
        mission = self.course.plan.fleet.mission
        out: list[Action] = [
            Rejected(
                time=now,
                id=event,
                holding=[] if abort else halted,
                modes={} if abort else {v: reaction(mission, v) for v in halted},
            )
        ]
        return [*out, *self.abort(halted, now)] if abort else out

    def _accept(self, now: float) -> list[Action]:
        pend = self.course.pending
        assert pend is not None and pend.result is not None, "accepting a repair that has not come back"
        result = pend.result
        return self.adopt(
            result.schedule,
            result.mission,
            result.changed_vehicles,
            now,
            why=f"repair of event {pend.event}",
            event=pend.event,
            failure=pend.diagnosis.failure,
        )

    def repair_failed(self, event: int, error: str, now: float) -> list[Action]:
        """Local repair failed: ask for a from-scratch replan once; then give up and hold everyone."""
        pend = self.course.pending
        if pend is None or pend.event != event or self.course.phase != Phase.REPAIRING:
            return []
        out: list[Action] = [RepairFailed(time=now, id=event, scratch=pend.scratch, error=error)]
        if not pend.scratch:
            self.course.from_scratch()
            return [*out, RequestRepair(event=event, failure=pend.diagnosis.failure, state=self.state(now))]
        self.course.gave_up()  # before the abort, so that it does not end the mission as "aborted"
        stop = self.abort(None, now)
        return [
            *out,
            *stop,
            RunFinished(time=now, status=RunStatus.FAILED, why=error),
            Finished(status=RunStatus.FAILED, why=error),
        ]
