"""Local plan repair (paper: "Replanning"): re-solve the smallest subtree of the team plan that holds the failure.

A failure hits tasks (the failed vehicle's, the failed service's, the late or failed task) and,
for a blocked road, the rovers' transits over it. The repair starts at the lowest node of the
hierarchical team plan whose subtree contains all of them, re-solves that node's unfinished
tasks with that node's vehicles (minus the failed vehicle) while everything else keeps its
entry, and climbs one level whenever that is infeasible or finds nothing in time; the whole team
comes last. After a success, `RepairPolicy` may also try the parents of a repair that lost much
against the plan (up to half the fleet), then borrow vehicles of other subteams, adopting a wider
plan only when it is clearly better. Semantics chosen here:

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

import math
import time
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from typing import Literal

from missions.errors import ElaiaError, PlanningError
from missions.model import Mission
from missions.net import ids
from missions.net.hierarchy import TeamPlan
from missions.planner import Perturbation, PlannerConfig, objective_value
from missions.planner import plan as solve
from missions.repair_scope import EPS, SubProblem, Where, add_point, back_off, build, locate
from missions.schedule import Schedule, ScheduledTask, TravelLeg

FailureKind = Literal["vehicle_lost", "service_lost", "late", "road_blocked", "battery_low", "task_failed"]
KINDS: tuple[str, ...] = ("vehicle_lost", "service_lost", "late", "road_blocked", "battery_low", "task_failed")


class RepairError(ElaiaError):
    """A repair request that does not fit the mission (unknown vehicle, task or road)."""

    title = "bad repair request"


@dataclass(frozen=True, kw_only=True)
class Failure:
    kind: FailureKind
    vehicle: str | None = None  # the vehicle in trouble
    service: str | None = None  # service_lost: the failed service (e.g. "cam_ir")
    task: str | None = None  # the task impacted directly (late, task_failed, service_lost during it)
    road: tuple[str, str] | None = None  # road_blocked: the closed road (two point names)


@dataclass(frozen=True, kw_only=True)
class ExecutionState:
    now: float  # mission time, seconds since start
    done: frozenset[str] = frozenset()
    running: frozenset[str] = frozenset()
    positions: Mapping[str, tuple[float, float]] = field(default_factory=dict)  # vehicle -> (east, north) m
    at_point: Mapping[str, str] = field(default_factory=dict)  # vehicle -> point name when at one
    consumed: Mapping[str, Mapping[str, float]] = field(default_factory=dict)  # vehicle -> consumable -> used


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
class RepairPolicy:
    """When a successful local repair also tries wider scopes (the paper climbs only on failure).

    After the lowest scope succeeds, if its objective is worse than the plan's before the failure by
    more than `widen_if_worse` (relative), the parent scope is re-solved, warm-started from the
    repaired plan, within `widen_time_limit` s; the wider plan is adopted only if it beats the
    adopted one by more than `adopt_if_better` (relative), so that locality wins ties. Up to
    `widen_levels` levels, and never past the planner's time limit in all. `widen_levels=0` is the
    paper's policy. A scope with more than `widen_max_share` of the fleet is not tried: that is a
    whole-team replan, which on 200 tasks spent the whole widening time building its model and found
    nothing better (generated 200 tasks, 60 vehicles: 6.6 s for no gain). Last, a repair still poor
    borrows up to `borrow` vehicles from other subteams (paper, example 4: a subteam asks the others
    for an agent): the nearest that offer a service the scope needs, their own tasks kept fixed;
    and if that is still poor, with the lenders' subteams, their tasks free to move as well
    (`borrow_teams`; generated 100 tasks, a copter lost: 332 alone, 332 with lenders, 262 with
    their subteams, 254 from scratch over the whole team).
    """

    widen_levels: int = 2
    widen_if_worse: float = 0.02
    adopt_if_better: float = 0.02
    widen_time_limit: float = 5.0
    widen_max_share: float = 0.5
    borrow: int = 3  # then, if still poor: the scope with up to this many vehicles lent by other subteams
    borrow_teams: bool = True  # and then with the lenders' subteams and their tasks as well


PAPER = RepairPolicy(widen_levels=0, borrow=0, borrow_teams=False)  # climb only when a scope finds no repair


def _relative(worse: float, better: float) -> float:
    """How much worse `worse` is than `better`, relative to |better| (objectives are minimised)."""
    return (worse - better) / max(1.0, abs(better))


# --- the failure on the mission -------------------------------------------------------------------


def _validate(mission: Mission, failure: Failure) -> None:
    if failure.kind not in KINDS:
        raise RepairError(f"unknown failure kind {failure.kind!r}; expected one of {', '.join(KINDS)}")
    if failure.vehicle is not None and failure.vehicle not in mission.vehicles:
        raise RepairError(f"failure names vehicle {failure.vehicle!r}, which mission {mission.name} does not list")
    if failure.task is not None and failure.task not in mission.tasks:
        raise RepairError(f"failure names task {failure.task!r}, which mission {mission.name} does not list")
    needs = {
        "vehicle_lost": "vehicle",
        "battery_low": "vehicle",
        "service_lost": "service",
        "late": "task",
        "task_failed": "task",
        "road_blocked": "road",
    }
    if getattr(failure, needs[failure.kind]) is None:
        raise RepairError(f"a {failure.kind} failure needs its {needs[failure.kind]}")
    if failure.road is not None:
        a, b = failure.road
        if not any({r.a, r.b} == {a, b} for r in mission.map.roads):
            raise RepairError(f"there is no road {a}-{b} in mission {mission.name}")


def apply_failure(mission: Mission, failure: Failure) -> Mission:
    """The mission as the rest of it has to be planned: a lost vehicle offers nothing, a failed service is gone,
    a blocked road is closed. The lost vehicle stays listed: executed tasks still name it."""
    _validate(mission, failure)
    if failure.kind == "vehicle_lost":
        v = mission.vehicles[failure.vehicle]
        return replace(mission, vehicles={**mission.vehicles, v.name: replace(v, services={})})
    if failure.kind == "service_lost":
        names = [failure.vehicle] if failure.vehicle else list(mission.vehicles)
        vehicles = dict(mission.vehicles)
        for n in names:
            vehicles[n] = replace(
                vehicles[n], services={s: u for s, u in vehicles[n].services.items() if s != failure.service}
            )
        return replace(mission, vehicles=vehicles)
    if failure.kind == "road_blocked":
        a, b = failure.road
        if any({x, y} == {a, b} for x, y in mission.map.blocked):
            return mission
        return replace(mission, map=replace(mission.map, blocked=(*mission.map.blocked, (a, b))))
    return mission


# --- what the failure hits -------------------------------------------------------------------------


@dataclass(frozen=True, kw_only=True)
class _Context:
    mission: Mission  # as given
    repaired: Mission  # apply_failure
    schedule: Schedule
    failure: Failure
    state: ExecutionState
    entries: Mapping[str, ScheduledTask]
    hit: frozenset[str]  # unfinished tasks whose entry the failure invalidates
    blocked_legs: tuple[TravelLeg, ...]  # remaining legs over a blocked road
    lost: str | None

    @property
    def fixed_running(self) -> frozenset[str]:
        return frozenset(self.state.running) - self.hit - frozenset(self.state.done)

    @property
    def resolvable(self) -> frozenset[str]:
        """Tasks a repair may re-solve: neither done nor carrying on."""
        return frozenset(self.mission.tasks) - frozenset(self.state.done) - self.fixed_running


def _consumes(mission: Mission, st: ScheduledTask) -> Mapping[str, float]:
    return mission.tasks[st.task].recipe(st.recipe).consumes


def _context(mission: Mission, schedule: Schedule, failure: Failure, state: ExecutionState) -> _Context:
    repaired = apply_failure(mission, failure)
    entries = {t.task: t for t in schedule.tasks}
    unknown = (set(state.done) | set(state.running)) - set(mission.tasks)
    if unknown:
        raise RepairError(f"execution state names tasks mission {mission.name} does not list: {sorted(unknown)}")
    unfinished = [t for t in schedule.tasks if t.task not in state.done]
    v = failure.vehicle
    hit: set[str] = set()
    if failure.kind == "vehicle_lost":
        hit = {t.task for t in unfinished if v in t.agents}
    elif failure.kind == "service_lost":
        hit = {
            t.task
            for t in unfinished
            if any(u.get(failure.service) for name, u in t.agents.items() if v is None or name == v)
        }
    elif failure.kind in ("late", "task_failed"):
        hit = {failure.task} if failure.task in entries and failure.task not in state.done else set()
    elif failure.kind == "battery_low":
        tracked = set(mission.vehicles[v].consumables)
        hit = {t.task for t in unfinished if v in t.agents and tracked & set(_consumes(mission, t))}
    # a task that should have begun and has not is as good as failed
    hit |= {t.task for t in unfinished if t.task not in state.running and t.start < state.now - EPS}
    blocked: list[TravelLeg] = []
    if failure.kind == "road_blocked":
        pair = set(failure.road)
        for leg in schedule.travel:
            if (
                leg.end > state.now + EPS
                and repaired.vehicles[leg.agent].kind == "rover"
                and any({a, b} == pair for a, b in zip(leg.path, leg.path[1:], strict=False))
            ):
                blocked.append(leg)
    return _Context(
        mission=mission,
        repaired=repaired,
        schedule=schedule,
        failure=failure,
        state=state,
        entries=entries,
        hit=frozenset(hit),
        blocked_legs=tuple(blocked),
        lost=v if failure.kind == "vehicle_lost" else None,
    )


def _footprint(ctx: _Context, team: TeamPlan) -> list[str] | None:
    """The team-plan leaves the failure touches; None when one of them is not in the team plan."""
    leaves: list[str] = []
    names = set(team.tree.nodes)
    for task in sorted(ctx.hit):
        if ids.place(task) not in names:
            return None
        leaves.append(ids.place(task))
    for leg in ctx.blocked_legs:
        transit = [
            n
            for n in team.leaves()
            if (p := team.node(n)).kind == "transit"
            and leg.agent in p.agents
            and p.start <= leg.start + EPS
            and p.end >= leg.end - EPS
        ]
        leaves += transit[:1]
        nxt = sorted(
            (
                t
                for t in ctx.schedule.tasks
                if leg.agent in t.agents and t.start >= leg.end - EPS and t.task in ctx.resolvable
            ),
            key=lambda t: t.start,
        )
        if nxt:
            if ids.place(nxt[0].task) not in names:
                return None
            leaves.append(ids.place(nxt[0].task))
        if not transit and not nxt:
            return None
    return leaves


def _lowest_common(team: TeamPlan, leaves: list[str]) -> str:
    chains = [(*team.ancestors(n), n) for n in leaves]
    common = team.root
    for level in zip(*chains, strict=False):
        if len(set(level)) != 1:
            break
        common = level[0]
    return common


# --- one attempt -----------------------------------------------------------------------------------


@dataclass(frozen=True, kw_only=True)
class _Outcome:
    schedule: Schedule
    mission: Mission
    changed_tasks: tuple[str, ...]
    changed_vehicles: tuple[str, ...]
    dropped: tuple[str, ...]


def _budget(ctx: _Context, v: str, scope: frozenset[str], kept: Mapping[str, ScheduledTask]) -> dict[str, float]:
    veh = ctx.repaired.vehicles[v]
    if ctx.failure.kind == "battery_low" and v == ctx.failure.vehicle:
        return {res: 0.0 for res in veh.consumables}
    state = ctx.state
    told = state.consumed.get(v, {})
    out = {}
    for res, amount in veh.consumables.items():
        if res in told:
            used = float(told[res])
            ahead = [t for t in kept.values() if t.task not in state.done]
        else:
            used = sum(
                _consumes(ctx.mission, t).get(res, 0.0)
                for t in ctx.schedule.tasks
                if v in t.agents and (t.task in state.done or t.task in state.running)
            )
            ahead = [t for t in kept.values() if t.task not in state.done and t.task not in state.running]
        used += sum(_consumes(ctx.mission, t).get(res, 0.0) for t in ahead if v in t.agents and t.task not in scope)
        out[res] = amount - used
    return out


def _whereabouts(ctx: _Context, v: str) -> tuple[Where, float]:
    """Where v is and from when the sub-problem may move it, on the planner's whole-second grid.

    The planner starts a vehicle at ceil(ready) and rounds travel up; from a fractional `now` that
    would lose up to a second per leg, or gain one against the real travel time. So the vehicle
    starts at the whole second before `now`, from where it was (or would have been) then.
    """
    state = ctx.state
    whole = float(math.floor(state.now))
    reported = v in state.at_point or v in state.positions
    where = locate(
        ctx.mission,
        ctx.schedule,
        v,
        state.now if reported else whole,
        at_point=state.at_point,
        positions=state.positions,
    )
    if not reported or where.point is not None or state.now == whole:
        return where, whole
    if where.segment is None:
        return where, state.now  # no way back to step along: the planner rounds the start up
    veh = ctx.mission.vehicles[v]
    return back_off(ctx.mission, where, (state.now - whole) * veh.speed, veh.kind), whole


def _start(
    ctx: _Context, v: str, where: Where, point: str | None, ready: float, kept: Mapping[str, ScheduledTask]
) -> tuple[str, float]:
    now = ctx.state.now
    running = [
        t
        for t in kept.values()
        if v in t.agents and t.task not in ctx.state.done and t.start < now - EPS and t.at is not None
    ]
    if running:
        first = min(running, key=lambda t: t.start)
        return first.at, min(ready, first.start)
    return (where.point if where.point is not None else point), ready


def _attempt(
    ctx: _Context,
    scope: frozenset[str],
    crew: frozenset[str],
    config: PlannerConfig,
    hint: Schedule | None,
    release: bool = False,
) -> tuple[str, _Outcome | None, float]:
    """Re-solve `scope` with `crew`, warm-started from `hint`'s entries for the scope (None: no hint)."""
    kept = {n: t for n, t in ctx.entries.items() if n not in scope}
    mission = ctx.repaired
    located: dict[str, tuple[Where, str | None]] = {}
    ready: dict[str, float] = {}
    for v in sorted(crew):
        where, ready[v] = _whereabouts(ctx, v)
        point = None
        if where.point is None:
            mission, point = add_point(mission, v, where, ctx.state.now)
        located[v] = (where, point)
    start = {v: _start(ctx, v, w, p, ready[v], kept) for v, (w, p) in located.items()}
    budget = {v: _budget(ctx, v, scope, kept) for v in crew}
    services = {v: mission.vehicles[v].services for v in crew}
    sub: SubProblem | None = build(
        mission,
        hint or ctx.schedule,
        scope_tasks=scope,
        scope_vehicles=crew,
        kept=kept,
        done=frozenset(ctx.state.done),
        now=ctx.state.now,
        start=start,
        budget=budget,
        services=services,
        release=release,
    )
    if sub is None:
        return "infeasible", None, 0.0
    started = time.perf_counter()
    try:
        solved = solve(sub.mission, config, boundary=sub.boundary, hint=sub.hint if hint is not None else None)
    except PlanningError as e:
        return e.status, None, time.perf_counter() - started
    seconds = time.perf_counter() - started
    return solved.status, _merge(ctx, mission, scope, crew, solved, located, seconds), seconds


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


