"""PNML positions: time left to right, a lane per vehicle, no two places or transitions on the same spot."""

from __future__ import annotations

import xml.etree.ElementTree as ET

import pytest

from missions.net.build import build_net
from missions.net.pnml import PNML_NS, layout, to_pnml
from missions.net.samples import paper_schedule, pattern_nets

Q = f"{{{PNML_NS}}}"


def nets(paper_mission):
    return {"paper": build_net(paper_schedule(), paper_mission), **pattern_nets()}


@pytest.fixture(scope="module")
def all_nets(paper_mission):
    return nets(paper_mission)


def test_no_two_nodes_share_a_position_in_the_pnml_document(all_nets):
    for name, net in all_nets.items():
        doc = ET.fromstring(to_pnml(net))
        spots = [(p.get("x"), p.get("y")) for p in doc.iter(f"{Q}position")]
        assert len(spots) == len(net.places) + len(net.transitions), name
        assert len(set(spots)) == len(spots), f"{name}: nodes on top of each other"


def test_time_flows_left_to_right_along_every_arc(all_nets):
    for name, net in all_nets.items():
        pos = layout(net)
        for src, dst in net.graph.edges():
            assert pos[src][0] < pos[dst][0], f"{name}: {src} -> {dst} goes back"


def test_transitions_at_one_instant_share_a_column_and_each_vehicle_has_its_lane(all_nets):
    net = all_nets["paper"]
    pos = layout(net)
    by_time: dict[float, set[float]] = {}
    for t in net.transitions:
        if not any(
            net.transition(u).time == net.transition(t).time
            for p in net.graph.predecessors(t)
            for u in net.graph.predecessors(p)
        ):
            by_time.setdefault(net.transition(t).time, set()).add(pos[t][0])
    assert all(len(xs) == 1 for xs in by_time.values()), by_time
    times = sorted(by_time)
    assert [next(iter(by_time[t])) for t in times] == sorted(next(iter(by_time[t])) for t in times)
    lane_y = {}
    for p in net.places:
        info = net.place(p)
        if len(info.tokens) == 1 and not info.branch and info.kind in ("start", "end"):
            lane_y[next(iter(info.tokens))] = pos[p][1]
    assert [lane_y[c] for c in net.colours] == sorted(lane_y.values())  # lanes in the net's colour order
    assert len(set(lane_y.values())) == len(net.colours)
    for p in net.places:  # a vehicle's own places stay on its lane, unless they share a spot
        info = net.place(p)
        if len(info.tokens) == 1 and not info.branch:
            assert pos[p][1] >= lane_y[next(iter(info.tokens))]
