"""The baselines a local repair is measured against: from scratch, and warm-started with minimal perturbation."""

from __future__ import annotations

from dataclasses import replace

from missions.errors import PlanningError
from missions.model import Mission
from missions.planner import Perturbation, PlannerConfig
from missions.repair.attempt import attempt, quiet_config
from missions.repair.failure import context_of
from missions.repair.result import RepairResult, result_of
from missions.repair.values import ExecutionState, Failure
from missions.schedule import Schedule


def replan_from_scratch(
    mission: Mission, schedule: Schedule, failure: Failure, state: ExecutionState, config: PlannerConfig | None = None
) -> RepairResult:
    """The baseline: every unfinished task re-solved with every vehicle, no hint; executed and carrying-on tasks kept."""
    ctx = context_of(mission, schedule, failure, state)
    scope, crew = ctx.resolvable, frozenset(ctx.repaired.vehicles) - {ctx.lost}
    status, outcome, secs = attempt(ctx, scope, crew, quiet_config(config), hint=None, release=True)
    if outcome is None:
        raise PlanningError(
            f"no plan for the rest of mission '{mission.name}' after {failure.kind} (solver status {status})",
            status=status,
        )
    return result_of(
        outcome,
        level=-1,
        node="",
        scope=scope,
        crew=crew,
        seconds=secs,
        attempts=[("", status, secs)],
        first=outcome.schedule.stats.get("first_solution_seconds"),
    )


def replan_warm(
    mission: Mission,
    schedule: Schedule,
    failure: Failure,
    state: ExecutionState,
    config: PlannerConfig | None = None,
    *,
    per_change: float = 1.0,
    per_second: float = 0.01,
) -> RepairResult:
    """The strong rival: the whole team re-solves every unfinished task, warm-started from the current plan,
    minimising the objective plus the distance to that plan (`Perturbation`); level 0."""
    ctx = context_of(mission, schedule, failure, state)
    scope, crew = ctx.resolvable, frozenset(ctx.repaired.vehicles) - {ctx.lost}
    near = replace(
        quiet_config(config),
        perturbation=Perturbation(reference=schedule, per_change=per_change, per_second=per_second),
    )
    status, outcome, secs = attempt(ctx, scope, crew, near, hint=schedule, release=True)
    if outcome is None:
        raise PlanningError(
            f"no warm-started replan of mission '{mission.name}' after {failure.kind} (solver status {status})",
            status=status,
        )
    return result_of(
        outcome,
        level=0,
        node="",
        scope=scope,
        crew=crew,
        seconds=secs,
        attempts=[("", status, secs)],
        first=outcome.schedule.stats.get("first_solution_seconds"),
    )
