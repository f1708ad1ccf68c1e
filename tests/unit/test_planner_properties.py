"""Property: on random small missions, every plan the planner returns satisfies the independent checker."""

from __future__ import annotations

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from missions import (
    Colour,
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
        services = {s: draw(st.integers(1, 2)) for s in draw(st.sets(st.sampled_from(SERVICES), min_size=1, max_size=3))}
        colours = ()
        if len(services) > 1 and draw(st.booleans()):
            colours = (Colour(name="power", capacity=draw(st.integers(1, 2)), uses=None),)
        consumables = {"battery": float(draw(st.integers(20, 100)))} if draw(st.booleans()) else {}
        vehicles[f"v{i}"] = Vehicle(name=f"v{i}", kind=kind, sysid=i + 1, link="udpin://127.0.0.1:14550",
                                    start="s", speed=float(draw(st.integers(2, 10))), services=services,
                                    colours=colours, consumables=consumables)
    offered = sorted({s for v in vehicles.values() for s in v.services})
    ntask = draw(st.integers(1, 5))
    tasks = {}
    for j in range(ntask):
        recipes = []
        for k in range(draw(st.integers(1, 2))):
            needs = {s: draw(st.integers(1, 2)) for s in draw(st.sets(st.sampled_from(offered), min_size=1, max_size=2))}
            lo = draw(st.integers(1, 20))
            recipes.append(Recipe(name=f"r{k}", needs=needs, duration=(float(lo), float(lo + draw(st.integers(0, 10)))),
                                  reward=float(draw(st.integers(0, 5))), cost=float(draw(st.integers(0, 5))),
                                  consumes={"battery": 15.0} if draw(st.booleans()) else {}))
        after = tuple(f"t{i}" for i in range(j) if draw(st.booleans()))
        window = Window(start=(0.0, float(draw(st.integers(50, 400))))) if draw(st.booleans()) else Window()
        tasks[f"t{j}"] = Task(name=f"t{j}", recipes=tuple(recipes), at=draw(st.sampled_from([None, "s", "p1", "p2", "p3"])),
                              after=after, window=window, optional=draw(st.booleans()),
                              max_latency=float(draw(st.integers(5, 100))) if draw(st.booleans()) else None)
    return Mission(name="random", origin=Origin(lat=43.0, lon=1.0), weights=Weights(time=1.0, reward=5.0, cost=1.0),
                   map=Map(points=POINTS, roads=ROADS), vehicles=vehicles, tasks=tasks)


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow], derandomize=True)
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
