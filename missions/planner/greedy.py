"""The greedy start: a list schedule that the search starts from (a hint, never a constraint)."""

from __future__ import annotations

from collections.abc import Iterable
from typing import TYPE_CHECKING

from missions.model import Mission, Recipe, Task
from missions.schedule import Schedule, ScheduledTask

if TYPE_CHECKING:
    from missions.planner.model import PlanModel


def greedy_start(model: PlanModel) -> Schedule | None:
    """A quick list schedule to start the search from (a hint, never a constraint).

    Tasks in precedence order, each by the first recipe it can staff, every vehicle doing
    one task at a time and travelling between points. Required tasks first; when that
    breaks a window or a latency, optional ones too where they fit, which keeps successors
    nearer their predecessors (generated 200 × 40: skipping them broke a latency). On
    generated missions of 100+ tasks CP-SAT otherwise spends most of its time looking for
    a first solution.
    """
    first = _list_schedule(model, optional=False)
    if first is None or _holds(model, first):
        return first
    second = _list_schedule(model, optional=True)
    return second if second is not None and _holds(model, second) else first


def _holds(model: PlanModel, s: Schedule) -> bool:
    """Whether a list schedule keeps every window and latency (what it does not build in)."""
    done = {t.task: t for t in s.tasks}
    for st in s.tasks:
        task = model.mission.tasks[st.task]
        w = task.window
        if w.start and not w.start[0] <= st.start <= w.start[1]:
            return False
        if w.end and not w.end[0] <= st.end <= w.end[1]:
            return False
        for pred in task.after:
            lat = model.mission.tasks[pred].max_latency
            if pred in done and lat is not None and st.start - done[pred].end > lat:
                return False
    return True


def _list_schedule(model: PlanModel, *, optional: bool) -> Schedule | None:
    mission = model.mission
    free = {n: model.start_of(n) for n in mission.vehicles}  # name -> (point, time free)
    used: dict[str, dict[str, float]] = {n: {} for n in mission.vehicles}
    done: dict[str, ScheduledTask] = {}
    order = list(_topological(mission))
    for name in order:
        task = mission.tasks[name]
        if name not in model.required and not optional:
            continue
        ready = max([done[p].end for p in task.after if p in done] + [model.boundary.not_before])
        if task.window.start:
            ready = max(ready, task.window.start[0])
        best: ScheduledTask | None = None
        for r in task.recipes:
            st = _staff(model, task, r, ready, free, used)
            if st is not None and (best is None or st.end < best.end):
                best = st
                if not task.window.end or st.end <= task.window.end[1]:
                    break
        if name not in model.required and (best is None or (task.window.end and best.end > task.window.end[1])):
            continue  # skipped, as the solver may
        if best is None:
            return None  # nothing sensible to suggest; let the solver search
        done[name] = best
        r = task.recipe(best.recipe)
        for vname in best.agents:
            free[vname] = (task.at if task.at is not None else free[vname][0], best.end)
            for res, q in r.consumes.items():
                used[vname][res] = used[vname].get(res, 0.0) + q
    tasks = tuple(done.values())
    makespan = max((t.end for t in tasks), default=0.0)
    return Schedule(
        mission=mission.name, status="feasible", objective=0.0, makespan=makespan, solve_seconds=0.0, tasks=tasks
    )


def _staff(
    model: PlanModel,
    task: Task,
    r: Recipe,
    ready: float,
    free: dict[str, tuple[str | None, float]],
    used: dict[str, dict[str, float]],
) -> ScheduledTask | None:
    """Units of recipe r from the vehicles that can start it earliest, or None if it cannot be staffed."""
    if model.up(r.duration[0]) > model.down(r.duration[1]):
        return None
    agents: dict[str, dict[str, int]] = {}
    start = ready
    for service, need in r.needs.items():
        for _ in range(need):
            best: tuple[float, str] | None = None
            for vname, v in model.mission.vehicles.items():
                mine = agents.get(vname, {})
                if mine.get(service, 0) >= v.services.get(service, 0) or not r.open_to(vname):
                    continue
                trial = {**mine, service: mine.get(service, 0) + 1}
                if any(sum(n for s, n in trial.items() if c.covers(s)) > c.capacity for c in v.colours):
                    continue
                if any(
                    used[vname].get(res, 0.0) + q > v.consumables[res] + 1e-9
                    for res, q in r.consumes.items()
                    if res in v.consumables
                ):
                    continue
                where, at = free[vname]
                tt = 0.0 if task.at is None or where is None else model.travel.seconds(v, where, task.at)
                if tt is None:
                    continue
                t = model.seconds(model.up(at + tt))
                if best is None or t < best[0]:
                    best = (t, vname)
            if best is None:
                return None
            start = max(start, best[0])
            agents.setdefault(best[1], {})[service] = agents.get(best[1], {}).get(service, 0) + 1
    first = model.up(start)
    return ScheduledTask(
        task=task.name,
        recipe=r.name,
        start=model.seconds(first),
        end=model.seconds(first + model.up(r.duration[0])),
        agents=agents,
        at=task.at,
    )


def _topological(mission: Mission) -> Iterable[str]:
    """Task names, every task after those it lists in `after` (the loader rejects cycles)."""
    # depth first with an explicit stack: a chain of 5,000 tasks each after the last is a file the
    # loader accepts, and would pass Python's recursion limit
    seen: set[str] = set()
    out: list[str] = []
    for root in mission.tasks:
        if root in seen:
            continue
        seen.add(root)
        stack = [(root, iter(mission.tasks[root].after))]
        while stack:
            name, preds = stack[-1]
            for p in preds:
                if p not in seen:
                    seen.add(p)
                    stack.append((p, iter(mission.tasks[p].after)))
                    break
            else:
                stack.pop()
                out.append(name)
    return out
