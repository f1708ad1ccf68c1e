"""The controller's phase table: every phase reachable, the ends final, an illegal step refused."""

from __future__ import annotations

import pytest

from gcs.execution.phase import TRANSITIONS, Phase, PhaseError, Step, after


def test_every_phase_is_reachable_from_executing_and_the_ends_are_final():
    seen, todo = {Phase.EXECUTING}, [Phase.EXECUTING]
    while todo:
        here = todo.pop()
        for (src, _), dst in TRANSITIONS.items():
            if src == here and dst not in seen:
                seen.add(dst)
                todo.append(dst)
    assert seen == set(Phase)
    assert not [k for k in TRANSITIONS if k[0] in (Phase.DONE, Phase.ABORTED)]


def test_a_step_the_table_does_not_allow_is_refused_by_name():
    assert after(Phase.REPAIRING, Step.REPAIRED) == Phase.APPROVAL
    with pytest.raises(PhaseError, match="'complete' from phase 'repairing'"):
        after(Phase.REPAIRING, Step.COMPLETE)
    with pytest.raises(PhaseError):
        after(Phase.DONE, Step.ADOPTED)
