"""Projection of the team plan onto agents (paper, example 2)."""

from __future__ import annotations

import pytest

from missions.errors import NetError
from missions.net.build import build_net
from missions.net.hierarchy import team_plan
from missions.net.projection import format_agent_plan, project
from missions.net.samples import paper_schedule


@pytest.fixture(scope="module")
def plan(paper_mission):
    return team_plan(build_net(paper_schedule(), paper_mission))


@pytest.mark.parametrize("v", list("abcd"))
def test_each_vehicle_sees_exactly_its_activities_and_the_composites_above(plan, v):
    ap = project(plan, v)
    mine = {p for p in plan.net.places if v in plan.net.place(p).agents}
    assert set(ap.leaves()) == mine
    shown = {p.node.id for level in ap.levels for p in level}
    above = {a for leaf in mine for a in plan.ancestors(leaf)}
    assert shown == mine | above
    for depth, level in enumerate(ap.levels):
        assert all(p.node.depth == depth for p in level)
        assert [p.node.start for p in level] == sorted(p.node.start for p in level)


def test_rover_d_deals_with_the_copters_through_its_subteam(plan):
    ap = project(plan, "d")
    inter = [(i.subteam, i.via) for level in ap.levels for p in level for i in p.interactions]
    assert ("AA", "AB") in inter  # AB interfaces with AA: d need not know what a and b do
    assert "scout (scout-ir)" not in format_agent_plan(ap)
    assert "reach_ridge" in format_agent_plan(ap)


def test_composite_agent_projection(plan):
    ap = project(plan, "AA")
    assert ap.composite and ap.members == frozenset("ab")
    assert set(ap.leaves()) >= {"p:stereo", "p:scout", "p:relay"}
    assert "p:reach_ridge" not in ap.leaves()
    assert any(p.own and p.node.subteam == "AA" for level in ap.levels for p in level)


def test_unknown_agent(plan):
    with pytest.raises(NetError, match="no agent"):
        project(plan, "zz")
