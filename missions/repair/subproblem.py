"""Building a repair sub-problem: where vehicles are, what stays fixed, and the sub-mission to re-solve.

A repair re-solves a set of scope tasks with a set of scope vehicles; everything else keeps its
entry. The sub-mission holds the scope tasks (windows tightened by their fixed neighbours'
times and latencies), stand-ins ("anchors") for the fixed tasks the scope vehicles still have to
do, the scope vehicles starting where they are at `now` with what is left of their consumables,
and the goals with every fixed task replaced by its outcome.
"""

from __future__ import annotations

import heapq
import itertools
import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, replace

from missions.model import Goal, Map, Mission, Recipe, Road, Task, Vehicle, Window
from missions.net import ids
from missions.planner import Boundary
from missions.schedule import Schedule, ScheduledTask, TravelLeg

EPS = 1e-6
AT_POINT = 1.0  # metres: a vehicle this close to a named point is at it
ANCHOR_RECIPE = "(fixed)"
FAR = 1e9  # an open window bound


@dataclass(frozen=True, kw_only=True)
class Where:
    """A vehicle's location at `now`: a named point, or a position on a segment between two points."""

    point: str | None = None
    xy: tuple[float, float] | None = None
    segment: tuple[str, str] | None = None  # (came from, heading to)
    fraction: float = 0.0  # along the segment


def _segment_length(mission: Mission, a: str, b: str, kind: str) -> float:
    if kind == "copter":
        return mission.map.distance(a, b)
    lengths = [
        r.length if r.length is not None else mission.map.distance(a, b)
        for r in mission.map.roads
        if {r.a, r.b} == {a, b}
    ]
    return min(lengths, default=mission.map.distance(a, b))


def _on_segment(mission: Mission, xy: tuple[float, float], a: str, b: str) -> tuple[float, float]:
    """(distance from xy to segment a-b, fraction of the projection along it)."""
    (xa, ya), (xb, yb) = mission.map.points[a], mission.map.points[b]
    dx, dy = xb - xa, yb - ya
    n2 = dx * dx + dy * dy
    f = 0.0 if n2 == 0 else max(0.0, min(1.0, ((xy[0] - xa) * dx + (xy[1] - ya) * dy) / n2))
    px, py = xa + f * dx, ya + f * dy
    return math.hypot(xy[0] - px, xy[1] - py), f


def _near_point(mission: Mission, xy: tuple[float, float]) -> str | None:
    for name, (x, y) in mission.map.points.items():
        if math.hypot(xy[0] - x, xy[1] - y) <= AT_POINT:
            return name
    return None


def locate(
    mission: Mission,
    schedule: Schedule,
    vehicle: str,
    now: float,
    *,
    at_point: Mapping[str, str],
    positions: Mapping[str, tuple[float, float]],
) -> Where:
    """Where the vehicle is at `now`: reported by the execution state, else where the schedule puts it."""
    if vehicle in at_point:
        return Where(point=at_point[vehicle])
    v = mission.vehicles[vehicle]
    legs = sorted((leg for leg in schedule.travel if leg.agent == vehicle), key=lambda leg: leg.start)
    started = [leg for leg in legs if leg.start <= now + EPS]
    if vehicle in positions:
        xy = (float(positions[vehicle][0]), float(positions[vehicle][1]))
        point = _near_point(mission, xy)
        if point is not None:
            return Where(point=point)
        segments = [(a, b) for leg in reversed(started) for a, b in itertools.pairwise(leg.path)]
        if v.kind == "rover" or not segments:
            segments = segments or [(r.a, r.b) for r in mission.map.roads]
        if not segments:
            return Where(xy=xy)
        # the most recent leg's segment wins a tie: `min` keeps the first
        best = min(segments, key=lambda s: _on_segment(mission, xy, *s)[0])
        return Where(xy=xy, segment=best, fraction=_on_segment(mission, xy, *best)[1])
    current = next((leg for leg in started if now < leg.end - EPS), None)
    if current is None:
        done = [leg for leg in started if leg.end <= now + EPS]
        return Where(point=done[-1].to if done else v.start)
    return _along(mission, current, now, v.kind)


