"""Does a saved plan (the plan JSON of `gcs plan --out`) still fit its mission file? Pure re-checks.

Every constraint is derived again from the mission, not taken from the plan: the tasks and recipes
it names exist, every duration, window, precedence and latency of the file holds exactly, each
vehicle has the services, colours and consumables the plan draws on, its travel legs are the chain
its located tasks need (from its start, along open roads for a rover) and last long enough at its
speed, and the goal tree holds (DESIGN.md, "Semantics"). So a plan made before the file was edited,
for another fleet, or with a task, vehicle or recipe since renamed, is refused with the reasons:

    >>> from missions.loader import parse_mission
    >>> from missions.schedule import Schedule
    >>> m = parse_mission('''
    ... mission: m
    ... origin: {lat: 0, lon: 0}
    ... map: {points: {base: [0, 0]}}
    ... vehicles: {x: {kind: copter, sysid: 1, link: "udpin://127.0.0.1:1", start: base, speed: 5,
    ...                services: {cam: 1}}}
    ... tasks: {snap: {recipes: [{name: one, needs: {cam: 1}, duration: [10, 10]}]}}
    ... ''')
    >>> s = Schedule.from_dict({"mission": "m", "status": "optimal", "objective": 12.0, "makespan": 12.0,
    ...     "tasks": [{"task": "snap", "recipe": "one", "start": 2.0, "end": 12.0, "agents": {"x": {"cam": 1}}}]})
    >>> check_plan(m, s)
    ()
    >>> longer = Schedule.from_dict({**s.to_dict(), "tasks": [{**s.to_dict()["tasks"][0], "end": 14.0}]})
    >>> print(PlanMismatchError("p.json", "m.yaml", check_plan(m, longer)))
    p.json: tasks[0]: snap (one): lasts 12 s; the file's duration is [10, 10]
    p.json: makespan: 12 s, but its latest task ends at 14 s
    p.json: objective: 12, but the file's weights and recipes give 14
    (checked against m.yaml; plan it again: gcs plan m.yaml --out p.json)
"""

from __future__ import annotations

import difflib
import heapq
import math
from collections.abc import Iterable, Sequence
from itertools import pairwise

from missions.errors import MissionFileError, Problem
from missions.fence import fence_path, leg_problem, local_zones
from missions.model import Mission, Vehicle
from missions.schedule import Schedule, ScheduledTask, TravelLeg

EPS = 1e-6  # the file's bounds hold exactly (up to float arithmetic)
TRAVEL_EPS = 1e-3  # a travel leg's end is carried to the millisecond
PLANNED = ("optimal", "feasible")


class PlanMismatchError(MissionFileError):
    """A saved plan that does not fit the mission file it is flown with; carries every reason."""

    title = "the plan does not fit the mission file"

    def __init__(self, plan_source: str, mission_source: str, problems: Sequence[Problem]) -> None:
        super().__init__(plan_source, list(problems))
        self.mission_source = mission_source
        self.args = (
            f"{self} \n(checked against {mission_source}; plan it again: "
            f"gcs plan {mission_source} --out {plan_source})".replace(" \n", "\n"),
        )


def _near(name: str, names: Iterable[str]) -> str:
    close = difflib.get_close_matches(name, list(names), n=1)
    return f" (did you mean {close[0]!r}?)" if close else ""


def _g(x: float) -> str:
    return f"{x:g}" if abs(x - round(x, 3)) < 1e-9 else f"{x:.3f}"


def _span(b: tuple[float, float]) -> str:
    return f"[{_g(b[0])}, {_g(b[1])}]"


def _goal_met(mission: Mission, name: str, scheduled: set[str], memo: dict[str, bool]) -> bool:
    if name in mission.tasks:
        return name in scheduled
    if name not in memo:
        memo[name] = False  # a cycle (refused by the loader) counts as unmet
        goal = mission.goals[name]
        kids = [_goal_met(mission, c, scheduled, memo) for c in goal.children]
        memo[name] = all(kids) if goal.op == "all" else any(kids)
    return memo[name]


def _path_metres(mission: Mission, v: Vehicle, path: Sequence[str]) -> float:
    """Length of a path: straight lines for a copter; for a rover each road's length."""
    total = 0.0
    for a, b in pairwise(path):
        length = None
        for r in mission.map.roads if v.kind == "rover" else ():
            if {r.a, r.b} == {a, b}:
                here = r.length if r.length is not None else mission.map.distance(a, b)
                length = here if length is None else min(length, here)
        total += length if length is not None else mission.map.distance(a, b)
    return total


