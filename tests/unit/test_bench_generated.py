"""The mission generator: deterministic from its seed, realistic in shape, feasible by construction."""

from __future__ import annotations

from missions.benchmarks.generated import GeneratedSpec, generate, suite
from missions.planner import PlannerConfig, plan
from missions.travel import TravelModel


def test_same_seed_same_mission_other_seed_other_mission() -> None:
    spec = GeneratedSpec(tasks=50, vehicles=10, seed=7)
    assert generate(spec) == generate(spec)
    assert generate(GeneratedSpec(tasks=50, vehicles=10, seed=8)) != generate(spec)


def test_missions_have_the_features_the_planner_must_handle() -> None:
    m = generate(GeneratedSpec(tasks=100, vehicles=20, seed=1))
    assert len(m.tasks) == 100 and len(m.vehicles) == 20
    assert {v.kind for v in m.vehicles.values()} == {"copter", "rover"}
    assert len({v.sysid for v in m.vehicles.values()}) == 20
    assert m.map.blocked and all(t.at in m.map.points for t in m.tasks.values())
    assert any(len(t.recipes) > 1 for t in m.tasks.values())
    assert any(t.optional for t in m.tasks.values()) and any(t.after for t in m.tasks.values())
    assert any(t.window.end or t.window.start for t in m.tasks.values())
    assert any(t.max_latency for t in m.tasks.values())
    assert all(v.colours for v in m.vehicles.values()) and any(v.consumables for v in m.vehicles.values())
    travel = TravelModel(m)  # the blocked road never cuts a point off for rovers
    rover = next(v for v in m.vehicles.values() if v.kind == "rover")
    assert all(travel.seconds(rover, "base", p) is not None for p in m.map.points)
    sizes = [(s.tasks, s.vehicles) for s in suite()]
    assert sizes[0] == (10, 4) and sizes[-1] == (200, 40)


def test_small_generated_missions_are_feasible() -> None:
    for spec in suite(seed=3, quick=True)[:2]:
        m = generate(spec)
        s = plan(m, PlannerConfig(time_limit=20.0, workers=1, seed=0, explain=False))
        assert s.status in ("optimal", "feasible")
        assert {t.task for t in s.tasks} | set(s.dropped) == set(m.tasks)
        assert all(m.tasks[name].optional for name in s.dropped)
