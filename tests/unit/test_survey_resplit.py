"""The re-split of a lost copter's piece (issue 21): what its flown lanes' photos left uncovered, cut by time
among the vehicles left; with the lanes flown it covers the piece, and no flown lane is flown again."""

from __future__ import annotations

import pytest
from shapely.geometry import LineString, box
from shapely.ops import unary_union

from missions.loader.read import load_mission
from missions.survey.coverage import footprint_polygon
from missions.survey.geometry import region, to_lane_frame
from missions.survey.lanes import Pattern
from missions.survey.pieces import Flyer, layout_of
from missions.survey.resplit import resplit

EXAMPLE = "missions/examples/survey-faults.yaml"


@pytest.fixture(scope="module")
def layout():
    return layout_of(load_mission(EXAMPLE), "map_field")


def piece_shape(layout, k: int):
    shape = to_lane_frame(region(layout.area), layout.survey.angle)
    p = next(x for x in layout.pieces if x.index == k)
    return shape.intersection(box(shape.bounds[0] - 1, p.y0, shape.bounds[2] + 1, p.y1))


def footprints(pattern: Pattern, flyer: Flyer) -> list:
    return [footprint_polygon(ph, flyer.footprint) for ph in pattern.photos()]


@pytest.mark.parametrize(("piece", "lost", "flown_count"), [(1, "a", 1), (1, "a", 3), (2, "b", 2), (1, "a", 0)])
def test_flown_and_re_split_lanes_cover_the_piece_and_no_flown_lane_is_flown_again(layout, piece, lost, flown_count):
    own = layout.pattern(lost, [piece])
    assert flown_count < len(own.lanes)
    flown = [(lane.start, lane.end) for lane in own.lanes[:flown_count]]
    left = next(f for f in layout.flyers if f.name != lost)
    # a third copter, slower, with a narrower camera: the rest is shared between two unequal vehicles
    other = Flyer(name="x", footprint=type(left.footprint)(across=40, along=30), speed=7.0, kind="copter", start=(0, 0))
    result = resplit(layout, piece, lost, flown, [left, other])
    assert result.seconds <= 1.0
    by = {f.name: f for f in (left, other)}
    assert {b.vehicle for b in result.bands} == {left.name, other.name}, result.bands  # both get lanes
    shots = [
        footprint_polygon(ph, layout.flyer(lost).footprint)
        for ph in Pattern(lanes=own.lanes[:flown_count], path=own.path).photos()
    ]
    for band in result.bands:
        shots += footprints(band.pattern, by[band.vehicle])
    part = piece_shape(layout, piece)
    covered = part.intersection(to_lane_frame(unary_union(shots), layout.survey.angle)).area / part.area
    assert covered >= 0.995, covered
    # no lane of the re-split runs along a flown one: within half the lost copter's lane spacing of its line
    flown_strips = unary_union(
        [LineString([a, b]).buffer(layout.flyer(lost).footprint.across * 0.8 / 2, cap_style="flat") for a, b in flown]
    )
    for band in result.bands:
        for lane in band.pattern.lanes:
            line = LineString([lane.start, lane.end])
            assert line.intersection(flown_strips).length <= 0.05 * line.length, (band.vehicle, lane)


def test_a_piece_whose_lanes_were_all_flown_leaves_nothing_to_re_split(layout):
    own = layout.pattern("a", [1])
    result = resplit(layout, 1, "a", [(lane.start, lane.end) for lane in own.lanes], [layout.flyer("b")])
    assert result.bands == ()