def _shortest_road_seconds(mission: Mission, v: Vehicle, a: str, b: str) -> float | None:
    if a == b:
        return 0.0
    closed = {frozenset(x) for x in mission.map.blocked}
    adj: dict[str, list[tuple[str, float]]] = {}
    for r in mission.map.roads:
        if frozenset((r.a, r.b)) in closed:
            continue
        length = r.length if r.length is not None else mission.map.distance(r.a, r.b)
        adj.setdefault(r.a, []).append((r.b, length))
        adj.setdefault(r.b, []).append((r.a, length))
    best, heap = {a: 0.0}, [(0.0, a)]
    while heap:
        d, p = heapq.heappop(heap)
        if p == b:
            return d / v.speed
        if d > best.get(p, math.inf):
            continue
        for q, w in adj.get(p, ()):
            if d + w < best.get(q, math.inf):
                best[q] = d + w
                heapq.heappush(heap, (d + w, q))
    return None


def _travel_seconds(mission: Mission, v: Vehicle, a: str, b: str) -> float | None:
    if v.kind == "copter":
        return mission.map.distance(a, b) / v.speed
    return _shortest_road_seconds(mission, v, a, b)


def _peak(intervals: Iterable[tuple[float, float, float]]) -> float:
    """The largest total demand at any instant over half-open intervals [start, end)."""
    events = []
    for s, e, d in intervals:
        if e > s + EPS and d:
            events += [(s, 1, d), (e, 0, -d)]  # an end sorts before a start at the same time
    level = peak = 0.0
    for _, _, d in sorted(events):
        level += d
        peak = max(peak, level)
    return peak


def check_plan(mission: Mission, schedule: Schedule) -> tuple[Problem, ...]:
    """Every reason the plan does not fit the mission, with its place in the plan JSON; () when it fits."""
    bad: list[Problem] = []

    def say(path: str, message: str) -> None:
        bad.append(Problem(path=path, message=message))

    if schedule.status not in PLANNED:
        say("status", f"{schedule.status}: the file holds no plan to fly")
    if schedule.mission != mission.name:
        say("mission", f"the plan is for mission {schedule.mission!r}; the file is mission {mission.name!r}")
    where = {st.task: f"tasks[{i}]" for i, st in enumerate(schedule.tasks)}
    by_name: dict[str, ScheduledTask] = {}
    known: list[ScheduledTask] = []  # scheduled tasks the file knows, with a recipe it knows
    for i, st in enumerate(schedule.tasks):
        at = f"tasks[{i}]"
        if st.task in by_name:
            say(at, f"task {st.task} is scheduled twice")
            continue
        by_name[st.task] = st
        task = mission.tasks.get(st.task)
        if task is None:
            say(at, f"no task {st.task!r} in the file{_near(st.task, mission.tasks)}")
            continue
        names = [r.name for r in task.recipes]
        if st.recipe not in names:
            say(
                at,
                f"{st.task}: no recipe {st.recipe!r} in the file{_near(st.recipe, names)}; it has {', '.join(names)}",
            )
            continue
        recipe = task.recipe(st.recipe)
        label = f"{st.task} ({st.recipe})"
        if not (math.isfinite(st.start) and math.isfinite(st.end)) or st.start < -EPS or st.end < st.start:
            say(at, f"{label}: bad time span {st.start!r}-{st.end!r}")
            continue
        known.append(st)
        if st.at != task.at:
            say(f"{at}.at", f"{label}: the file has it at {task.at or 'no point'}, the plan at {st.at or 'no point'}")
        d = st.end - st.start
        lo, hi = recipe.duration
        if d < lo - EPS or d > hi + EPS:
            say(at, f"{label}: lasts {_g(d)} s; the file's duration is {_span(recipe.duration)}")
        w = task.window
        if w.start and not (w.start[0] - EPS <= st.start <= w.start[1] + EPS):
            say(f"{at}.start", f"{label}: starts at {_g(st.start)} s, outside the file's window.start {_span(w.start)}")
        if w.end and not (w.end[0] - EPS <= st.end <= w.end[1] + EPS):
            say(f"{at}.end", f"{label}: ends at {_g(st.end)} s, outside the file's window.end {_span(w.end)}")
        if not st.agents:
            say(f"{at}.agents", f"{label}: no vehicle")
        for service, need in recipe.needs.items():
            got = sum(u.get(service, 0) for u in st.agents.values())
            if got != need:
                say(f"{at}.agents", f"{label}: {got} unit(s) of {service}; the recipe needs {need}")
        for vname, units in st.agents.items():
            v = mission.vehicles.get(vname)
            if v is None:
                say(
                    f"{at}.agents.{vname}", f"{label}: no vehicle {vname!r} in the file{_near(vname, mission.vehicles)}"
                )
                continue
            if not any(units.values()):
                say(f"{at}.agents.{vname}", f"{label}: {vname} provides nothing")
            for service, n in units.items():
                if n and service not in recipe.needs:
                    say(f"{at}.agents.{vname}", f"{label}: {vname} provides {service}, which the recipe does not need")
                if v.services.get(service, 0) < n:
                    say(
                        f"{at}.agents.{vname}",
                        f"{label}: {vname} provides {n} {service}; the file gives it {v.services.get(service, 0)}",
                    )
    for st in known:
        task = mission.tasks[st.task]
        for pred in task.after:
            p = by_name.get(pred)
            if p is None or pred not in mission.tasks:
                continue  # a dropped predecessor lifts the constraint
            if st.start < p.end - EPS:
                say(
                    f"{where[st.task]}.start",
                    f"{st.task} starts at {_g(st.start)} s, before {pred} (which it comes after) ends at {_g(p.end)} s",
                )
            lat = mission.tasks[pred].max_latency
            if lat is not None and st.start - p.end > lat + EPS:
                say(
                    f"{where[st.task]}.start",
                    f"{st.task} starts {_g(st.start - p.end)} s after {pred} ends; "
                    f"the file's max_latency of {pred} is {_g(lat)} s",
                )
    bad += _vehicles(mission, schedule, known, where)
    scheduled = {st.task for st in known}
    for k, name in enumerate(schedule.dropped):
        if name not in mission.tasks:
            bad.append(
                Problem(path=f"dropped[{k}]", message=f"no task {name!r} in the file{_near(name, mission.tasks)}")
            )
        elif name in by_name:
            bad.append(Problem(path=f"dropped[{k}]", message=f"{name} is both scheduled and dropped"))
    for name in sorted(mission.required_tasks() - set(by_name)):
        say("tasks", f"{name} is required by the file (its goals) but not in the plan")
    memo: dict[str, bool] = {}
    for root in mission.root_goals():
        if not _goal_met(mission, root, scheduled, memo):
            g = mission.goals[root]
            say("tasks", f"goal {root} ({g.op} of {', '.join(g.children)}) is not met")
    if known and len(known) == len(schedule.tasks):
        makespan = max(st.end for st in known)
        if abs(makespan - schedule.makespan) > TRAVEL_EPS:
            say("makespan", f"{_g(schedule.makespan)} s, but its latest task ends at {_g(makespan)} s")
        w = mission.weights
        cost = sum(mission.tasks[st.task].recipe(st.recipe).cost for st in known)
        reward = sum(mission.tasks[st.task].recipe(st.recipe).reward for st in known)
        objective = w.time * makespan + w.cost * cost - w.reward * reward
        if abs(objective - schedule.objective) > 1e-3 + 1e-9 * abs(objective):
            say("objective", f"{_g(schedule.objective)}, but the file's weights and recipes give {_g(objective)}")
    return tuple(bad)


