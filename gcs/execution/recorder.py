"""Records out: each to the journal first, then said (`emit`: stdout, the console), so that a crash never
loses what was shown; and the controller's state saved after the records a resume starts from."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import asdict

from gcs.execution import resume
from gcs.execution.controller import Controller
from gcs.execution.journal import Journal
from gcs.execution.records import (
    Aborted,
    ApprovalNeeded,
    EventRecord,
    Fired,
    JournalStopped,
    OperatorCommand,
    PlanRecord,
    RepairRequested,
    RunFinished,
)
from gcs.execution.signals import Action, Finished, Record, RequestRepair, VehicleAction

# the records after which the controller's state is saved for a resume
SAVED_AFTER = (Fired, PlanRecord, EventRecord, RepairRequested, ApprovalNeeded, OperatorCommand, Aborted)


class Recorder:
    """The run's record port. It owns whether the journal is written yet (once the run has begun or resumed
    it) and the controller's `finished` record, held back until the run has made the fleet safe; its ports:
    `emit`, the journal (or None) and the `controller` whose plan and state it journals."""

    def __init__(
        self,
        emit: Callable[[Record], None],
        journal: Journal | None,
        controller: Callable[[], Controller | None],
        ended: Callable[[float], None] = lambda t: None,
    ) -> None:
        """`ended(time)` is told when the controller's finished record comes (the run's clock stops there)."""
        self.emit, self.journal, self.controller, self.ended = emit, journal, controller, ended
        self.journaling = False
        self.final: RunFinished | None = None
        self.said_stopped = False  # whether the journal's stop was said (once)

    def record(self, r: Record) -> None:
        self._journal(r)
        self._say_stopped(r.time)
        self.emit(r)

    def take(self, actions: Sequence[Action]) -> list[VehicleAction | RequestRepair | Finished]:
        """Journal and say the records among `actions` (the controller's finished record is kept for the
        end); returns the others, in order."""
        for a in actions:
            if isinstance(a, RunFinished) and self.final is None:
                self.final = a
                self.ended(a.time)
        records = [a for a in actions if isinstance(a, Record) and not isinstance(a, RunFinished)]
        for r in records:
            self._journal(r)
        if any(isinstance(r, SAVED_AFTER) for r in records):
            self.save_state()
        if records:
            self._say_stopped(records[0].time)
        for r in records:
            self.emit(r)
        return [a for a in actions if not isinstance(a, Record)]

    def _journal(self, r: Record) -> None:
        if self.journal is None or not self.journaling:
            return
        ctrl = self.controller()
        if isinstance(r, Fired):
            self.journal.firing(r.version, r.transition, r.time)
        elif isinstance(r, PlanRecord) and ctrl is not None:
            self.journal.plan(
                ctrl.plan.version,
                r.time,
                r.why,
                ctrl.plan.fleet.schedule,
                [{k: v for k, v in asdict(f).items() if v is not None} for f in ctrl.failures],
                dict(ctrl.plan.digests),
            )
            self.save_state()
        self.journal.record(r)

    def _say_stopped(self, now: float) -> None:
        """The journal's stop as a record, once, before the record whose write found it (or the next one)."""
        j = self.journal
        if j is None or j.stopped is None or self.said_stopped:
            return
        self.said_stopped = True
        self.emit(
            JournalStopped(
                time=now,
                path=str(j.path),
                error=j.stopped,
                detail="the run carries on without its journal: nothing more is written, and a --resume "
                "after a crash would start from the last state written",
            )
        )

    def save_state(self) -> None:
        ctrl = self.controller()
        if self.journal is not None and ctrl is not None:
            self.journal.save_state(resume.saved_state(ctrl))
