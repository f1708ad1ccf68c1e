"""The controller's phase and every move between phases, in one table (as h11 keeps its states).

A `Phase` is a `str`, so records and tests compare it with plain strings ("done", "repairing").
"""

from __future__ import annotations

from enum import StrEnum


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