def _vehicles(
    mission: Mission, schedule: Schedule, known: Sequence[ScheduledTask], where: dict[str, str]
) -> list[Problem]:
    """Units, colours and consumables per vehicle; its travel: the legs its located tasks need."""
    bad: list[Problem] = []
    legs_of: dict[str, list[tuple[int, TravelLeg]]] = {}
    for k, leg in enumerate(schedule.travel):
        if leg.agent not in mission.vehicles:
            bad.append(
                Problem(
                    path=f"travel[{k}]",
                    message=f"no vehicle {leg.agent!r} in the file{_near(leg.agent, mission.vehicles)}",
                )
            )
            continue
        legs_of.setdefault(leg.agent, []).append((k, leg))
    for vname, v in mission.vehicles.items():
        mine = [st for st in known if vname in st.agents]
        for service, have in v.services.items():
            peak = _peak((st.start, st.end, st.agents[vname].get(service, 0)) for st in mine)
            if peak > have:
                bad.append(
                    Problem(
                        path="tasks",
                        message=f"{vname}: {_g(peak)} units of {service} at once; the file gives it {have}",
                    )
                )
        for c in v.colours:
            peak = _peak((st.start, st.end, sum(n for s, n in st.agents[vname].items() if c.covers(s))) for st in mine)
            if peak > c.capacity:
                bad.append(
                    Problem(
                        path="tasks",
                        message=f"{vname}: colour {c.name} at {_g(peak)} at once; its capacity is {c.capacity}",
                    )
                )
        for res, amount in v.consumables.items():
            used = sum(mission.tasks[st.task].recipe(st.recipe).consumes.get(res, 0.0) for st in mine)
            if used > amount + EPS:
                bad.append(
                    Problem(path="tasks", message=f"{vname}: {_g(used)} {res} consumed; the file gives it {_g(amount)}")
                )
        bad += _travel(
            mission,
            v,
            sorted(mine, key=lambda st: (st.start, st.end, st.task)),
            sorted(legs_of.get(vname, []), key=lambda kl: (kl[1].start, kl[1].end)),
            where,
        )
    return bad


