"""Local plan repair (paper: "Replanning"): re-solve the smallest subtree of the team plan that holds the failure.

A failure hits tasks (the failed vehicle's, the failed service's, the late or failed task) and,
for a blocked road, the rovers' transits over it. The repair starts at the lowest node of the
hierarchical team plan whose subtree contains all of them, re-solves that node's unfinished
tasks with that node's vehicles (minus the failed vehicle) while everything else keeps its
entry, and climbs one level whenever that is infeasible or finds nothing in time; the whole team
comes last. After a success, `RepairPolicy` may also try the parents of a repair that lost much
against the plan (up to half the fleet), then borrow vehicles of other subteams, adopting a wider
plan only when it is clearly better; a repair still poor after that tries the whole team last. Semantics chosen here:

- tasks in `done` keep their entries; a running task the failure does not hit keeps its entry
  (it carries on); a running task the failure hits is restarted from `now` (any recipe, any
  vehicle of the scope): partial work is not credited;
- a scope vehicle starts from where it is at `now` (the execution state's position, else where
  the schedule puts it), through a temporary point `@name:now` added to the map when it is
  between points; a rover on a blocked road can only turn back;
- consumables: what is left is the declared amount less what was consumed (the state's
  `consumed`, else the recipes of done and running tasks) less what the fixed tasks still need;
- `battery_low`: the vehicle takes no further task that consumes anything it tracks;
- a vehicle whose tasks did not change and whose remaining route is still open keeps its plan
  exactly, legs included, so it is not re-uploaded; a lost vehicle is never in `changed_vehicles`.
"""

from __future__ import annotations

from dataclasses import replace

from missions.errors import PlanningError
from missions.model import Mission
from missions.net.hierarchy import TeamPlan
from missions.planner import PlannerConfig, objective_value
from missions.repair.attempt import attempt, quiet_config
from missions.repair.borrow import lender_team, nearest_lenders
from missions.repair.failure import Context, context_of, footprint, lowest_common, node_scope
from missions.repair.result import Outcome, RepairResult, result_of, unchanged
from missions.repair.values import ExecutionState, Failure, RepairPolicy
from missions.schedule import Schedule


def relative(worse: float, better: float) -> float:
    """How much worse `worse` is than `better`, relative to |better| (objectives are minimised)."""
    return (worse - better) / max(1.0, abs(better))


def repair(
    mission: Mission,
    schedule: Schedule,
    plan: TeamPlan,
    failure: Failure,
    state: ExecutionState,
    config: PlannerConfig | None = None,
    policy: RepairPolicy | None = None,
) -> RepairResult:
    """Repair as locally as possible: the lowest team-plan node holding the failure first, then its ancestors;
    after a success, wider scopes as `policy` says (default RepairPolicy(); PAPER climbs only on failure).

    Raises PlanningError when even the whole team cannot repair the plan.
    """
    team = plan
    policy = policy or RepairPolicy()
    ctx = context_of(mission, schedule, failure, state)
    quiet = quiet_config(config)
    leaves = footprint(ctx, team)
    if leaves == [] and not ctx.hit:
        return unchanged(ctx, team)
    lowest = team.root if leaves is None else lowest_common(team, leaves)
    chain = [lowest, *reversed(team.ancestors(lowest))]
    everyone = frozenset(ctx.repaired.vehicles) - {ctx.lost}
    attempts: list[tuple[str, str, float]] = []
    tried: set[tuple[frozenset[str], frozenset[str]]] = set()
    total = 0.0
    for i, nid in enumerate(chain):
        scope, crew = node_scope(ctx, team, nid, everyone)
        if (scope, crew) in tried or not crew:
            continue
        tried.add((scope, crew))
        status, outcome, secs = attempt(ctx, scope, crew, quiet, hint=ctx.schedule)
        total += secs
        attempts.append((nid, status, round(secs, 4)))
        if outcome is not None:
            first = total - secs + (outcome.schedule.stats.get("first_solution_seconds") or secs)
            adopted = (nid, scope, crew, outcome)
            adopted, widened, total = _widen(ctx, team, chain[i + 1 :], adopted, tried, everyone, quiet, policy, total)
            nid, scope, crew, outcome = adopted
            return result_of(
                outcome,
                level=team.node(nid).depth,
                node=nid,
                scope=scope,
                crew=crew,
                seconds=total,
                attempts=attempts,
                widened=widened,
                first=first,
            )
    tried_words = ", ".join(f"{n} {s}" for n, s, _ in attempts)
    raise PlanningError(
        f"no repair of mission '{mission.name}' for {failure.kind}, even with the whole team ({tried_words})",
        status=attempts[-1][1] if attempts else "infeasible",
    )


Adopted = tuple[str, frozenset[str], frozenset[str], Outcome]