def _along(mission: Mission, leg: TravelLeg, now: float, kind: str) -> Where:
    """Interpolate a vehicle along its leg, at constant speed over the path's lengths."""
    path = leg.path if len(leg.path) > 1 else (leg.origin, leg.to)
    lengths = [_segment_length(mission, a, b, kind) for a, b in itertools.pairwise(path)]
    total = sum(lengths)
    span = leg.end - leg.start
    gone = total * (now - leg.start) / span if span > 0 else total
    for (a, b), length in zip(itertools.pairwise(path), lengths, strict=True):
        if gone <= length + EPS:
            f = 0.0 if length == 0 else gone / length
            if f <= EPS:
                return Where(point=a)
            if f >= 1 - EPS:
                return Where(point=b)
            (xa, ya), (xb, yb) = mission.map.points[a], mission.map.points[b]
            return Where(xy=(xa + f * (xb - xa), ya + f * (yb - ya)), segment=(a, b), fraction=f)
        gone -= length
    return Where(point=path[-1])


def back_off(mission: Mission, where: Where, metres: float, kind: str) -> Where:
    """Where the vehicle was `metres` earlier along its segment (at its start at the most)."""
    assert where.segment is not None, "only a vehicle between two points backs off"
    a, b = where.segment
    length = _segment_length(mission, a, b, kind)
    f = where.fraction - (metres / length if length > 0 else 1.0)
    if f <= EPS:
        return Where(point=a)
    (xa, ya), (xb, yb) = mission.map.points[a], mission.map.points[b]
    return Where(xy=(xa + f * (xb - xa), ya + f * (yb - ya)), segment=(a, b), fraction=f)


def add_point(mission: Mission, vehicle: str, where: Where, now: float) -> tuple[Mission, str]:
    """A temporary point for a vehicle between points, joined by roads to its segment's ends (rovers).

    A rover on a blocked segment is joined only to the point it came from: it has to turn back.
    """
    assert where.xy is not None, "a vehicle at a named point needs no new one"
    name = ids.here(vehicle, now)
    while name in mission.map.points:
        name += "'"
    points = {**mission.map.points, name: where.xy}
    roads = list(mission.map.roads)
    if where.segment is not None and mission.vehicles[vehicle].kind == "rover":
        a, b = where.segment
        length = _segment_length(mission, a, b, "rover")
        closed = {frozenset(x) for x in mission.map.blocked}
        roads.append(Road(a=name, b=a, length=round(max(where.fraction * length, 0.001), 3)))
        if frozenset((a, b)) not in closed:
            roads.append(Road(a=name, b=b, length=round(max((1 - where.fraction) * length, 0.001), 3)))
    new_map = Map(points=points, roads=tuple(roads), blocked=mission.map.blocked)
    return replace(mission, map=new_map), name


# --- the sub-mission -----------------------------------------------------------------------------


@dataclass(frozen=True, kw_only=True)
class SubProblem:
    """What `plan()` is given for one repair attempt."""

    mission: Mission
    boundary: Boundary
    hint: Schedule
    anchors: frozenset[str]


def _units_of(st: ScheduledTask, vehicles: Iterable[str]) -> dict[str, dict[str, int]]:
    keep = set(vehicles)
    return {v: dict(u) for v, u in st.agents.items() if v in keep and any(u.values())}


