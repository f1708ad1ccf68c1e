"""Place and transition ids: the constructors' text parses back into its parts, and agrees with every net built."""

from __future__ import annotations

import pytest

from missions.loader import parse_mission
from missions.net import ids
from missions.net.build import build_net
from missions.net.samples import paper_schedule
from missions.schedule import Schedule, ScheduledTask
from tests.unit.test_net_choice import ALT, MAIN, MISSION


def test_each_constructor_parses_back_into_its_parts():
    cases = [
        (ids.place("stereo"), dict(kind="task", task="stereo", branch=None)),
        (ids.place("stereo", "blurred"), dict(kind="task", task="stereo", branch="blurred")),
        (ids.start("a"), dict(kind="start", vehicle="a")),
        (ids.transit("a:1", 3), dict(kind="transit", vehicle="a:1", index="3")),  # a ':' in a vehicle's name
        (ids.transit("a", 2, "lost"), dict(kind="transit", vehicle="a", index="2", branch="lost")),
        (ids.end("b"), dict(kind="end", vehicle="b", branch=None)),
        (ids.lane("x", 1, 2), dict(kind="lane", vehicle="x", index="1:2")),
        (ids.wait("u2", 4, "ev"), dict(kind="wait", vehicle="u2", index="4", branch="ev")),
        (ids.transition(7), dict(kind="transition", index="7")),
        (ids.transition("c3", "in"), dict(kind="transition", index="c3:in")),
    ]
    for text, parts in cases:
        node = ids.parse(text)
        assert node.text == text
        for key, want in parts.items():
            assert getattr(node, key) == want, (text, key)
        assert node.is_transition == (parts["kind"] == "transition") != node.is_place
        assert ids.is_place(text) == node.is_place and ids.is_transition(text) == node.is_transition
    assert ids.parse(ids.place("start")).kind == "task"  # a task called "start" is no vehicle's start
    assert ids.is_transit(ids.transit("a", 1)) and not ids.is_transit(ids.place("transit_check"))
    assert ids.label(ids.place("scout")) == "scout" and ids.label("seq(a,b)") == "seq(a,b)"
    assert sorted([ids.transition(10), ids.transition(2)], key=ids.order_key) == [ids.transition(2), ids.transition(10)]


def test_branches_copy_every_place_but_the_shared_end():
    assert ids.branched(ids.end("a"), "lost") == ids.end("a")
    assert ids.parse(ids.branched(ids.lane("a", 1, 2), "lost")).branch == "lost"
    assert ids.branched(ids.place("look"), "blurred") == ids.place("look", "blurred")


def test_text_that_is_no_id_is_refused_and_points_of_the_moment_are_not_nodes():
    for bad in ("", "stereo", "x:stereo", "@a:10"):
        with pytest.raises(ValueError, match="not a place or transition id"):
            ids.parse(bad)
    assert ids.is_here(ids.here("a", 12.4)) and ids.here("a", 12.4) == "@a:12"
    assert not ids.is_here("ford")


def _t(name: str, start: float, end: float, *agents: str, at: str | None = None) -> ScheduledTask:
    return ScheduledTask(task=name, recipe=name, start=start, end=end, agents={a: {"s": 1} for a in agents}, at=at)


def _s(*tasks: ScheduledTask) -> Schedule:
    return Schedule(
        mission="m", status="optimal", objective=0.0, solve_seconds=0.0, tasks=tasks, makespan=max(t.end for t in tasks)
    )


# lane and wait places are waiting places of a vehicle: their PlaceInfo kind is "transit"
INFO_KIND = {"task": "task", "start": "start", "end": "end", "transit": "transit", "lane": "transit", "wait": "transit"}


@pytest.mark.parametrize("which", ["paper", "lanes", "waits", "branch"])
def test_every_node_of_a_built_net_parses_as_its_place_info_says(which, paper_mission):
    if which == "paper":
        net = build_net(paper_schedule(), paper_mission)
    elif which == "lanes":
        net = build_net(_s(_t("one", 0, 10, "x"), _t("two", 2, 14, "x")))
    elif which == "waits":
        tasks = (
            _t("t0", 0, 0, "u1", "u2", at="p0"),
            _t("t1", 0, 0, "u1", at="p1"),
            _t("t2", 0, 0, "u1", "u2", at="p2"),
        )
        net = build_net(_s(*tasks))
    else:
        net = build_net(MAIN, parse_mission(MISSION), branches={"blurred": ALT})
    kinds = set()
    for pid in net.places:
        node, info = ids.parse(pid), net.place(pid)
        kinds.add(node.kind)
        assert node.is_place and INFO_KIND[node.kind] == info.kind, pid
        assert node.branch == info.branch, pid
        if node.is_task:
            assert node.task == info.task, pid
        else:
            assert node.vehicle is not None and info.agents == {node.vehicle}, pid
    for tid in net.transitions:
        assert ids.parse(tid).is_transition
    want = {"paper": {"task", "start", "end", "transit"}, "lanes": {"lane"}, "waits": {"wait"}, "branch": {"task"}}
    assert want[which] <= kinds
    if which == "branch":
        assert any(ids.parse(p).branch == "blurred" for p in net.places)
