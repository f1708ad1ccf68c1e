"""Algebraic names of reduced places: canonical text and parser, round trip."""

from __future__ import annotations

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from missions.net.names import RULES, Leaf, Op, PlaceNameError, format_name, leaves, parse_name


def test_examples():
    e = parse_name("seq(start:a, par(scout, 'odd (id), here'), 'x''y')")
    assert e == Op(
        rule="seq",
        children=(
            Leaf(id="p:start:a"),
            Op(rule="par", children=(Leaf(id="p:scout"), Leaf(id="odd (id), here"))),
            Leaf(id="x'y"),
        ),
    )
    assert format_name(e) == "seq(start:a,par(scout,'odd (id), here'),'x''y')"
    assert leaves(e) == ("p:start:a", "p:scout", "odd (id), here", "x'y")


@pytest.mark.parametrize("bad", ["", "seq(", "seq(a,", "seq(a b)", "foo(a)", "seq(a))", "'open", "(a)", "seq()"])
def test_bad_names_are_refused_with_a_position(bad):
    with pytest.raises(PlaceNameError, match="position"):
        parse_name(bad)


ids = st.one_of(
    st.from_regex(r"p:[a-z][a-z0-9_:@.\-]{0,12}", fullmatch=True),
    st.text(min_size=0, max_size=8),
)
names = st.recursive(
    ids.map(lambda i: Leaf(id=i)),
    lambda kids: st.builds(
        lambda r, cs: Op(rule=r, children=tuple(cs)), st.sampled_from(RULES), st.lists(kids, min_size=1, max_size=4)
    ),
    max_leaves=20,
)


@settings(max_examples=150, deadline=None)
@given(names)
def test_round_trip(expr):
    text = format_name(expr)
    assert parse_name(text) == expr
    assert format_name(parse_name(text)) == text


def test_module_examples():
    import doctest

    import missions.net.names

    assert doctest.testmod(missions.net.names).failed == 0
