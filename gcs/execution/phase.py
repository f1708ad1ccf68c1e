"""The controller's phase and every move between phases, in one table (as h11 keeps its states), and the
`Course` that holds the phase with the plan version and the pending repair: every write of the three is here.

A `Phase` is a `str`, so records and tests compare it with plain strings ("done", "repairing").
"""

from __future__ import annotations

from dataclasses import replace
from enum import StrEnum
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from gcs.execution.active import ActivePlan
    from gcs.execution.repairing import Pending, RepairResult


class Phase(StrEnum):
    EXECUTING = "executing"  # the plan net runs; an event is diagnosed and reacted to
    REPAIRING = "repairing"  # a repair has been requested; new events are queued
    APPROVAL = "approval"  # a repair came back and waits for the operator
    DONE = "done"  # every vehicle finished its items
    ABORTED = "aborted"  # every vehicle aborted or lost, or the repair gave up


class Step(StrEnum):
    """What moves the controller from one phase to another."""

    EVENT = "event"  # an event needs a repair
    REPAIRED = "repaired"  # a repair came back and needs the operator's approval
    ADOPTED = "adopted"  # a new plan version was adopted (repair, contingency, branch, replan)
    REJECTED = "rejected"  # the operator refused the repair
    COMPLETE = "complete"  # every vehicle is at the end of its items
    ABORT = "abort"  # nobody is left in the mission
    GIVE_UP = "give_up"  # the repair failed twice


E, R, A, D, X = Phase.EXECUTING, Phase.REPAIRING, Phase.APPROVAL, Phase.DONE, Phase.ABORTED

TRANSITIONS: dict[tuple[Phase, Step], Phase] = {
    (E, Step.EVENT): R,
    (E, Step.ADOPTED): E,  # a contingency, a predicted branch or the operator's replan
    (E, Step.COMPLETE): D,
    (E, Step.ABORT): X,
    (R, Step.REPAIRED): A,
    (A, Step.REPAIRED): A,  # an approval that came late: the repair solved again from where the fleet is
    (R, Step.ADOPTED): E,
    (R, Step.GIVE_UP): X,
    (R, Step.ABORT): X,
    (A, Step.ADOPTED): E,
    (A, Step.REJECTED): E,
    (A, Step.ABORT): X,
}


class PhaseError(RuntimeError):
    """A step the table does not allow from the current phase: a bug in the controller, not bad input."""


def after(phase: Phase, step: Step) -> Phase:
    """The phase `step` leads to from `phase`; PhaseError when the table has no such move."""
    try:
        return TRANSITIONS[phase, step]
    except KeyError:
        raise PhaseError(f"no move {step.value!r} from phase {phase.value!r}") from None


class Course:
    """The controller's phase, the plan version it executes and the repair it waits for (as h11's
    ConnectionState holds a connection's states): the parts of the controller read them and ask for
    changes by name; each change takes one step of the table."""

    def __init__(self, plan: ActivePlan) -> None:
        self._phase = Phase.EXECUTING
        self._plan = plan
        self._pending: Pending | None = None

    @property
    def phase(self) -> Phase:
        return self._phase

    @property
    def plan(self) -> ActivePlan:
        return self._plan

    @property
    def pending(self) -> Pending | None:
        return self._pending

    @property
    def ended(self) -> bool:
        return self._phase in (Phase.DONE, Phase.ABORTED)

    def _move(self, step: Step) -> None:
        self._phase = after(self._phase, step)

    def repair_requested(self, pending: Pending) -> None:
        """An event needs a repair: `pending` until it comes back."""
        self._move(Step.EVENT)
        self._pending = pending

    def repair_back(self, result: RepairResult, *, approve: bool) -> None:
        """The pending repair came back; with `approve` it waits for the operator."""
        assert self._pending is not None, "a repair came back that nobody waits for"
        self._pending = replace(self._pending, result=result)
        if approve:
            self._move(Step.REPAIRED)

    def from_scratch(self) -> None:
        """The local repair failed: the pending one is solved again from scratch."""
        assert self._pending is not None, "no repair to solve again"
        self._pending = replace(self._pending, scratch=True)

    def adopted(self, plan: ActivePlan) -> None:
        """A new plan version is executed (a repair, a contingency, a branch, the operator's replan)."""
        self._plan = plan
        self._pending = None
        self._move(Step.ADOPTED)

    def rejected(self) -> None:
        self._pending = None
        self._move(Step.REJECTED)

    def gave_up(self) -> None:
        """The repair failed from scratch too (before the abort, which then does not end the mission as
        "aborted")."""
        self._pending = None
        self._move(Step.GIVE_UP)

    def complete(self) -> None:
        self._move(Step.COMPLETE)

    def abort(self) -> None:
        self._move(Step.ABORT)
