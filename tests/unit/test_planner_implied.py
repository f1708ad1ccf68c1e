"""Implied constraints and symmetry breaking (missions/planner/implied.py) keep every optimum."""

from __future__ import annotations

import itertools
import random

import pytest

from missions.model import Colour, Map, Mission, Origin, Recipe, Task, Vehicle, Weights
from missions.planner import PlannerConfig, plan
from missions.planner.capacity import group_capacity
from missions.planner.implied import interchangeable, relabel, service_groups
from missions.planner.model import PlanModel
from missions.schedule import Schedule, ScheduledTask

ONE = (Colour(name="one", capacity=1, uses=None),)


def _config(implied: bool) -> PlannerConfig:
    """One worker; `implied` switches the implied constraints and symmetry breaking on together."""
    return PlannerConfig(time_limit=30.0, workers=1, seed=0, explain=False, implied=implied, symmetry=implied)


def _vehicle(name: str, skills: tuple[str, ...], sysid: int) -> Vehicle:
    return Vehicle(
        name=name,
        kind="rover",
        sysid=sysid,
        link=f"udpin://127.0.0.1:{14550 + sysid}",
        start="depot",
        speed=1.0,
        services=dict.fromkeys(skills, 1),
        colours=ONE,
    )


def _mission(skills: list[tuple[str, ...]], acts: list[tuple[dict[str, int], int, tuple[str, ...]]]) -> Mission:
    """An MSPSP-like mission: vehicles lending one skill at a time, tasks needing skill multisets."""
    return Mission(
        name="implied",
        origin=Origin(lat=0.0, lon=0.0),
        weights=Weights(time=1.0, reward=0.0, cost=0.0),
        map=Map(points={"depot": (0.0, 0.0)}),
        vehicles={f"r{i}": _vehicle(f"r{i}", s, i + 1) for i, s in enumerate(skills)},
        tasks={
            f"t{j}": Task(name=f"t{j}", recipes=(Recipe(name="do", needs=n, duration=(d, d)),), after=a)
            for j, (n, d, a) in enumerate(acts)
        },
    )


def _random_mission(seed: int) -> Mission:
    """A random small mission every task of which some distinct vehicles can staff (drawn again until so)."""
    rnd = random.Random(seed)
    while True:
        m = _draw(rnd)
        if _staffable(m):
            return m


def _draw(rnd: random.Random) -> Mission:
    kinds = [("a",), ("b",), ("a", "b"), ("a", "c"), ("b", "c")]
    skills = [rnd.choice(kinds) for _ in range(rnd.randint(3, 5))]
    skills.append(skills[0])  # at least one interchangeable pair
    acts = []
    for j in range(rnd.randint(5, 7)):
        needs: dict[str, int] = {}
        for _ in range(rnd.randint(1, 2)):
            s = rnd.choice("abc")
            needs[s] = needs.get(s, 0) + 1
        after = tuple(f"t{p}" for p in range(j) if rnd.random() < 0.2)
        acts.append((needs, rnd.randint(1, 6), after))
    return _mission(skills, acts)


def _staffable(m: Mission) -> bool:
    """Every task's needs within what distinct vehicles can lend (else the mission is infeasible)."""
    vehicles = list(m.vehicles.values())
    for t in m.tasks.values():
        units = [s for s, q in t.recipes[0].needs.items() for _ in range(q)]
        if not any(
            all(units[k] in vehicles[i].services for k, i in enumerate(pick))
            for pick in itertools.permutations(range(len(vehicles)), len(units))
        ):
            return False
    return True


@pytest.mark.parametrize("seed", range(12))
def test_implied_constraints_keep_the_optimum_of_small_missions(seed: int) -> None:
    m = _random_mission(seed)
    plain = plan(m, _config(False))
    tight = plan(m, _config(True))
    assert plain.status == tight.status == "optimal"
    assert tight.makespan == plain.makespan


@pytest.mark.parametrize("seed", range(12))
def test_energy_bound_is_never_above_the_optimum(seed: int) -> None:
    m = _random_mission(seed)
    best = plan(m, _config(False)).makespan
    model = PlanModel(m, _config(True), None, explain=False)
    groups = [(s,) for s in "abc"] + service_groups(model) + [("a", "b", "c")]
    for g in groups:
        cap = group_capacity(model, g)
        area = sum(sum(t.recipes[0].needs.get(s, 0) for s in g) * t.recipes[0].duration[0] for t in m.tasks.values())
        assert cap == 0 or area / cap <= best