def _merge(
    ctx: _Context,
    mission: Mission,
    scope: frozenset[str],
    crew: frozenset[str],
    solved: Schedule,
    located: Mapping[str, tuple[Where, str | None]],
    seconds: float,
) -> _Outcome:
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
    return _Outcome(
        schedule=schedule,
        mission=mission,
        changed_tasks=changed_tasks,
        changed_vehicles=tuple(sorted(changed_vehicles)),
        dropped=newly,
    )


def _result(
    outcome: _Outcome,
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


def _quiet(config: PlannerConfig | None) -> PlannerConfig:
    return replace(config or PlannerConfig(), explain=False, on_solution=None)


# --- the public entry points -----------------------------------------------------------------------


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
    ctx = _context(mission, schedule, failure, state)
    quiet = _quiet(config)
    leaves = _footprint(ctx, team)
    if leaves == [] and not ctx.hit:
        return _unchanged(ctx, team)
    lowest = team.root if leaves is None else _lowest_common(team, leaves)
    chain = [lowest, *reversed(team.ancestors(lowest))]
    everyone = frozenset(ctx.repaired.vehicles) - {ctx.lost}
    attempts: list[tuple[str, str, float]] = []
    tried: set[tuple[frozenset[str], frozenset[str]]] = set()
    total = 0.0
    for i, nid in enumerate(chain):
        scope, crew = _scope(ctx, team, nid, everyone)
        if (scope, crew) in tried or not crew:
            continue
        tried.add((scope, crew))
        status, outcome, secs = _attempt(ctx, scope, crew, quiet, hint=ctx.schedule)
        total += secs
        attempts.append((nid, status, round(secs, 4)))
        if outcome is not None:
            first = total - secs + (outcome.schedule.stats.get("first_solution_seconds") or secs)
            adopted = (nid, scope, crew, outcome)
            adopted, widened, total = _widen(ctx, team, chain[i + 1 :], adopted, tried, everyone, quiet, policy, total)
            nid, scope, crew, outcome = adopted
            return _result(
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


def _scope(ctx: _Context, team: TeamPlan, nid: str, everyone: frozenset[str]) -> tuple[frozenset[str], frozenset[str]]:
    """A team-plan node's unfinished tasks and its usable vehicles (the whole team at the root)."""
    if nid == team.root:
        return ctx.resolvable, everyone
    under = {team.node(n).task for n in team.walk(nid) if team.node(n).task and n == ids.place(team.node(n).task)}
    return frozenset(under) & ctx.resolvable, frozenset(team.node(nid).agents) & everyone


_Adopted = tuple[str, frozenset[str], frozenset[str], _Outcome]


def _widen(
    ctx: _Context,
    team: TeamPlan,
    parents: list[str],
    adopted: _Adopted,
    tried: set[tuple[frozenset[str], frozenset[str]]],
    everyone: frozenset[str],
    config: PlannerConfig,
    policy: RepairPolicy,
    total: float,
) -> tuple[_Adopted, list[tuple[str, str, float, float | None, bool]], float]:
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
        if levels >= policy.widen_levels or left <= 0 or _relative(current, before) <= policy.widen_if_worse:
            break
        scope, crew = _scope(ctx, team, nid, everyone)
        if len(crew) > policy.widen_max_share * len(everyone):
            break  # the parents are wider still
        if (scope, crew) in tried or not crew:
            continue
        tried.add((scope, crew))
        levels += 1
        # released anchors: at the root nothing stays fixed, and the planner keeps its lazy travel pairs
        adopted, secs = _try_wider(ctx, nid, scope, crew, True, adopted, config, policy, left, widened)
        total += secs
    lenders = _lenders(ctx, adopted[1], everyone - adopted[2], policy.borrow)
    nid, base_scope, base_crew = adopted[0], adopted[1], adopted[2]
    # the lenders alone, their tasks fixed; then with their subteams' tasks, everyone free to swap
    teams = [_lender_team(ctx, team, nid, v, everyone) for v in sorted(lenders)]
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
            or _relative(current, before) <= policy.widen_if_worse
            or (scope, crew) in tried
            or len(crew) > policy.widen_max_share * len(everyone)
        ):
            break
        tried.add((scope, crew))
        adopted, secs = _try_wider(ctx, nid, scope, crew, release, adopted, config, policy, left, widened)
        total += secs
    return adopted, widened, total


def _try_wider(
    ctx: _Context,
    nid: str,
    scope: frozenset[str],
    crew: frozenset[str],
    release: bool,
    adopted: _Adopted,
    config: PlannerConfig,
    policy: RepairPolicy,
    left: float,
    widened: list[tuple[str, str, float, float | None, bool]],
) -> tuple[_Adopted, float]:
    """One wider scope, warm-started from the adopted plan; adopted in turn only if clearly better."""
    current = adopted[3].schedule.objective
    limited = replace(config, time_limit=min(policy.widen_time_limit, left))
    status, outcome, secs = _attempt(ctx, scope, crew, limited, hint=adopted[3].schedule, release=release)
    better = outcome is not None and _relative(current, outcome.schedule.objective) > policy.adopt_if_better
    widened.append((nid, status, round(secs, 4), None if outcome is None else outcome.schedule.objective, better))
    return ((nid, scope, crew, outcome) if better else adopted), secs


def _lender_team(
    ctx: _Context, team: TeamPlan, nid: str, v: str, everyone: frozenset[str]
) -> tuple[frozenset[str], frozenset[str]]:
    """The smallest subtree beside nid's branch that holds vehicle v: its unfinished tasks and vehicles."""
    path = {*team.ancestors(nid), nid}
    for a in reversed(team.ancestors(nid)):
        for c in team.children(a):
            if c not in path and v in team.node(c).agents:
                return _scope(ctx, team, c, everyone)
    return frozenset(), frozenset({v})


def _lenders(ctx: _Context, scope: frozenset[str], others: frozenset[str], n: int) -> frozenset[str]:
    """Up to n vehicles of other subteams nearest to the scope's tasks, each offering a service one needs."""
    if n <= 0 or not scope:
        return frozenset()
    m = ctx.repaired
    needed = {s for t in scope for r in m.tasks[t].recipes for s in r.needs}
    sites = [m.map.points[m.tasks[t].at] for t in scope if m.tasks[t].at in m.map.points]
    ranked = []
    for v in sorted(others):
        if not needed & {s for s, u in m.vehicles[v].services.items() if u}:
            continue
        where = locate(
            ctx.mission, ctx.schedule, v, ctx.state.now, at_point=ctx.state.at_point, positions=ctx.state.positions
        )
        xy = m.map.points[where.point] if where.point is not None else where.xy
        ranked.append((min((math.dist(xy, p) for p in sites), default=0.0), v))
    return frozenset(v for _, v in sorted(ranked)[:n])


def replan_from_scratch(
    mission: Mission, schedule: Schedule, failure: Failure, state: ExecutionState, config: PlannerConfig | None = None
) -> RepairResult:
    """The baseline: every unfinished task re-solved with every vehicle, no hint; executed and carrying-on tasks kept."""
    ctx = _context(mission, schedule, failure, state)
    scope, crew = ctx.resolvable, frozenset(ctx.repaired.vehicles) - {ctx.lost}
    status, outcome, secs = _attempt(ctx, scope, crew, _quiet(config), hint=None, release=True)
    if outcome is None:
        raise PlanningError(
            f"no plan for the rest of mission '{mission.name}' after {failure.kind} (solver status {status})",
            status=status,
        )
    return _result(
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
    ctx = _context(mission, schedule, failure, state)
    scope, crew = ctx.resolvable, frozenset(ctx.repaired.vehicles) - {ctx.lost}
    near = replace(
        _quiet(config), perturbation=Perturbation(reference=schedule, per_change=per_change, per_second=per_second)
    )
    status, outcome, secs = _attempt(ctx, scope, crew, near, hint=schedule, release=True)
    if outcome is None:
        raise PlanningError(
            f"no warm-started replan of mission '{mission.name}' after {failure.kind} (solver status {status})",
            status=status,
        )
    return _result(
        outcome,
        level=0,
        node="",
        scope=scope,
        crew=crew,
        seconds=secs,
        attempts=[("", status, secs)],
        first=outcome.schedule.stats.get("first_solution_seconds"),
    )


def _unchanged(ctx: _Context, team: TeamPlan) -> RepairResult:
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


def state_at(schedule: Schedule, now: float) -> ExecutionState:
    """The execution state if everything went to plan until `now` (positions left to the schedule)."""
    done = frozenset(t.task for t in schedule.tasks if t.end <= now + EPS)
    running = frozenset(t.task for t in schedule.tasks if t.start <= now + EPS and t.task not in done)
    return ExecutionState(now=now, done=done, running=running)


def contingencies(
    mission: Mission, schedule: Schedule, plan: TeamPlan, config: PlannerConfig | None = None
) -> Mapping[str, RepairResult]:
    """A ready-to-instantiate repair per identified event, keyed `event@vehicle` (and `event` for the first hit).

    The event is assumed at the worst moment: the start of the first task it hits, so that every
    use of the lost service or vehicle from then on is exposed and the hit task restarts. An event
    that no repair survives has no entry (the controller falls back to the generic reaction).
    """
    out: dict[str, RepairResult] = {}
    for ev in mission.events:
        if ev.kind != "identified" or (ev.affects_service is None and ev.affects_vehicle is None):
            continue
        if ev.affects_service is not None:
            users = (
                [ev.affects_vehicle]
                if ev.affects_vehicle
                else sorted({v for t in schedule.tasks for v, u in t.agents.items() if u.get(ev.affects_service)})
            )
        else:
            users = [ev.affects_vehicle]
        firsts: list[tuple[float, str]] = []
        for v in users:
            if ev.affects_service is not None:
                failure = Failure(kind="service_lost", vehicle=v, service=ev.affects_service)
                uses = [t.start for t in schedule.tasks if t.agents.get(v, {}).get(ev.affects_service)]
            else:
                failure = Failure(kind="vehicle_lost", vehicle=v)
                uses = [t.start for t in schedule.tasks if v in t.agents]
            if not uses:
                continue
            moment = min(uses)
            try:
                out[f"{ev.name}@{v}"] = repair(mission, schedule, plan, failure, state_at(schedule, moment), config)
            except PlanningError:
                continue
            firsts.append((moment, v))
        if firsts:
            out[ev.name] = out[f"{ev.name}@{min(firsts)[1]}"]
    return out
