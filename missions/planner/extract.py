"""From a solution to an immutable Schedule: the tasks, the goals met, the objective, the travel legs."""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable

from ortools.sat.python import cp_model as cp

from missions.model import Mission
from missions.planner.model import PlanModel
from missions.schedule import GoalMet, Schedule, ScheduledTask, Status, TravelLeg
from missions.survey.runs import survey_plans


def scheduled(
    model: PlanModel, value: Callable[[cp.IntVar], int], boolean: Callable[[cp.IntVar], bool]
) -> tuple[list[ScheduledTask], list[str]]:
    """The tasks a solution schedules (by start) and the names of those it drops."""
    tasks: list[ScheduledTask] = []
    dropped: list[str] = []
    fixed = {f.task: f for f in model.boundary.fixed}
    for name, tv in model.tv.items():
        if not boolean(tv.present):
            dropped.append(name)
            continue
        i = next(i for i, on in enumerate(tv.recipe_on) if boolean(on))
        agents: dict[str, dict[str, int]] = {}
        for (j, vname, service), u in tv.units.items():
            if j == i:
                n = value(u)
                if n:
                    agents.setdefault(vname, {})[service] = n
        if name in fixed:  # its times as given, to the millisecond, even off the grid
            start, end = fixed[name].start, fixed[name].end
        else:
            start, end = model.seconds(value(tv.start)), model.seconds(value(tv.end))
        tasks.append(
            ScheduledTask(task=name, recipe=tv.task.recipes[i].name, start=start, end=end, agents=agents, at=tv.task.at)
        )
    tasks.sort(key=lambda t: (t.start, t.end, t.task))
    return tasks, dropped


def extract(
    model: PlanModel,
    solver: cp.CpSolver,
    status: Status,
    seconds: float,
    *,
    first: float | None,
    found: tuple[list[ScheduledTask], list[str]] | None = None,
    values: cp.CpSolver | None = None,
    reproducible: bool = False,
) -> Schedule:
    """The schedule of `found`, or of the solution in `values` (else `solver`); figures from `solver`."""
    mission = model.mission
    at = values or solver
    tasks, dropped = found if found is not None else scheduled(model, at.value, at.boolean_value)
    travel = _legs(model, tasks)
    makespan = max((t.end for t in tasks), default=0.0)
    return Schedule(
        mission=mission.name,
        status=status,
        objective=objective_value(mission, tasks, makespan),
        makespan=makespan,
        solve_seconds=seconds,
        tasks=tuple(tasks),
        dropped=tuple(sorted(dropped)),
        travel=travel,
        goals=goals_met(mission, tasks),
        surveys=survey_plans(mission, tasks) if mission.surveys else (),
        stats={
            "best_bound": solver.best_objective_bound * model.objective_unit,
            "first_solution_seconds": first,
            "conflicts": solver.num_conflicts,
            "branches": solver.num_branches,
            "time_step": model.step / 1000,
            "reproducible": reproducible,
        },
    )


def goals_met(mission: Mission, tasks: Iterable[ScheduledTask]) -> tuple[GoalMet, ...]:
    """Each goal of the mission (in its order): met or not, and by which scheduled tasks."""
    scheduled = {t.task for t in tasks}
    memo: dict[str, tuple[bool, tuple[str, ...]]] = {}

    def value(name: str) -> tuple[bool, tuple[str, ...]]:
        if name in mission.tasks:
            return (True, (name,)) if name in scheduled else (False, ())
        if name not in memo:
            g = mission.goals[name]
            kids = [value(c) for c in g.children]
            met = all(k[0] for k in kids) if g.op == "all" else any(k[0] for k in kids)
            counted = [k[1] for k in kids if g.op == "all" or k[0]]
            memo[name] = (met, tuple(dict.fromkeys(t for ts in counted for t in ts)))
        return memo[name]

    return tuple(GoalMet(goal=n, op=g.op, met=value(n)[0], tasks=value(n)[1]) for n, g in mission.goals.items())


def objective_value(mission: Mission, tasks: Iterable[ScheduledTask], makespan: float) -> float:
    """The objective of docs/design.md: time × makespan + cost × Σ cost − reward × Σ reward."""
    w = mission.weights
    cost = reward = 0.0
    for st in tasks:
        r = mission.tasks[st.task].recipe(st.recipe)
        cost += r.cost
        reward += r.reward
    return w.time * makespan + w.cost * cost - w.reward * reward


def _legs(model: PlanModel, tasks: list[ScheduledTask]) -> tuple[TravelLeg, ...]:
    """Chain each vehicle from where it starts through the points of its located tasks."""
    legs = []
    past = model.fixed_names if model.boundary.fixed_are_past else set()
    for vname, v in model.mission.vehicles.items():
        where, free_at = model.start_of(vname)
        # a branch: the fixed tasks are behind the vehicle, except one still running where it is
        free_at = max(
            [free_at]
            + [t.end for t in tasks if t.task in past and vname in t.agents and t.at == where and t.end > free_at]
        )
        mine = [t for t in tasks if vname in t.agents and t.at is not None and t.task not in past]
        for t in mine:  # already sorted by start
            assert t.at is not None  # mine holds located tasks only
            if where is None:
                where = t.at
            if t.at != where:
                route = model.travel.route(v, where, t.at)
                assert route is not None  # the model only lets a vehicle go where it can
                secs = model.travel.seconds(v, where, t.at) or 0.0
                arrive = math.ceil((free_at + secs) * 1000 - 1e-6) / 1000  # to the millisecond, rounded up
                legs.append(TravelLeg(agent=vname, origin=where, to=t.at, start=free_at, end=arrive, path=route.path))
                where = t.at
            free_at = max(free_at, t.end) if t.at == where else t.end
        # tasks without a point do not move the vehicle
    legs.sort(key=lambda leg: (leg.start, leg.agent))
    return tuple(legs)