def _widen(
    ctx: Context,
    team: TeamPlan,
    parents: list[str],
    adopted: Adopted,
    tried: set[tuple[frozenset[str], frozenset[str]]],
    everyone: frozenset[str],
    config: PlannerConfig,
    policy: RepairPolicy,
    total: float,
) -> tuple[Adopted, list[tuple[str, str, float, float | None, bool]], float]:
    """Re-solve the parents of a successful scope, warm-started from its plan, while its result is poor.

    The reference is the plan before the failure: a repair that loses little there cannot gain much
    from a wider scope, and is not worth the time nor the re-uploads.
    """
    widened: list[tuple[str, str, float, float | None, bool]] = []
    before = objective_value(ctx.mission, ctx.schedule.tasks, ctx.schedule.makespan)
    levels = 0
    for nid in parents:
        current = adopted[3].schedule.objective
        left = config.time_limit - total
        if levels >= policy.widen_levels or left <= 0 or relative(current, before) <= policy.widen_if_worse:
            break
        scope, crew = node_scope(ctx, team, nid, everyone)
        if len(crew) > policy.widen_max_share * len(everyone):
            break  # the parents are wider still
        if (scope, crew) in tried or not crew:
            continue
        tried.add((scope, crew))
        levels += 1
        # released anchors: at the root nothing stays fixed, and the planner keeps its lazy travel pairs
        adopted, secs = _try_wider(ctx, nid, scope, crew, True, adopted, config, policy, left, widened)
        total += secs
    lenders = nearest_lenders(ctx, adopted[1], everyone - adopted[2], policy.borrow)
    nid, base_scope, base_crew = adopted[0], adopted[1], adopted[2]
    # the lenders alone, their tasks fixed; then with their subteams' tasks, everyone free to swap
    teams = [lender_team(ctx, team, nid, v, everyone) for v in sorted(lenders)]
    steps = [
        (base_scope, base_crew | lenders, False),
        (base_scope.union(*(t for t, _ in teams)), base_crew.union(lenders, *(c for _, c in teams)), True),
    ]
    if not policy.borrow_teams:
        steps = steps[:1]
    for scope, crew, release in steps if lenders else ():
        current = adopted[3].schedule.objective
        left = config.time_limit - total
        if (
            left <= 0
            or relative(current, before) <= policy.widen_if_worse
            or (scope, crew) in tried
            or len(crew) > policy.widen_max_share * len(everyone)
        ):
            break
        tried.add((scope, crew))
        adopted, secs = _try_wider(ctx, nid, scope, crew, release, adopted, config, policy, left, widened)
        total += secs
    adopted, total = _whole_team_last(ctx, team, adopted, tried, everyone, before, config, policy, total, widened)
    return adopted, widened, total


def _whole_team_last(
    ctx: Context,
    team: TeamPlan,
    adopted: Adopted,
    tried: set[tuple[frozenset[str], frozenset[str]]],
    everyone: frozenset[str],
    before: float,
    config: PlannerConfig,
    policy: RepairPolicy,
    total: float,
    widened: list[tuple[str, str, float, float | None, bool]],
) -> tuple[Adopted, float]:
    """A repair still poor after every bounded widening: the whole team, warm-started from it, in the time left.

    The subtrees and lenders tried so far are bounded to keep the repair local; when they still
    lose more than `whole_team_if_worse` against the plan before the failure, the failure is too
    large for them (generated 100 tasks, a copter lost: 262 with the lenders' subteams, 252.5 with the whole team).
    """
    current = adopted[3].schedule.objective
    left = config.time_limit - total
    scope, crew = node_scope(ctx, team, team.root, everyone)
    if (
        policy.whole_team_if_worse is None
        or left <= 0
        or relative(current, before) <= policy.whole_team_if_worse
        or (scope, crew) in tried
    ):
        return adopted, total
    tried.add((scope, crew))
    wide = replace(policy, widen_time_limit=left)
    adopted, secs = _try_wider(ctx, team.root, scope, crew, True, adopted, config, wide, left, widened)
    return adopted, total + secs


def _try_wider(
    ctx: Context,
    nid: str,
    scope: frozenset[str],
    crew: frozenset[str],
    release: bool,
    adopted: Adopted,
    config: PlannerConfig,
    policy: RepairPolicy,
    left: float,
    widened: list[tuple[str, str, float, float | None, bool]],
) -> tuple[Adopted, float]:
    """One wider scope, warm-started from the adopted plan; adopted in turn only if clearly better."""
    current = adopted[3].schedule.objective
    limited = replace(config, time_limit=min(policy.widen_time_limit, left))
    status, outcome, secs = attempt(ctx, scope, crew, limited, hint=adopted[3].schedule, release=release)
    better = outcome is not None and relative(current, outcome.schedule.objective) > policy.adopt_if_better
    widened.append((nid, status, round(secs, 4), None if outcome is None else outcome.schedule.objective, better))
    return ((nid, scope, crew, outcome) if outcome is not None and better else adopted), secs
