"""The result of a repair: the solved sub-plan merged into the whole schedule, what changed, and the RepairResult."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, replace

from missions.model import Mission
from missions.net.hierarchy import TeamPlan
from missions.planner import objective_value
from missions.repair.failure import Context
from missions.repair.subproblem import EPS, Where
from missions.schedule import Schedule, ScheduledTask, TravelLeg


@dataclass(frozen=True, kw_only=True)
class RepairResult:
    schedule: Schedule  # the whole new schedule; executed tasks unchanged, times are mission time
    mission: Mission  # the mission as repaired against (failed service removed, road blocked, ...)
    level: int  # depth of the team-plan node solved (0 = whole team); -1 from scratch
    node: str  # team-plan node id repaired ("" from scratch)
    scope_tasks: tuple[str, ...]
    scope_vehicles: tuple[str, ...]
    changed_tasks: tuple[str, ...]  # tasks whose recipe, vehicles or times changed
    changed_vehicles: tuple[str, ...]  # vehicles whose own plan changed (they are the only ones re-uploaded)
    dropped: tuple[str, ...]  # optional tasks dropped by the repair
    seconds: float  # solve time, all attempts (widening included)
    attempts: tuple[tuple[str, str, float], ...]  # (node id, status, seconds) climbing the hierarchy
    # (node id, status, seconds, objective or None, adopted) for each wider scope tried after a success
    widened: tuple[tuple[str, str, float, float | None, bool], ...] = ()
    first_seconds: float | None = None  # when the first plan was there (all attempts before it included)


@dataclass(frozen=True, kw_only=True)
class Outcome:
    schedule: Schedule
    mission: Mission
    changed_tasks: tuple[str, ...]
    changed_vehicles: tuple[str, ...]
    dropped: tuple[str, ...]


def _own(tasks: Mapping[str, ScheduledTask], v: str) -> tuple:
    return tuple(
        sorted(
            (t.task, t.recipe, t.start, t.end, tuple(sorted(t.agents[v].items())))
            for t in tasks.values()
            if v in t.agents
        )
    )


def _leg_key(legs: list[TravelLeg]) -> tuple:
    return tuple((leg.origin, leg.to, leg.start, leg.end, leg.path) for leg in legs)


def _entry_key(t: ScheduledTask | None) -> tuple | None:
    if t is None:
        return None
    return (t.recipe, t.start, t.end, tuple(sorted((v, tuple(sorted(u.items()))) for v, u in t.agents.items())))


def past_legs(legs: list[TravelLeg], where: Where, point: str | None, now: float) -> list[TravelLeg]:
    """The legs a vehicle has driven by `now`, the one it is on cut where it is."""
    started = [leg for leg in legs if leg.start < now - EPS]
    if where.segment is not None:
        assert point is not None  # a vehicle between two points is given a point of its own
        a, b = where.segment
        for i in range(len(started) - 1, -1, -1):
            path = started[i].path
            for j in range(len(path) - 1):
                if (path[j], path[j + 1]) == (a, b):
                    cut = replace(started[i], to=point, end=max(started[i].start, now), path=(*path[: j + 1], point))
                    return [*started[:i], cut]
        return [leg for leg in started if leg.end <= now + EPS]
    out = [leg for leg in started if leg.end <= now + EPS]
    for leg in started:
        if leg.end > now + EPS and where.point in leg.path[1:]:
            j = leg.path.index(where.point, 1)
            out.append(replace(leg, to=where.point, end=now, path=leg.path[: j + 1]))
    return out


def merge(
    ctx: Context,
    mission: Mission,
    scope: frozenset[str],
    crew: frozenset[str],
    solved: Schedule,
    located: Mapping[str, tuple[Where, str | None]],
    seconds: float,
) -> Outcome:
    old = dict(ctx.entries)
    new = {n: t for n, t in old.items() if n not in scope}
    new.update({t.task: t for t in solved.tasks if t.task in scope})
    closed = {frozenset(x) for x in mission.map.blocked}
    now = ctx.state.now
    legs_by: dict[str, list[TravelLeg]] = {}
    for leg in ctx.schedule.travel:
        legs_by.setdefault(leg.agent, []).append(leg)
    travel: list[TravelLeg] = []
    changed_vehicles = []
    for v in ctx.repaired.vehicles:
        mine = sorted(legs_by.get(v, []), key=lambda leg: leg.start)
        if v == ctx.lost:
            travel += [leg for leg in mine if leg.start < now - EPS]
            continue
        if v not in crew:
            travel += mine
            continue
        open_route = all(
            frozenset(p) not in closed
            for leg in mine
            if leg.end > now + EPS
            for p in zip(leg.path, leg.path[1:], strict=False)
        )
        if _own(old, v) == _own(new, v) and open_route:
            travel += mine
            continue
        where, point = located[v]
        redone = past_legs(mine, where, point, now) + [leg for leg in solved.travel if leg.agent == v]
        travel += redone
        if _own(old, v) != _own(new, v) or _leg_key(mine) != _leg_key(redone):
            changed_vehicles.append(v)
    tasks = sorted(new.values(), key=lambda t: (t.start, t.end, t.task))
    makespan = max((t.end for t in tasks), default=0.0)
    dropped = tuple(sorted(set(ctx.mission.tasks) - set(new)))
    changed_tasks = tuple(sorted(n for n in set(old) | set(new) if _entry_key(old.get(n)) != _entry_key(new.get(n))))
    schedule = Schedule(
        mission=ctx.schedule.mission,
        status=solved.status if scope >= ctx.resolvable else "feasible",
        objective=objective_value(mission, tasks, makespan),
        makespan=makespan,
        solve_seconds=seconds,
        tasks=tuple(tasks),
        dropped=dropped,
        travel=tuple(sorted(travel, key=lambda leg: (leg.start, leg.agent))),
        stats={
            "repaired_at": now,
            "sub_objective": solved.objective,
            "first_solution_seconds": solved.stats.get("first_solution_seconds"),
        },
    )
    newly = tuple(sorted(set(dropped) - set(ctx.schedule.dropped) - set(ctx.state.done)))
    return Outcome(
        schedule=schedule,
        mission=mission,
        changed_tasks=changed_tasks,
        changed_vehicles=tuple(sorted(changed_vehicles)),
        dropped=newly,
    )


def result_of(
    outcome: Outcome,
    *,
    level: int,
    node: str,
    scope: frozenset[str],
    crew: frozenset[str],
    seconds: float,
    attempts: list[tuple[str, str, float]],
    widened: list[tuple[str, str, float, float | None, bool]] | None = None,
    first: float | None = None,
) -> RepairResult:
    schedule = replace(outcome.schedule, solve_seconds=seconds)
    return RepairResult(
        schedule=schedule,
        mission=outcome.mission,
        level=level,
        node=node,
        scope_tasks=tuple(sorted(scope)),
        scope_vehicles=tuple(sorted(crew)),
        changed_tasks=outcome.changed_tasks,
        changed_vehicles=outcome.changed_vehicles,
        dropped=outcome.dropped,
        seconds=seconds,
        attempts=tuple(attempts),
        widened=tuple(widened or ()),
        first_seconds=seconds if first is None else min(first, seconds),
    )


def unchanged(ctx: Context, team: TeamPlan) -> RepairResult:
    """Nothing of the plan is hit: the schedule stands as it is."""
    v = ctx.failure.vehicle
    node, level = team.root, 0
    if v is not None:
        now = ctx.state.now
        here = [
            n for n in team.leaves() if v in (p := team.node(n)).agents and p.start <= now + EPS and now < p.end - EPS
        ]
        if here:
            node, level = here[0], team.node(here[0]).depth
    return RepairResult(
        schedule=ctx.schedule,
        mission=ctx.repaired,
        level=level,
        node=node,
        scope_tasks=(),
        scope_vehicles=(),
        changed_tasks=(),
        changed_vehicles=(),
        dropped=(),
        seconds=0.0,
        attempts=(),
    )
