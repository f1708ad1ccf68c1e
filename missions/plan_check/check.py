"""Does a saved plan (the plan JSON of `gcs plan --out`) still fit its mission file? Pure re-checks.

Every constraint is derived again from the mission, not taken from the plan: the tasks and recipes
it names exist, every duration, window, precedence and latency of the file holds exactly, each
vehicle has the services, colours and consumables the plan draws on, its travel legs are the chain
its located tasks need (from its start, along open roads for a rover) and last long enough at its
speed, and the goal tree holds (docs/design.md, "Semantics"). So a plan made before the file was edited,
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

import math
from collections.abc import Callable, Iterable, Sequence

from missions.errors import MissionFileError, Problem
from missions.model import Mission
from missions.plan_check.travel import check_travel
from missions.plan_check.words import EPS, TRAVEL_EPS, near, num, span
from missions.schedule import Schedule, ScheduledTask, TravelLeg
from missions.travel import TravelModel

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


def _goal_met(mission: Mission, name: str, scheduled: set[str], memo: dict[str, bool]) -> bool:
    if name in mission.tasks:
        return name in scheduled
    if name not in memo:
        memo[name] = False  # a cycle (refused by the loader) counts as unmet
        goal = mission.goals[name]
        kids = [_goal_met(mission, c, scheduled, memo) for c in goal.children]
        memo[name] = all(kids) if goal.op == "all" else any(kids)
    return memo[name]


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
        if _entry(mission, st, at, say):
            known.append(st)
    _order(mission, known, by_name, where, say)
    bad += _vehicles(mission, schedule, known, where)
    _outcome(mission, schedule, known, by_name, say)
    return tuple(bad)


Say = Callable[[str, str], None]


def _entry(mission: Mission, st: ScheduledTask, at: str, say: Say) -> bool:
    """One scheduled task against the file: its recipe, span, point, duration, windows and units.

    False when the file does not know its task or recipe, or its span is no time span (nothing more to check).
    """
    task = mission.tasks.get(st.task)
    if task is None:
        say(at, f"no task {st.task!r} in the file{near(st.task, mission.tasks)}")
        return False
    names = [r.name for r in task.recipes]
    if st.recipe not in names:
        say(
            at,
            f"{st.task}: no recipe {st.recipe!r} in the file{near(st.recipe, names)}; it has {', '.join(names)}",
        )
        return False
    recipe = task.recipe(st.recipe)
    label = f"{st.task} ({st.recipe})"
    if not (math.isfinite(st.start) and math.isfinite(st.end)) or st.start < -EPS or st.end < st.start:
        say(at, f"{label}: bad time span {st.start!r}-{st.end!r}")
        return False
    if st.at != task.at:
        say(f"{at}.at", f"{label}: the file has it at {task.at or 'no point'}, the plan at {st.at or 'no point'}")
    d = st.end - st.start
    lo, hi = recipe.duration
    if d < lo - EPS or d > hi + EPS:
        say(at, f"{label}: lasts {num(d)} s; the file's duration is {span(recipe.duration)}")
    w = task.window
    if w.start and not (w.start[0] - EPS <= st.start <= w.start[1] + EPS):
        say(f"{at}.start", f"{label}: starts at {num(st.start)} s, outside the file's window.start {span(w.start)}")
    if w.end and not (w.end[0] - EPS <= st.end <= w.end[1] + EPS):
        say(f"{at}.end", f"{label}: ends at {num(st.end)} s, outside the file's window.end {span(w.end)}")
    if not st.agents:
        say(f"{at}.agents", f"{label}: no vehicle")
    for service, need in recipe.needs.items():
        got = sum(u.get(service, 0) for u in st.agents.values())
        if got != need:
            say(f"{at}.agents", f"{label}: {got} unit(s) of {service}; the recipe needs {need}")
    for vname, units in st.agents.items():
        v = mission.vehicles.get(vname)
        if v is None:
            say(f"{at}.agents.{vname}", f"{label}: no vehicle {vname!r} in the file{near(vname, mission.vehicles)}")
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
    return True


def _order(
    mission: Mission, known: Sequence[ScheduledTask], by_name: dict[str, ScheduledTask], where: dict[str, str], say: Say
) -> None:
    """Precedence and max_latency between the scheduled tasks."""
    for st in known:
        task = mission.tasks[st.task]
        for pred in task.after:
            p = by_name.get(pred)
            if p is None or pred not in mission.tasks:
                continue  # a dropped predecessor lifts the constraint
            if st.start < p.end - EPS:
                say(
                    f"{where[st.task]}.start",
                    f"{st.task} starts at {num(st.start)} s, before {pred} (which it comes after) ends at {num(p.end)} s",
                )
            lat = mission.tasks[pred].max_latency
            if lat is not None and st.start - p.end > lat + EPS:
                say(
                    f"{where[st.task]}.start",
                    f"{st.task} starts {num(st.start - p.end)} s after {pred} ends; "
                    f"the file's max_latency of {pred} is {num(lat)} s",
                )


def _outcome(
    mission: Mission, schedule: Schedule, known: Sequence[ScheduledTask], by_name: dict[str, ScheduledTask], say: Say
) -> None:
    """What the plan claims as a whole: the dropped tasks, the required ones and goals, makespan and objective."""
    scheduled = {st.task for st in known}
    for k, name in enumerate(schedule.dropped):
        if name not in mission.tasks:
            say(f"dropped[{k}]", f"no task {name!r} in the file{near(name, mission.tasks)}")
        elif name in by_name:
            say(f"dropped[{k}]", f"{name} is both scheduled and dropped")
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
            say("makespan", f"{num(schedule.makespan)} s, but its latest task ends at {num(makespan)} s")
        w = mission.weights
        cost = sum(mission.tasks[st.task].recipe(st.recipe).cost for st in known)
        reward = sum(mission.tasks[st.task].recipe(st.recipe).reward for st in known)
        objective = w.time * makespan + w.cost * cost - w.reward * reward
        if abs(objective - schedule.objective) > 1e-3 + 1e-9 * abs(objective):
            say("objective", f"{num(schedule.objective)}, but the file's weights and recipes give {num(objective)}")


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
                    message=f"no vehicle {leg.agent!r} in the file{near(leg.agent, mission.vehicles)}",
                )
            )
            continue
        legs_of.setdefault(leg.agent, []).append((k, leg))
    travel = TravelModel(mission)
    for vname, v in mission.vehicles.items():
        mine = [st for st in known if vname in st.agents]
        for service, have in v.services.items():
            peak = _peak((st.start, st.end, st.agents[vname].get(service, 0)) for st in mine)
            if peak > have:
                bad.append(
                    Problem(
                        path="tasks",
                        message=f"{vname}: {num(peak)} units of {service} at once; the file gives it {have}",
                    )
                )
        for c in v.colours:
            peak = _peak((st.start, st.end, sum(n for s, n in st.agents[vname].items() if c.covers(s))) for st in mine)
            if peak > c.capacity:
                bad.append(
                    Problem(
                        path="tasks",
                        message=f"{vname}: colour {c.name} at {num(peak)} at once; its capacity is {c.capacity}",
                    )
                )
        for res, amount in v.consumables.items():
            used = sum(mission.tasks[st.task].recipe(st.recipe).consumes.get(res, 0.0) for st in mine)
            if used > amount + EPS:
                bad.append(
                    Problem(
                        path="tasks", message=f"{vname}: {num(used)} {res} consumed; the file gives it {num(amount)}"
                    )
                )
        bad += check_travel(
            mission,
            v,
            sorted(mine, key=lambda st: (st.start, st.end, st.task)),
            sorted(legs_of.get(vname, []), key=lambda kl: (kl[1].start, kl[1].end)),
            where,
            travel,
        )
    return bad


def ensure_fits(mission: Mission, schedule: Schedule, *, plan_source: str) -> Schedule:
    """The schedule, or PlanMismatchError with every reason it does not fit the mission."""
    problems = check_plan(mission, schedule)
    if problems:
        raise PlanMismatchError(plan_source, mission.source, problems)
    return schedule