def _project_goals(mission: Mission, scope: set[str], scheduled: set[str]) -> dict[str, Goal] | None:
    """Goals over the scope tasks only, fixed tasks replaced by their outcome; None if a root goal already fails."""
    out: dict[str, Goal] = {}
    memo: dict[str, bool | str] = {}

    def value(name: str) -> bool | str:
        if name not in memo:
            memo[name] = _value(name)
        return memo[name]

    def _value(name: str) -> bool | str:
        if name in mission.tasks:
            return name if name in scope else name in scheduled
        g = mission.goals[name]
        kids = [value(c) for c in g.children]
        decided = g.op != "all"  # the child value that settles the goal
        if any(k is decided for k in kids):
            return decided
        rest = tuple(k for k in kids if isinstance(k, str))
        if not rest:
            return not decided
        out[name] = Goal(name=name, op=g.op, children=rest)
        return name

    roots = [value(r) for r in mission.root_goals()]
    if False in roots:
        return None
    keep: dict[str, Goal] = {}
    stack = [r for r in roots if isinstance(r, str)]
    while stack:
        n = stack.pop()
        if n in out and n not in keep:
            keep[n] = out[n]
            stack += list(out[n].children)
    return keep


def _by_urgency(tasks: Mapping[str, Task]) -> dict[str, Task]:
    """The tasks predecessors first, the one that must start soonest first among those ready.

    The planner's greedy start takes tasks in the mission's order; in name order it lets early
    names take the vehicles that tighter deadlines needed (generated 100 × 30 after a lost rover:
    eleven windows broken, no plan from scratch in 10 s; in this order the start holds).
    """
    succ: dict[str, list[str]] = {}
    for t in tasks.values():
        for p in t.after:
            succ.setdefault(p, []).append(t.name)
    latest: dict[str, float] = {}

    def latest_start(name: str) -> float:
        if name not in latest:
            t = tasks[name]
            shortest = min(r.duration[0] for r in t.recipes)
            own = [FAR]
            if t.window.start:
                own.append(t.window.start[1])
            if t.window.end:
                own.append(t.window.end[1] - shortest)
            latest[name] = min(own + [latest_start(s) - shortest for s in succ.get(name, ())])
        return latest[name]

    waiting = {n: len(t.after) for n, t in tasks.items()}
    ready = [(latest_start(n), n) for n, k in waiting.items() if k == 0]
    heapq.heapify(ready)
    out: dict[str, Task] = {}
    while ready:
        _, n = heapq.heappop(ready)
        out[n] = tasks[n]
        for s in succ.get(n, ()):
            waiting[s] -= 1
            if waiting[s] == 0:
                heapq.heappush(ready, (latest_start(s), s))
    return out


def _unary(v: Vehicle) -> bool:
    """Whether the vehicle does one thing at a time (a colour of capacity 1 over all its services)."""
    return any(c.capacity == 1 and all(c.covers(s) for s in v.services) for c in v.colours)


def _tighten(task: Task, lo_start: float, hi_start: float, lo_end: float, hi_end: float) -> Window:
    w = task.window
    s = (max(lo_start, w.start[0] if w.start else 0.0), min(hi_start, w.start[1] if w.start else FAR))
    e = (max(lo_end, w.end[0] if w.end else 0.0), min(hi_end, w.end[1] if w.end else FAR))
    return Window(start=None if s == (0.0, FAR) else s, end=None if e == (0.0, FAR) else e)


def _scope_tasks(mission: Mission, scope: set[str], kept: Mapping[str, ScheduledTask]) -> dict[str, Task]:
    """The scope's tasks, their windows tightened by their fixed neighbours' times and latencies."""
    succ: dict[str, list[str]] = {}
    for t in mission.tasks.values():
        for p in t.after:
            succ.setdefault(p, []).append(t.name)
    tasks: dict[str, Task] = {}
    for name in sorted(scope):
        task = mission.tasks[name]
        lo_s, hi_s, lo_e, hi_e = 0.0, FAR, 0.0, FAR
        for p in task.after:
            if p in scope or p not in kept:
                continue  # a dropped predecessor lifts its constraint
            lo_s = max(lo_s, kept[p].end)
            lat = mission.tasks[p].max_latency
            if lat is not None:
                hi_s = min(hi_s, kept[p].end + lat)
        for s in succ.get(name, ()):
            if s in scope or s not in kept:
                continue
            hi_e = min(hi_e, kept[s].start)
            if task.max_latency is not None:
                lo_e = max(lo_e, kept[s].start - task.max_latency)
        tasks[name] = replace(
            task, after=tuple(p for p in task.after if p in scope), window=_tighten(task, lo_s, hi_s, lo_e, hi_e)
        )
    return tasks


