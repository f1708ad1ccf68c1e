"""The plan net of a schedule: places, fused transitions, colours, firing, incidence, invariants, replay."""

from __future__ import annotations

import numpy as np
import pytest

from missions.errors import NetError
from missions.net.analysis import check_invariants, incidence, p_invariant, state_equation
from missions.net.build import build_net
from missions.net.petri import enabled, fire, organisation, replay, route, routes, side_places
from missions.net.samples import paper_schedule
from missions.schedule import Schedule, ScheduledTask, TravelLeg


@pytest.fixture(scope="module")
def net(paper_mission):
    return build_net(paper_schedule(), paper_mission)


def _sched(*tasks: ScheduledTask, travel: tuple[TravelLeg, ...] = (), makespan: float | None = None) -> Schedule:
    return Schedule(
        mission="m",
        status="optimal",
        objective=0.0,
        solve_seconds=0.0,
        tasks=tasks,
        travel=travel,
        makespan=makespan if makespan is not None else max(t.end for t in tasks),
    )


def _task(name: str, start: float, end: float, *agents: str, at: str | None = None) -> ScheduledTask:
    return ScheduledTask(
        task=name, recipe=f"{name}-r", start=start, end=end, at=at, agents={a: {"s": 1} for a in agents}
    )


def test_places_are_tasks_transits_starts_and_ends(net):
    kinds = {p: net.place(p).kind for p in net.places}
    assert {p for p, k in kinds.items() if k == "task"} == {
        "p:scout",
        "p:reach_ridge",
        "p:relay",
        "p:stereo",
        "p:rendezvous",
    }
    assert {p for p, k in kinds.items() if k == "start"} == {f"p:start:{v}" for v in "abcd"}
    assert {p for p, k in kinds.items() if k == "end"} == {f"p:end:{v}" for v in "abcd"}
    assert net.place("p:transit:c:1").path == ("base", "bridge", "ridge")
    assert net.initial == {f"p:start:{v}": frozenset({v}) for v in "abcd"}


def test_transitions_fuse_the_vehicles_that_change_together(net):
    by_inputs = {frozenset(net.pre(t)): t for t in net.transitions}
    meet = by_inputs[frozenset({"p:transit:a:3", "p:transit:b:2", "p:transit:c:2", "p:transit:d:2"})]
    assert net.post(meet) == {"p:rendezvous": frozenset("abcd")}
    assert net.transition(meet).agents == frozenset("abcd")
    assert net.transition(meet).time == 200
    # b does relay and stereo over the same span: its token forks into both and joins back
    (t,) = [t for t in net.transitions if "p:stereo" in net.post(t)]
    assert net.post(t) == {"p:stereo": frozenset("ab"), "p:relay": frozenset("b")}
    times = [net.transition(t).time for t in net.transitions]
    assert times == sorted(times)


def test_paper_net_is_sound(net):
    assert check_invariants(net) == ()
    y = p_invariant(net, "b")
    assert y["p:relay"] == y["p:stereo"] == 0.5 and y["p:rendezvous"] == 1


def test_incidence_matrix_and_state_equation(net):
    inc = incidence(net)
    assert inc.C.shape == (4, len(net.places), len(net.transitions))
    # every column of the P/T matrix sums to zero except at forks/joins of a bundle
    y = np.array([float(p_invariant(net, "a").get(p, 0)) for p in inc.places])
    assert np.allclose(y @ inc.C[inc.colours.index("a")], 0)
    every_once = dict.fromkeys(net.transitions, 1)
    final = state_equation(net, net.initial, every_once)
    assert final == {f"p:end:{v}": frozenset({v}) for v in "abcd"}
    with pytest.raises(NetError):
        state_equation(net, net.initial, {net.transitions[-1]: 1})  # fires rendezvous' end before it starts


def test_firing_rule_with_guards_and_time(net):
    m = dict(net.initial)
    t_meet = next(t for t in net.transitions if "p:rendezvous" in net.post(t))
    assert not enabled(net, m, t_meet)
    with pytest.raises(NetError, match="not enabled"):
        fire(net, m, t_meet)
    t_a = next(t for t in net.transitions if "p:start:a" in net.pre(t))
    assert enabled(net, m, t_a)
    m2 = fire(net, m, t_a)
    assert "p:start:a" not in m2 and m2["p:transit:a:1"] == frozenset("a")
    assert m == dict(net.initial)  # markings are values: firing returns a new one
    t_scout = next(t for t in net.transitions if "p:scout" in net.post(t))
    assert not enabled(net, m2, t_scout, now=10.0) and enabled(net, m2, t_scout, now=49.0)


def test_replay_gives_the_organisation_at_each_marking(net):
    steps = replay(net)
    assert steps[0].transition is None
    assert len(steps) == len(net.transitions) + 1
    assert [s.time for s in steps] == sorted(s.time for s in steps)
    at_stereo = next(s for s in steps if "p:stereo" in s.marking)
    org = dict(at_stereo.organisation)
    assert org["p:stereo"] == frozenset("ab") and org["p:relay"] == frozenset("b")
    assert steps[-1].marking == {f"p:end:{v}": frozenset({v}) for v in "abcd"}
    assert organisation(net, steps[-1].marking) == tuple((f"p:end:{v}", frozenset({v})) for v in "abcd")


