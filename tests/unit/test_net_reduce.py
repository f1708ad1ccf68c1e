"""The six reduction rules, each on its own pattern, combined on the paper plan, and the block fallback."""

from __future__ import annotations

import pytest

from missions.errors import NetError
from missions.net.analysis import check_invariants
from missions.net.build import build_net
from missions.net.names import leaves, parse_name
from missions.net.reduce import reduce_net
from missions.net.samples import net_from, paper_schedule, pattern_nets

EXPECTED = {
    "seq": "seq(a,b,c)",
    "par": "seq(s,par(p,q),e)",
    "alt": "seq(s,alt(r1,r2),e)",
    "arr": "seq(s1,par(seq(arr(p,s2),q),w),e)",
    "wdr": "seq(e,par(seq(q,wdr(p,s2)),w),s1)",
    "xfer": "seq(s,xfer(a1,b1,d,b2,a2),e)",
    "block": "block(s,seq(r1,e1),seq(r2,e2))",
}


@pytest.mark.parametrize("rule", sorted(EXPECTED))
def test_each_pattern_reduces_by_its_rule(rule):
    net = pattern_nets()[rule]
    assert check_invariants(net) == ()
    red = reduce_net(net)
    assert red.steps[0].rule == ("seq" if rule == "block" else rule)
    assert rule in [s.rule for s in red.steps]
    assert red.names[red.root] == EXPECTED[rule]
    assert sorted(leaves(parse_name(red.names[red.root]))) == sorted(net.places)
    assert bool(red.blocks) == (rule == "block")


def test_every_reduction_removes_places_and_ends_on_one():
    for net in pattern_nets().values():
        red = reduce_net(net)
        alive = set(net.places)
        for s in red.steps:
            assert set(s.children) <= alive and len(s.children) >= 2
            alive = (alive - set(s.children)) | {s.place}
        assert alive == {red.root}


def test_transfer_abbreviates_the_region_with_its_inner_transitions():
    red = reduce_net(pattern_nets()["xfer"])
    x = next(s for s in red.steps if s.rule == "xfer")
    assert set(x.absorbed) == {"t:a", "t:b"}
    assert set(x.children) == {"p:a1", "p:b1", "p:d", "p:b2", "p:a2"}


def test_choice_creates_the_fused_entry_and_exit():
    red = reduce_net(pattern_nets()["alt"])
    c = red.steps[0]
    assert set(c.absorbed) == {"t:1", "t:2", "t:3", "t:4"} and len(c.created) == 2


def test_combined_paper_plan_reduces_without_blocks(paper_mission):
    net = build_net(paper_schedule(), paper_mission)
    red = reduce_net(net)
    assert not red.blocks
    rules = {s.rule for s in red.steps}
    assert {"seq", "par"} <= rules
    root = parse_name(red.names[red.root])
    assert root.rule == "seq"
    assert sorted(leaves(root)) == sorted(net.places)


def test_a_block_inside_a_bigger_net_stays_local():
    # x and y each choose between two joint courses: two choice places deciding together
    net = net_from(
        {"s": "xy", "p": "x", "q": "y", "p1": "x", "p2": "x", "f": "xy", "e": "xy"},
        [
            (["s"], "0", ["p", "q"]),
            (["p"], "1", ["p1"]),
            (["p"], "2", ["p2"]),
            (["p1", "q"], "3", ["f"]),
            (["p2", "q"], "4", ["f"]),
            (["f"], "5", ["e"]),
        ],
    )
    red = reduce_net(net)
    assert len(red.blocks) == 1
    assert red.names[red.root] == "seq(s,block(p,q,p1,p2,seq(f,e)))"


def test_two_independent_teams_are_parallel():
    net = net_from({"a": "x", "b": "x", "c": "y", "d": "y"}, [(["a"], "1", ["b"]), (["c"], "2", ["d"])])
    red = reduce_net(net)
    assert red.names[red.root] == "par(seq(a,b),seq(c,d))"


def test_empty_net_is_refused():
    from missions.net.petri import make_net

    with pytest.raises(NetError):
        reduce_net(make_net(places={}, transitions={}, arcs=[], initial={}))
