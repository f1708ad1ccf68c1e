"""The planner's performance encodings keep its semantics (unary colours, travel groups)."""

from __future__ import annotations

from missions.model import Colour, Map, Mission, Origin, Recipe, Task, Vehicle, Weights, Window
from missions.planner import PlannerConfig, plan

CONFIG = PlannerConfig(time_limit=10.0, workers=1, seed=0, explain=False)


def _mission(tasks: dict[str, Task], vehicles: dict[str, Vehicle], points: dict | None = None) -> Mission:
    return Mission(
        name="t",
        origin=Origin(lat=0.0, lon=0.0),
        weights=Weights(time=1.0, reward=0.0, cost=0.0),
        map=Map(points=points or {"base": (0.0, 0.0)}),
        vehicles=vehicles,
        tasks=tasks,
    )


def _vehicle(name: str, sysid: int, speed: float = 1.0) -> Vehicle:
    return Vehicle(
        name=name,
        kind="copter",
        sysid=sysid,
        link="udpin://127.0.0.1:14550",
        start="base",
        speed=speed,
        services={"cam": 1, "radio": 1},
        colours=(Colour(name="one", capacity=1, uses=None),),
    )


def _task(name: str, needs: dict[str, int], d: tuple[float, float], **kw) -> Task:
    return Task(name=name, recipes=(Recipe(name="r", needs=needs, duration=d),), **kw)


def test_unary_colour_serialises_tasks_on_one_vehicle() -> None:
    m = _mission({"a": _task("a", {"cam": 1}, (5, 5)), "b": _task("b", {"radio": 1}, (5, 5))}, {"v": _vehicle("v", 1)})
    s = plan(m, CONFIG)
    assert s.makespan == 10  # camera and radio under one capacity-1 colour: one after the other


def test_zero_duration_task_may_sit_inside_another_under_a_unary_colour() -> None:
    # cumulative semantics: a task that takes no time uses no capacity (no-overlap would forbid it)
    m = _mission(
        {
            "a": _task("a", {"cam": 1}, (6, 6)),
            "b": _task("b", {"radio": 1}, (0, 0)),
            "c": _task("c", {"cam": 1}, (0, 0), window=Window(start=(3.0, 3.0))),
        },
        {"v": _vehicle("v", 1)},
    )
    s = plan(m, CONFIG)
    assert s.makespan == 6 and s.task("c").start == 3


def test_vehicles_with_equal_travel_times_are_still_each_kept_to_their_travel() -> None:
    pts = {"base": (0.0, 0.0), "p": (100.0, 0.0), "q": (100.0, 100.0)}
    m = _mission(
        {"a": _task("a", {"cam": 2}, (5, 5), at="p"), "b": _task("b", {"cam": 2}, (5, 5), at="q")},
        {"v": _vehicle("v", 1, speed=10.0), "w": _vehicle("w", 2, speed=10.0)},
        pts,
    )
    s = plan(m, CONFIG)
    first, second = sorted(s.tasks, key=lambda t: t.start)
    assert second.start >= first.end + 10  # both vehicles fly 100 m at 10 m/s between the tasks
