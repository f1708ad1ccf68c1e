"""Property: on random small missions, every plan the planner returns satisfies the independent checker."""

from __future__ import annotations

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from missions import (
    Colour,
    Goal,
    Map,
    Mission,
    Origin,
    PlanningError,
    Recipe,
    Road,
    Task,
    Vehicle,
    Weights,
    Window,
)
from missions.planner import PlannerConfig, plan
from tests.plan_checker import check

SERVICES = ("cam", "radio", "drive", "fly")
POINTS = {"s": (0.0, 0.0), "p1": (60.0, 0.0), "p2": (0.0, 80.0), "p3": (90.0, 90.0)}
ROADS = (Road(a="s", b="p1"), Road(a="p1", b="p3"), Road(a="s", b="p2"), Road(a="p2", b="p3", length=200.0))


@st.composite
def missions(draw) -> Mission:
    nveh = draw(st.integers(1, 3))
    vehicles = {}
    for i in range(nveh):
        kind = draw(st.sampled_from(["copter", "rover"]))
        services = {
            s: draw(st.integers(1, 2)) for s in draw(st.sets(st.sampled_from(SERVICES), min_size=1, max_size=3))
        }
        colours = ()
        if len(services) > 1 and draw(st.booleans()):
            colours = (Colour(name="power", capacity=draw(st.integers(1, 2)), uses=None),)
        consumables = {"battery": float(draw(st.integers(20, 100)))} if draw(st.booleans()) else {}
        vehicles[f"v{i}"] = Vehicle(
            name=f"v{i}",
            kind=kind,
            sysid=i + 1,
            link="udpin://127.0.0.1:14550",
            start="s",
            speed=float(draw(st.integers(2, 10))),
            services=services,
            colours=colours,
            consumables=consumables,
        )
    offered = sorted({s for v in vehicles.values() for s in v.services})
    ntask = draw(st.integers(1, 5))
    # times in whole seconds, or in tenths (the planner's grid then follows: docs/design.md, times as written)
    unit = draw(st.sampled_from([1.0, 0.1, 0.5]))

    def time(lo: int, hi: int) -> float:
        return round(draw(st.integers(round(lo / unit), round(hi / unit))) * unit, 3)

    tasks = {}
    for j in range(ntask):
        recipes = []
        for k in range(draw(st.integers(1, 2))):
            needs = {
                s: draw(st.integers(1, 2)) for s in draw(st.sets(st.sampled_from(offered), min_size=1, max_size=2))
            }
            lo = time(1, 20)
            recipes.append(
                Recipe(
                    name=f"r{k}",
                    needs=needs,
                    duration=(lo, round(lo + time(0, 10), 3)),
                    reward=float(draw(st.integers(0, 5))),
                    cost=float(draw(st.integers(0, 5))),
                    consumes={"battery": 15.0} if draw(st.booleans()) else {},
                )
            )
        after = tuple(f"t{i}" for i in range(j) if draw(st.booleans()))
        window = Window()
        if draw(st.booleans()):
            window = Window(start=(time(0, 10), time(50, 400)))
        elif draw(st.booleans()):
            window = Window(end=(time(0, 30), time(60, 500)))
        tasks[f"t{j}"] = Task(
            name=f"t{j}",
            recipes=tuple(recipes),
            at=draw(st.sampled_from([None, "s", "p1", "p2", "p3"])),
            after=after,
            window=window,
            optional=draw(st.booleans()),
            max_latency=time(5, 100) if draw(st.booleans()) else None,
        )
    goals = {}
    if ntask > 1 and draw(st.booleans()):  # a root over some tasks, and maybe a sub-goal over others
        names = list(tasks)
        kids = draw(st.lists(st.sampled_from(names), min_size=1, max_size=ntask, unique=True))
        rest = [n for n in names if n not in kids]
        if rest and draw(st.booleans()):
            sub = draw(st.lists(st.sampled_from(rest), min_size=1, max_size=len(rest), unique=True))
            goals["sub"] = Goal(name="sub", op=draw(st.sampled_from(["all", "any"])), children=tuple(sub))
            kids.append("sub")
        goals["root"] = Goal(name="root", op=draw(st.sampled_from(["all", "any"])), children=tuple(kids))
    return Mission(
        name="random",
        origin=Origin(lat=43.0, lon=1.0),
        weights=Weights(time=1.0, reward=5.0, cost=1.0),
        map=Map(points=POINTS, roads=ROADS),
        vehicles=vehicles,
        tasks=tasks,
        goals=goals,
    )


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow], derandomize=True)
@given(missions())
def test_every_plan_satisfies_every_constraint(mission):
    try:
        s = plan(mission, PlannerConfig(time_limit=5, workers=1, seed=0, explain=False))
    except PlanningError as e:
        assert e.status in ("infeasible", "unknown")
        return
    assert check(mission, s) == []


def test_the_checker_catches_a_broken_plan(paper_mission):
    from dataclasses import replace

    s = plan(paper_mission, PlannerConfig(time_limit=10, workers=1, seed=0))
    stereo = s.task("stereo")
    early = replace(stereo, start=0.0, end=stereo.end - stereo.start)
    broken = replace(s, tasks=tuple(early if t.task == "stereo" else t for t in s.tasks))
    found = check(paper_mission, broken)
    assert any("before reach_ridge ends" in b for b in found)
    assert any("cannot be at ridge" in b for b in found)
