"""Properties of the plan net and its reduction on random schedules (hypothesis)."""

from __future__ import annotations

import os

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from lxml import etree

from missions.errors import NetError
from missions.net.analysis import check_invariants
from missions.net.build import build_net
from missions.net.hierarchy import organisations, team_plan
from missions.net.names import format_name, leaves, parse_name
from missions.net.petri import replay, route
from missions.net.pnml import to_pnml
from missions.net.projection import project
from missions.schedule import Schedule, ScheduledTask, TravelLeg

VEHICLES = ("u1", "u2", "g1", "g2")


@st.composite
def schedules(draw, overlaps: bool = True) -> Schedule:
    """Random but consistent schedules: each vehicle's tasks follow one another, some over one span,
    and (with `overlaps`) a vehicle's solo task partly overlapping one it does, at the same point."""
    fleet = VEHICLES[: draw(st.integers(1, len(VEHICLES)))]
    ready = dict.fromkeys(fleet, 0.0)
    tasks: list[ScheduledTask] = []
    travel: list[TravelLeg] = []
    for k in range(draw(st.integers(1, 7))):
        agents = sorted(draw(st.sets(st.sampled_from(fleet), min_size=1)))
        start = max(ready[v] for v in agents) + draw(st.integers(0, 3))
        end = start + draw(st.integers(0, 4))
        for v in agents:
            if start > ready[v] and draw(st.booleans()):
                travel.append(
                    TravelLeg(agent=v, origin="p0", to=f"p{k}", start=ready[v], end=start, path=("p0", f"p{k}"))
                )
            ready[v] = end
        tasks.append(
            ScheduledTask(
                task=f"t{k}", recipe="r", start=start, end=end, at=f"p{k}", agents={v: {"s": 1} for v in agents}
            )
        )
        if draw(st.integers(0, 3)) == 0:  # a second task over the same span by some of them
            some = agents[: draw(st.integers(1, len(agents)))]
            tasks.append(
                ScheduledTask(
                    task=f"t{k}b", recipe="r", start=start, end=end, at=f"p{k}", agents={v: {"s": 1} for v in some}
                )
            )
        if overlaps and end > start + 1 and draw(st.integers(0, 2)) == 0:  # the paper's service aggregate
            v = agents[0]
            lo = start + draw(st.integers(1, int(end - start) - 1))
            tasks.append(
                ScheduledTask(
                    task=f"t{k}c",
                    recipe="r",
                    start=lo,
                    end=end + draw(st.integers(1, 3)),
                    at=f"p{k}",
                    agents={v: {"t": 1}},
                )
            )
            ready[v] = tasks[-1].end
    return Schedule(
        mission="random",
        status="feasible",
        objective=0.0,
        solve_seconds=0.0,
        tasks=tuple(tasks),
        travel=tuple(travel),
        makespan=max(t.end for t in tasks),
    )


# NET_EXAMPLES=300 for a longer hunt than the default run
SETTINGS = settings(
    max_examples=int(os.environ.get("NET_EXAMPLES", "60")), deadline=None, suppress_health_check=[HealthCheck.too_slow]
)


@SETTINGS
@given(schedules())
def test_invariants_hold_and_the_replay_ends_with_every_vehicle_done(s):
    net = build_net(s)
    assert check_invariants(net) == ()
    final = replay(net)[-1].marking
    assert {c for cs in final.values() for c in cs} == set(net.colours)
    assert all(net.place(p).kind == "end" for p in final)


@SETTINGS
@given(schedules())
def test_every_leaf_place_appears_once_and_names_round_trip(s):
    net = build_net(s)
    plan = team_plan(net)
    assert sorted(plan.leaves()) == sorted(net.places)
    for name in plan.reduction.names.values():
        assert format_name(parse_name(name)) == name
    root = parse_name(plan.reduction.names[plan.root]) if plan.root in plan.reduction.names else None
    if root is not None:
        assert sorted(leaves(root)) == sorted(net.places)
    for o in organisations(plan):
        assert set(net.colours) <= set(o.hierarchy)  # every vehicle is somewhere in the organisation


@SETTINGS
@given(schedules())
def test_routes_projection_and_pnml_agree_with_the_net(s):
    net = build_net(s)
    plan = team_plan(net)
    for v in net.colours:
        r = route(net, v)
        assert {n for n in r if n.startswith("p:")} == {p for p in net.places if v in net.place(p).tokens}
        times = [net.transition(t).time for t in r if t.startswith("t:")]
        assert times == sorted(times)
        assert set(project(plan, v).leaves()) == {p for p in net.places if v in net.place(p).agents}
    etree.fromstring(to_pnml(net).encode("utf-8"))


def _mission(fleet: tuple[str, ...], task: str):
    from missions.model import Event, Map, Mission, Origin, Vehicle, Weights

    vehicles = {
        v: Vehicle(
            name=v, kind="copter", sysid=i + 1, link="udpin://127.0.0.1:14550", start="p0", speed=1.0, services={"s": 1}
        )
        for i, v in enumerate(fleet)
    }
    return Mission(
        name="random",
        origin=Origin(lat=0.0, lon=0.0),
        weights=Weights(),
        map=Map(),
        vehicles=vehicles,
        tasks={},
        events=(Event(name="e", kind="predicted", task=task),),
    )


@st.composite
def branched(draw):
    """A schedule, one of its tasks as a predicted event's, and an alternative sharing the prefix."""
    main = draw(schedules(overlaps=False))
    t = draw(st.sampled_from(main.tasks))
    tau = t.end
    extra_len = draw(st.integers(0, 3))
    delta = extra_len + draw(st.integers(0, 2))
    kept = [x for x in main.tasks if x.start < tau or (x.end <= tau)]
    moved = [
        ScheduledTask(task=x.task, recipe=x.recipe, start=x.start + delta, end=x.end + delta, at=x.at, agents=x.agents)
        for x in main.tasks
        if x not in kept
    ]
    extra = ScheduledTask(task="extra", recipe="r", start=tau, end=tau + extra_len, at="px", agents=dict(t.agents))
    tasks = (*kept, extra, *moved)
    alt = Schedule(
        mission="random",
        status="feasible",
        objective=0.0,
        solve_seconds=0.0,
        tasks=tasks,
        travel=tuple(leg for leg in main.travel if leg.end <= tau),
        makespan=max(x.end for x in tasks),
    )
    fleet = tuple(sorted({v for x in tasks for v in x.agents}))
    return main, alt, _mission(fleet, t.task)


@SETTINGS
@given(branched())
def test_choice_branches_keep_the_invariants_and_the_leaves(case):
    main, alt, mission = case
    try:
        net = build_net(main, mission, branches={"e": alt})
    except NetError as e:
        # legitimate refusals only: the generator may move a travel leg that had begun
        assert "executed prefix" in str(e)
        return
    assert net.choices["e"]
    assert check_invariants(net) == ()
    for branch in (None, "e"):
        final = replay(net, branch=branch)[-1].marking
        assert {c for cs in final.values() for c in cs} == set(net.colours)
    plan = team_plan(net)
    assert sorted(plan.leaves()) == sorted(net.places)
    for name in plan.reduction.names.values():
        assert format_name(parse_name(name)) == name
