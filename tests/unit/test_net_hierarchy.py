"""The hierarchical team plan and the agenticity hierarchy of the paper-like plan."""

from __future__ import annotations

import json

import networkx as nx
import pytest

from missions.errors import NetError
from missions.net.build import build_net
from missions.net.hierarchy import (
    agenticity,
    agenticity_hierarchy,
    format_team_plan,
    hierarchy_text,
    organisations,
    team_plan,
    to_dict,
)
from missions.net.samples import paper_schedule, pattern_nets


@pytest.fixture(scope="module")
def plan(paper_mission):
    return team_plan(build_net(paper_schedule(), paper_mission))


def test_every_leaf_place_appears_exactly_once(plan):
    assert sorted(plan.leaves()) == sorted(plan.net.places)
    assert len(set(plan.leaves())) == len(plan.leaves())
    assert nx.is_tree(plan.tree)


def test_subteams_read_like_the_paper(plan):
    assert dict(plan.subteams) == {"A": frozenset("abcd"), "AA": frozenset("ab"), "AB": frozenset("cd")}
    assert plan.node(plan.root).subteam == "A"
    assert plan.node("p:stereo").subteam == "AA"
    assert plan.node("p:reach_ridge").subteam == "AB"
    assert plan.node("p:scout").subteam == "a"
    assert plan.node("p:rendezvous").subteam == "A"
    # the copters' and the rovers' subplans are siblings under the whole team
    aa = plan.parent("p:stereo")
    while plan.node(aa).subteam == "AA" and plan.node(plan.parent(aa)).subteam == "AA":
        aa = plan.parent(aa)
    ab = plan.parent("p:reach_ridge")
    assert plan.parent(aa) == plan.parent(ab)


def test_time_spans_and_levels(plan):
    root = plan.node(plan.root)
    assert (root.start, root.end) == (0.0, 210.0)
    for nid in plan.walk():
        n = plan.node(nid)
        kids = plan.children(nid)
        if kids:
            assert n.start == min(plan.node(k).start for k in kids)
            assert n.end == max(plan.node(k).end for k in kids)
            assert n.agents == frozenset().union(*(plan.node(k).agents for k in kids))
            assert all(plan.node(k).depth == n.depth + 1 for k in kids)
    levels = plan.levels()
    assert levels[0] == (plan.root,)
    assert sum(len(level) for level in levels) == plan.tree.number_of_nodes()


def test_agenticity_hierarchy_follows_the_marking(plan):
    steps = organisations(plan)
    first = steps[0].hierarchy
    assert hierarchy_text(first) == "A[AA[a, b], AB[c, d]]"
    assert agenticity(first, "d", "A") == 2 and agenticity(first, "d", "AB") == 1
    assert agenticity(first, "AB", "AB") == 0
    with pytest.raises(NetError):
        agenticity(first, "d", "AA")
    meet = next(o for o in steps if o.time == 200).hierarchy
    assert hierarchy_text(meet) == "A[a, b, c, d]"
    assert agenticity(meet, "d", "A") == 1


def test_a_vehicle_in_two_subteams_at_once_makes_a_dag(paper_mission):
    # x works with y on `pair` and, meanwhile, with z on `relay`: x has two parents
    from missions.schedule import Schedule, ScheduledTask

    def t(name, start, end, *agents):
        return ScheduledTask(task=name, recipe=name, start=start, end=end, agents={a: {"s": 1} for a in agents})

    s = Schedule(
        mission="m",
        status="optimal",
        objective=0,
        makespan=20,
        solve_seconds=0,
        tasks=(t("pair", 0, 10, "x", "y"), t("relay", 2, 8, "x", "z"), t("end", 12, 20, "x", "y", "z")),
    )
    p = team_plan(build_net(s))
    marking = {"p:pair": frozenset("xy"), "p:relay": frozenset("z")}
    h = agenticity_hierarchy(p, marking)
    assert nx.is_directed_acyclic_graph(h)
    assert h.in_degree("x") == 2


def test_presentation(plan):
    text = format_team_plan(plan)
    assert text.splitlines()[0].startswith("A ")
    for leaf in plan.leaves():
        assert f" {plan.node(leaf).name} [" in text
    d = to_dict(plan)
    json.dumps(d)
    assert d["subteam"] == "A" and d["children"]


def test_block_is_part_of_the_tree():
    p = team_plan(pattern_nets()["block"])
    assert p.node(p.root).rule == "block"
    assert sorted(p.leaves()) == sorted(p.net.places)
    assert "BLOCK" in format_team_plan(p)