def test_route_lists_each_vehicles_places_and_transitions_in_time_order(net):
    r = route(net, "c")
    assert r[0] == "p:start:c" and r[-1] == "p:end:c"
    assert [n for n in r if n.startswith("p:")] == [
        "p:start:c",
        "p:transit:c:1",
        "p:reach_ridge",
        "p:transit:c:2",
        "p:rendezvous",
        "p:end:c",
    ]
    assert all(n.startswith("t:") for n in r[1::2][:2])
    b = route(net, "b")
    i = b.index("p:relay")
    assert b[i + 1] == "p:stereo" and b[i + 2].startswith("t:")  # a bundle: consecutive places
    assert set(routes(net)) == set("abcd")
    with pytest.raises(NetError):
        route(net, "zz")


def test_partly_overlapping_tasks_make_a_side_participant():
    s = _sched(_task("long", 0, 10, "x", "y"), _task("short", 2, 6, "x", "z"))
    net = build_net(s)
    assert net.place("p:short").side == frozenset("x")
    assert net.place("p:short").tokens == frozenset("z")
    assert side_places(net, "x") == ("p:short",)
    assert check_invariants(net) == ()


def test_a_task_whose_vehicles_are_all_busy_moves_one_token_there():
    s = _sched(_task("team", 0, 10, "x", "y"), _task("solo", 2, 6, "x"))
    net = build_net(s)
    assert net.place("p:solo").tokens == frozenset("x")
    assert net.place("p:team").side == frozenset("x")
    assert check_invariants(net) == ()


def test_a_vehicle_alone_in_two_partly_overlapping_tasks_forks_its_token_into_lanes():
    s = _sched(_task("one", 0, 10, "x"), _task("two", 2, 14, "x"))
    net = build_net(s)
    assert net.place("p:one").tokens == net.place("p:two").tokens == frozenset("x")
    assert check_invariants(net) == ()
    r = route(net, "x")
    ts = [n for n in r if n.startswith("t:")]
    assert [net.transition(t).time for t in ts] == [0, 2, 10, 14]  # fork, two begins, one ends, join
    marking = [step.marking for step in replay(net)]
    assert any({"p:one", "p:two"} <= set(m) for m in marking), "x is in both tasks at once"
    assert all(net.place(p).kind == "end" for p in marking[-1])


def test_unused_vehicle_of_the_mission_still_gets_a_token(paper_mission):
    s = _sched(_task("scout", 0, 5, "a", at="hill"))
    net = build_net(s, paper_mission)
    assert set(net.colours) == set("abcd")
    assert route(net, "d") == ("p:start:d", route(net, "d")[1], "p:end:d")
    assert check_invariants(net) == ()


def test_schedule_naming_unknown_vehicles_is_refused(paper_mission):
    with pytest.raises(NetError, match="does not list"):
        build_net(_sched(_task("x", 0, 1, "ghost")), paper_mission)


def test_invariant_check_finds_a_vehicle_left_behind(net):
    import networkx as nx

    from missions.net.petri import PlanNet

    g = nx.DiGraph(net.graph)
    t = next(t for t in net.transitions if "p:rendezvous" in net.post(t))
    g.edges[t, "p:rendezvous"]["colours"] = frozenset("abc")  # d vanishes
    broken = PlanNet(graph=g, colours=net.colours, initial=net.initial, mission=net.mission)
    problems = check_invariants(broken)
    assert any("colour d" in p for p in problems)
    assert any("p:rendezvous" in p for p in problems)


def test_zero_length_tasks_in_a_row_get_their_own_transitions():
    # u2 goes from t0 to t2 while u1 does the instantaneous t1 in between: u2 waits a moment
    s = _sched(
        _task("t0", 0, 0, "u1", "u2", at="p0"), _task("t1", 0, 0, "u1", at="p1"), _task("t2", 0, 0, "u1", "u2", at="p2")
    )
    net = build_net(s)
    assert check_invariants(net) == ()
    assert any(p.startswith("p:wait:u2") for p in net.places)
    assert replay(net)[-1].marking == {"p:end:u1": frozenset({"u1"}), "p:end:u2": frozenset({"u2"})}


@pytest.mark.parametrize(
    "tasks",
    [
        (_task("a", 5, 2, "x"),),
        (_task("a", float("nan"), 2, "x"),),
        (_task("a", 0, 1, "x"), _task("a", 2, 3, "x")),
        (ScheduledTask(task="a", recipe="r", start=0, end=1, agents={}),),
    ],
)
def test_hostile_schedules_are_refused_clearly(tasks):
    with pytest.raises(NetError):
        build_net(_sched(*tasks, makespan=5))
