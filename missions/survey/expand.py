"""A mission's survey tasks become their pieces: tasks at the pieces' points, one recipe per (recipe, vehicle
that can fly it) with that vehicle's own duration, so that one solve places pieces, point tasks, windows,
colours and consumables together (DESIGN "Areas").

Piece k of task T is task `T#k` at map point `T#k`; T becomes a goal `all` of its pieces, and a task
`after` T comes after every piece. T's `after` holds for each piece; its window and max_latency hold for
T as a whole, from its first piece's start to its last piece's end, and an optional T is flown with all its
pieces or none (missions.planner.survey_groups). A recipe's reward and cost are shared
evenly among the pieces; its `consumes` is per second of surveying. A rover reaches a `ground: true`
area by straight roads from the nearest point a road touches (or its start) to each piece, and between
neighbouring pieces.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import replace

from missions.model import Goal, Map, Mission, Recipe, Road, Task, Window
from missions.survey.pieces import Flyer, Layout, flyers_of, layout_of, size_problems


def piece_name(task: str, k: int) -> str:
    return f"{task}#{k}"


def _with_fleet(task: Task, flyers: tuple[Flyer, ...]) -> Task:
    """The survey task remembering the fleet its pieces were cut for (a repair without one keeps the cut)."""
    assert task.survey is not None  # only survey tasks come here
    return replace(task, survey=replace(task.survey, fleet=flyers))


def expand_surveys(mission: Mission) -> tuple[Mission, list[tuple[str, str]]]:
    """The mission with each survey task replaced by its pieces, and (key path, message) problems."""
    surveys = {n: t for n, t in mission.tasks.items() if t.survey is not None}
    if not surveys:
        return mission, []
    problems = []
    for name, t in surveys.items():
        assert t.survey is not None
        if not flyers_of(mission, t.survey):
            problems.append(
                (
                    f"tasks.{name}.survey.service",
                    f"no vehicle can fly survey '{name}': none offers '{t.survey.service}' with a footprint in its "
                    f"sensors{'' if mission.areas[t.survey.area].ground else ' (rovers only on ground: true areas)'}",
                )
            )
        else:
            area = mission.areas[t.survey.area]
            problems += [
                (f"tasks.{name}.survey", m) for m in size_problems(area, t.survey, flyers_of(mission, t.survey))
            ]
    if problems:
        return mission, problems
    staged = replace(mission, surveys=surveys)
    layouts = {n: layout_of(staged, n) for n in surveys}
    surveys = {n: _with_fleet(t, layouts[n].flyers) for n, t in surveys.items()}
    staged = replace(staged, surveys=surveys)
    pieces = {n: [piece_name(n, p.index) for p in lay.pieces] for n, lay in layouts.items()}
    taken = set(mission.map.points) | set(mission.tasks) | set(mission.goals)
    for n, names in pieces.items():
        for p in names:
            if p in taken:
                problems.append((f"tasks.{n}", f"the name '{p}' of one of its pieces is already used"))
    if problems:
        return mission, problems
    tasks: dict[str, Task] = {}
    for name, t in mission.tasks.items():
        after = tuple(a for x in t.after for a in pieces.get(x, [x]))
        if name in layouts:
            for k, p in enumerate(pieces[name], start=1):
                tasks[p] = _piece(t, layouts[name], k, p, after)
        else:
            tasks[name] = replace(t, after=after)
    goals = dict(mission.goals)
    for n, names in pieces.items():
        goals[n] = Goal(name=n, op="all", children=tuple(names))
    return replace(staged, tasks=tasks, goals=goals, map=_map(mission, layouts)), []


def _piece(t: Task, layout: Layout, k: int, name: str, after: tuple[str, ...]) -> Task:
    count = len(layout.pieces)
    recipes = []
    for r in t.recipes:
        for f in layout.flyers:
            seconds = float(math.ceil(layout.seconds[(k, f.name)] - 1e-6))  # whole seconds: the grid stays 1 s
            recipes.append(
                Recipe(
                    name=f"{r.name}.{f.name}",
                    needs=r.needs,
                    duration=(seconds, seconds),
                    reward=r.reward / count,
                    cost=r.cost / count,
                    consumes={c: a * seconds for c, a in r.consumes.items()},
                    vehicle=f.name,
                )
            )
    # the task's window and max_latency hold for the whole survey, not each piece (planner.survey_groups)
    return replace(
        t,
        name=name,
        recipes=tuple(recipes),
        at=name,
        after=after,
        survey=None,
        piece=(t.name, k),
        window=Window(),
        max_latency=None,
    )


def _map(mission: Mission, layouts: dict[str, Layout]) -> Map:
    points = dict(mission.map.points)
    roads = list(mission.map.roads)
    on_roads = {p for r in mission.map.roads for p in (r.a, r.b)} | {
        v.start for v in mission.vehicles.values() if v.kind == "rover"
    }
    for n, lay in layouts.items():
        names = [piece_name(n, p.index) for p in lay.pieces]
        for p, shape in zip(names, lay.pieces, strict=True):
            points[p] = shape.point
        if not lay.area.ground or not on_roads:
            continue
        for p in names:
            near = min(sorted(on_roads), key=lambda q: math.dist(points[q], points[p]))
            roads.append(Road(a=near, b=p))
        roads += [Road(a=a, b=b) for a, b in itertools.pairwise(names)]
    return replace(mission.map, points=points, roads=tuple(roads))
