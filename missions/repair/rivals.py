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
    return _whole_team(mission, schedule, failure, state, quiet_config(config), None, -1, "plan for the rest")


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
    near = replace(
        quiet_config(config),
        perturbation=Perturbation(reference=schedule, per_change=per_change, per_second=per_second),
    )
    return _whole_team(mission, schedule, failure, state, near, schedule, 0, "warm-started replan")


def _whole_team(
    mission: Mission,
    schedule: Schedule,
    failure: Failure,
    state: ExecutionState,
    config: PlannerConfig,
    hint: Schedule | None,
    level: int,
    what: str,
) -> RepairResult:
    """Every unfinished task re-solved by every vehicle left, every anchor released."""
    ctx = context_of(mission, schedule, failure, state)
    scope, crew = ctx.resolvable, frozenset(ctx.repaired.vehicles) - {ctx.lost}
    status, outcome, secs = attempt(ctx, scope, crew, config, hint=hint, release=True)
    if outcome is None:
        raise PlanningError(
            f"no {what} of mission '{mission.name}' after {failure.kind} (solver status {status})",
            status=status,
        )
    return result_of(
        outcome,
        level=level,
        node="",
        scope=scope,
        crew=crew,
        seconds=secs,
        attempts=[("", status, secs)],
        first=outcome.schedule.stats.get("first_solution_seconds"),
    )