def _travel(
    mission: Mission,
    v: Vehicle,
    mine: Sequence[ScheduledTask],
    legs: Sequence[tuple[int, TravelLeg]],
    where: dict[str, str],
) -> list[Problem]:
    bad: list[Problem] = []
    points = mission.map.points
    located = [st for st in mine if st.at is not None and st.at in points]
    # the moves its located tasks need, in time order: from its start to each new point
    needed: list[tuple[str, str, float, ScheduledTask]] = []  # (from, to, free from, the task at `to`)
    here, free = v.start, 0.0
    for st in located:
        if st.at != here:
            needed.append((here, st.at, free, st))
            here, free = st.at, st.end
        else:
            free = max(free, st.end)
    for i, a in enumerate(located):
        for b in located[i + 1 :]:
            if a.at == b.at:
                continue
            tt = _travel_seconds(mission, v, a.at, b.at)
            if tt is None:
                bad.append(
                    Problem(
                        path=where[b.task],
                        message=f"{v.name} cannot get from {a.at} to {b.at} for {b.task}: no open road",
                    )
                )
            elif b.start < a.end + tt - TRAVEL_EPS:
                bad.append(
                    Problem(
                        path=where[b.task],
                        message=f"{v.name}: {a.task} at {a.at} ends at {_g(a.end)} s, "
                        f"{b.task} at {b.at} starts at {_g(b.start)} s; the "
                        f"way takes {tt:.1f} s",
                    )
                )
    have = [(leg.origin, leg.to) for _, leg in legs]
    want = [(a, b) for a, b, _, _ in needed]
    if have != want:
        chain = "; ".join(f"{a}->{b}" for a, b in want) or "none"
        plan = "; ".join(f"{a}->{b}" for a, b in have) or "none"
        at = f"travel[{legs[0][0]}]" if legs else "travel"
        bad.append(
            Problem(
                path=at, message=f"{v.name} moves {plan} in the plan; from its start {v.start} its tasks need {chain}"
            )
        )
        return bad
    closed = {frozenset(x) for x in mission.map.blocked}
    roads = {frozenset((r.a, r.b)) for r in mission.map.roads} - closed
    zones = local_zones(mission.origin, mission.fence_of(v.name), fence_path(v))
    for (k, leg), (_, _, free, st) in zip(legs, needed, strict=True):
        at = f"travel[{k}]"
        path = leg.path
        if not path or path[0] != leg.origin or path[-1] != leg.to:
            bad.append(Problem(path=f"{at}.path", message=f"{v.name}: the path does not join {leg.origin} to {leg.to}"))
            continue
        unknown = [p for p in path if p not in points]
        if unknown:
            bad.append(
                Problem(
                    path=f"{at}.path",
                    message=f"{v.name}: no point {unknown[0]!r} in the file's map{_near(unknown[0], points)}",
                )
            )
            continue
        fenced = [(a, b, why) for a, b in pairwise(path) if (why := leg_problem(zones, points[a], points[b]))]
        if fenced:
            a, b, why = fenced[0]
            bad.append(Problem(path=f"{at}.path", message=f"{v.name}: the leg {a}-{b} {why}"))
            continue
        if v.kind == "rover":
            shut = [(a, b) for a, b in pairwise(path) if frozenset((a, b)) not in roads]
            if shut:
                a, b = shut[0]
                why = "blocked" if frozenset((a, b)) in closed else "not a road"
                bad.append(Problem(path=f"{at}.path", message=f"{v.name} drives {a}-{b}, {why} in the file"))
                continue
        secs = _path_metres(mission, v, path) / v.speed
        if leg.end - leg.start < secs - TRAVEL_EPS:
            bad.append(
                Problem(
                    path=at,
                    message=f"{v.name}: {' -> '.join(path)} takes {secs:.3f} s at "
                    f"{_g(v.speed)} m/s; the plan allows {_g(leg.end - leg.start)} s",
                )
            )
        if leg.start < free - EPS:
            bad.append(
                Problem(
                    path=f"{at}.start",
                    message=f"{v.name} leaves {leg.origin} at {_g(leg.start)} s, "
                    f"before its work there ends at {_g(free)} s",
                )
            )
        if leg.end > st.start + TRAVEL_EPS:
            bad.append(
                Problem(
                    path=f"{at}.end",
                    message=f"{v.name} reaches {leg.to} at {_g(leg.end)} s, after "
                    f"{st.task} starts there at {_g(st.start)} s",
                )
            )
    return bad


def ensure_fits(mission: Mission, schedule: Schedule, *, plan_source: str) -> Schedule:
    """The schedule, or PlanMismatchError with every reason it does not fit the mission."""
    problems = check_plan(mission, schedule)
    if problems:
        raise PlanMismatchError(plan_source, mission.source, problems)
    return schedule