def test_a_shared_provider_pair_bounds_the_makespan_below_the_single_skills() -> None:
    # r0 lends a or b, r1 lends a, r2 lends b: at most 3 units of {a, b} at once, though a has 2
    # providers and b has 2; two tasks needing a and b each cannot both run beside a third
    m = _mission(
        [("a", "b"), ("a",), ("b",)],
        [({"a": 1, "b": 1}, 4, ()), ({"a": 1, "b": 1}, 4, ()), ({"a": 1}, 4, ())],
    )
    model = PlanModel(m, _config(True), None, explain=False)
    assert service_groups(model) == [("a", "b")]
    assert group_capacity(model, ("a", "b")) == 3
    assert plan(m, _config(True)).makespan == plan(m, _config(False)).makespan == 8


def test_symmetric_vehicles_are_found_and_others_are_not() -> None:
    m = _mission([("a",), ("a", "b"), ("a",), ("a", "b"), ("b",)], [({"a": 1}, 1, ())])
    model = PlanModel(m, _config(True), None, explain=False)
    assert interchangeable(model) == [["r0", "r2"], ["r1", "r3"]]


def test_symmetry_breaking_keeps_the_optimum_with_many_identical_vehicles() -> None:
    # 4 identical vehicles, 7 one-skill tasks of various lengths: the optimum is the bin packing's
    m = _mission([("a",)] * 4, [({"a": 1}, d, ()) for d in (5, 4, 4, 3, 3, 2, 2)])
    plain = plan(m, _config(False))
    tight = plan(m, _config(True))
    assert plain.status == tight.status == "optimal"
    assert tight.makespan == plain.makespan == 6
    # one worker returns the search's own plan: the vehicles' task vectors in decreasing order
    rows = [tuple(int(v in t.agents) for t in sorted(tight.tasks, key=lambda t: int(t.task[1:]))) for v in m.vehicles]
    assert rows == sorted(rows, reverse=True)


def test_relabel_sorts_interchangeable_vehicles_and_keeps_the_plan() -> None:
    m = _mission([("a",)] * 3, [({"a": 1}, 2, ()), ({"a": 1}, 2, ()), ({"a": 1}, 2, ())])
    model = PlanModel(m, _config(True), None, explain=False)
    tasks = tuple(
        ScheduledTask(task=f"t{j}", recipe="do", start=0.0, end=2.0, agents={v: {"a": 1}}, at=None)
        for j, v in enumerate(["r2", "r0", "r1"])
    )
    hint = Schedule(mission="implied", status="feasible", objective=0.0, makespan=2.0, solve_seconds=0.0, tasks=tasks)
    out = relabel(model, hint)
    assert [next(iter(t.agents)) for t in out.tasks] == ["r0", "r1", "r2"]  # t0 by the first vehicle, ...
    assert [(t.task, t.start, t.end) for t in out.tasks] == [(t.task, t.start, t.end) for t in tasks]


@pytest.mark.parametrize("seed", range(4))
def test_the_reproducible_plan_is_the_one_the_model_alone_gives(seed: int) -> None:
    # two workers: the re-solve drops what implied.py added, so the plan is as without it
    m = _random_mission(seed)
    two = {
        imp: plan(m, PlannerConfig(time_limit=30.0, workers=2, seed=0, explain=False, implied=imp, symmetry=imp))
        for imp in (False, True)
    }
    assert two[True].stats["reproducible"] and two[False].stats["reproducible"]
    assert two[True].tasks == two[False].tasks


def test_explaining_models_get_no_symmetry_breaking() -> None:
    # the explainer relaxes constraints one by one: vehicles interchangeable in the whole model
    # may not be in a relaxed one, so nothing is added there
    m = _mission([("a",)] * 3, [({"a": 1}, 2, ())])
    assert PlanModel(m, _config(True), None, explain=True).implied_constraints == []
    assert PlanModel(m, _config(True), None, explain=False).implied_constraints


def test_implied_constraints_and_symmetry_breaking_are_opt_in() -> None:
    m = _mission([("a",)] * 3, [({"a": 1}, 2, ()), ({"a": 1}, 3, ())])
    on = PlanModel(m, _config(True), None, explain=False)
    implied_only = PlanModel(m, PlannerConfig(workers=1, explain=False, implied=True), None, explain=False)
    off = PlanModel(m, PlannerConfig(workers=1, explain=False), None, explain=False)
    assert off.implied_constraints == [] and implied_only.implied_constraints
    assert not any("lex" in v.name for v in implied_only.m.proto.variables)
    assert any("lex" in v.name for v in on.m.proto.variables)
