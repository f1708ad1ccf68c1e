"""Minimal perturbation: the planner keeps a reference plan's staffing and times when departing is dear."""

from __future__ import annotations

from missions.benchmarks.repair_cases import generate
from missions.planner import Perturbation, PlannerConfig, plan


def _staff(schedule):
    return {t.task: set(t.agents) for t in schedule.tasks}


def test_dear_changes_keep_the_reference_and_free_ones_do_not_have_to():
    case = generate(10, 1)
    config = PlannerConfig(time_limit=5.0, workers=1, seed=0, explain=False)
    free = plan(case.mission, config, hint=case.witness)
    # the plain optimum departs from the witness (a one-task-after-the-other plan)
    assert _staff(free) != _staff(case.witness) or free.makespan < case.witness.makespan
    kept = plan(
        case.mission,
        PlannerConfig(
            time_limit=5.0,
            workers=1,
            seed=0,
            explain=False,
            perturbation=Perturbation(reference=case.witness, per_change=1000.0, per_second=10.0),
        ),
        hint=case.witness,
    )
    assert _staff(kept) == _staff(case.witness)
    assert {t.task: t.start for t in kept.tasks} == {t.task: t.start for t in case.witness.tasks}
    # the reported objective is the mission's, the perturbation terms aside
    assert kept.objective >= free.objective
