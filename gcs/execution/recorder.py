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
    OperatorCommand,
    PhotoRecord,
    PlanRecord,
    RepairRequested,
    RunFinished,
)
from gcs.execution.signals import Action, Record

# the records after which the controller's state is saved for a resume (a photo: its task may be done by it)
SAVED_AFTER = (Fired, PlanRecord, EventRecord, RepairRequested, ApprovalNeeded, OperatorCommand, Aborted, PhotoRecord)


class Recorder:
    """The run's record port. It owns whether the journal is written yet (once the run has begun or resumed
    it) and the controller's `finished` record, held back until the run has made the fleet safe; its ports:
    `emit`, the journal (or None) and the `controller` whose plan and state it journals."""

    def __init__(
        self, emit: Callable[[Record], None], journal: Journal | None, controller: Callable[[], Controller | None]
    ) -> None:
        self.emit, self.journal, self.controller = emit, journal, controller
        self.journaling = False
        self.final: RunFinished | None = None

    def record(self, r: Record) -> None:
        self._journal(r)
        self.emit(r)

    def take(self, actions: Sequence[Action]) -> list[Action]:
        """Journal and say the records among `actions` (the controller's finished record is kept for the
        end); returns the others, in order."""
        for a in actions:
            if isinstance(a, RunFinished) and self.final is None:
                self.final = a
        records = [a for a in actions if isinstance(a, Record) and not isinstance(a, RunFinished)]
        for r in records:
            self._journal(r)
        if any(isinstance(r, SAVED_AFTER) for r in records):
            self.save_state()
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

    def save_state(self) -> None:
        ctrl = self.controller()
        if self.journal is not None and ctrl is not None:
            self.journal.save_state(resume.saved_state(ctrl))