def _anchors(
    mission: Mission,
    kept: Mapping[str, ScheduledTask],
    scope: set[str],
    done: frozenset[str],
    crew: list[str],
    now: float,
    start: dict[str, tuple[str, float]],
    release: bool,
    tasks: dict[str, Task],
) -> list[ScheduledTask]:
    """Stand-ins for the fixed tasks the crew still has (added to `tasks`), fixed where they are; with `release`,
    a vehicle doing one thing at a time is freed where its running fixed task ends (`start` updated)."""
    fixed: list[ScheduledTask] = []
    for name, st in kept.items():
        if name in done or name in scope:
            continue
        agents = _units_of(st, crew)
        if release and st.start <= now + EPS:
            for v in [v for v in agents if _unary(mission.vehicles[v])]:
                where, free = start[v]
                start[v] = (st.at if st.at is not None else where, max(free, st.end))
                del agents[v]
        if not agents:
            continue
        needs: dict[str, int] = {}
        for units in agents.values():
            for s, n in units.items():
                needs[s] = needs.get(s, 0) + n
        d = st.end - st.start
        tasks[name] = Task(name=name, at=st.at, recipes=(Recipe(name=ANCHOR_RECIPE, needs=needs, duration=(d, d)),))
        fixed.append(
            ScheduledTask(task=name, recipe=ANCHOR_RECIPE, start=st.start, end=st.end, agents=agents, at=st.at)
        )
    return fixed


def build(
    mission: Mission,
    schedule: Schedule,
    *,
    scope_tasks: Iterable[str],
    scope_vehicles: Iterable[str],
    kept: Mapping[str, ScheduledTask],
    done: frozenset[str],
    now: float,
    start: Mapping[str, tuple[str, float]],
    budget: Mapping[str, Mapping[str, float]],
    services: Mapping[str, Mapping[str, int]],
    release: bool = False,
) -> SubProblem | None:
    """The sub-problem of re-solving `scope_tasks` with `scope_vehicles`, the `kept` entries fixed around it.

    `start` gives each scope vehicle's point and the time it is free there; `budget` what is left of
    its consumables for the scope; `services` its usable services. With `release`, a vehicle that does
    one thing at a time is free where and when its running fixed task ends, instead of being held by an
    anchor (the same plans, but a sub-problem with no fixed task gets the planner's lazy travel pairs
    and greedy start). None when the fixed part alone already fails a root goal.
    """
    scope = set(scope_tasks)
    crew = sorted(set(scope_vehicles))
    start = dict(start)
    goals = _project_goals(mission, scope, set(kept))
    if goals is None:
        return None
    tasks = _scope_tasks(mission, scope, kept)
    fixed = _anchors(mission, kept, scope, done, crew, now, start, release, tasks)
    vehicles = {}
    for v in crew:
        veh = mission.vehicles[v]
        vehicles[v] = replace(
            veh,
            start=start[v][0],
            services=dict(services[v]),
            consumables={k: max(0.0, float(a)) for k, a in budget[v].items()},
        )
    sub = replace(
        mission, name=f"{mission.name} (repair)", tasks=_by_urgency(tasks), vehicles=vehicles, goals=goals, events=()
    )
    hint = replace(
        schedule,
        tasks=tuple(replace(t, agents=_units_of(t, crew)) for t in schedule.tasks if t.task in scope),
        travel=(),
        dropped=(),
    )
    boundary = Boundary(fixed=tuple(fixed), not_before=now, vehicle_at={v: (start[v][0], start[v][1]) for v in crew})
    return SubProblem(mission=sub, boundary=boundary, hint=hint, anchors=frozenset(f.task for f in fixed))
