"""Survey geometry on shapely: what is wrong with a ring, lanes over concave areas and holes, coverage."""

from __future__ import annotations

import itertools

import pytest
from shapely.geometry import LineString, Point, Polygon

from missions.model import Area, Footprint, Survey
from missions.survey import area_problems, covered_fraction, region
from missions.survey.pieces import Flyer, _layout

FIELD = ((100, 0), (500, 0), (500, 200), (300, 200), (300, 400), (100, 400))  # an L: concave
POND = ((150, 250), (250, 250), (250, 330), (150, 330))


def _flyer(name: str, across: float, speed: float) -> Flyer:
    return Flyer(name=name, footprint=Footprint(across=across, along=0.75 * across), speed=speed, kind="copter")


def test_a_ring_that_crosses_itself_has_no_area_or_a_hole_outside_is_named():
    assert area_problems([(0, 0), (100, 100), (100, 0), (0, 100)], []) == [
        ("polygon", "the ring crosses itself (near [50 50])")
    ]
    ((key, msg),) = area_problems([(0, 0), (10, 0), (20, 0)], [])
    assert key == "polygon" and "encloses no area" in msg
    ((key, msg),) = area_problems(FIELD, [[(600, 50), (650, 50), (650, 90)]])
    assert key == "holes[0]" and "not inside the polygon" in msg
    ((key, msg),) = area_problems(FIELD, [POND, [(200, 300), (260, 300), (260, 360), (200, 360)]])
    assert key == "holes" and "overlap" in msg
    assert area_problems(FIELD, [POND]) == []


def test_lanes_cover_a_concave_area_with_a_hole_and_split_where_they_cross_it():
    area = Area(name="f", polygon=FIELD, holes=(POND,))
    survey = Survey(area="f", service="cam", side=0.2, front=0.3, turnaround=10.0)
    lay = _layout("t", survey, area, (_flyer("a", 60, 10),))
    p = lay.pattern("a", [k.index for k in lay.pieces])
    pond = Polygon(POND)
    spacing = 60 * 0.8
    # heading 0: lanes run north-south, so they have one x each; neighbours no further apart than the spacing
    xs = sorted({round(lane.start[0], 6) for lane in p.lanes})
    assert all(b - a <= spacing + 1e-6 for a, b in itertools.pairwise(xs))
    # a lane whose line crosses the pond is two lanes, neither of them over the pond
    over = [x for x in xs if 150 < x < 250]
    assert over
    for x in over:
        mine = [lane for lane in p.lanes if abs(lane.start[0] - x) < 1e-6]
        assert len(mine) == 2
        for lane in mine:
            assert LineString([lane.start, lane.end]).intersection(pond).length < 45 * 0.7  # at most a photo step
    # turns happen outside the area: each row starts and ends turnaround metres past its lanes
    target = region(area)
    assert not target.contains(Point(p.path[0])) and not target.contains(Point(p.path[-1]))
    fraction = covered_fraction(area, [(ph, Footprint(across=60, along=45)) for ph in p.photos()])
    assert fraction >= 0.995


@pytest.mark.parametrize("angle", [0.0, 30.0, 90.0, 135.0])
def test_every_vehicle_alone_covers_the_area_at_any_lane_angle(angle):
    area = Area(name="f", polygon=FIELD, holes=(POND,))
    survey = Survey(area="f", service="cam", side=0.2, front=0.3, angle=angle)
    flyers = (_flyer("a", 60, 10), _flyer("b", 35, 6))
    lay = _layout("t", survey, area, flyers)
    for f in flyers:
        p = lay.pattern(f.name, [k.index for k in lay.pieces])
        assert covered_fraction(area, [(ph, f.footprint) for ph in p.photos()]) >= 0.995
    # the narrower footprint flies more lanes: its pieces take it longer, even before its lower speed
    assert all(lay.seconds[(k.index, "b")] > lay.seconds[(k.index, "a")] for k in lay.pieces)


def test_pieces_are_contiguous_bands_of_equal_area_no_narrower_than_a_lane():
    area = Area(name="f", polygon=FIELD, holes=(POND,))
    lay = _layout("t", Survey(area="f", service="cam", pieces=5), area, (_flyer("a", 40, 8),))
    assert [k.index for k in lay.pieces] == [1, 2, 3, 4, 5]
    assert all(a.y1 == pytest.approx(b.y0) for a, b in zip(lay.pieces, lay.pieces[1:], strict=False))
    areas = [k.area for k in lay.pieces]
    assert sum(areas) == pytest.approx(region(area).area, rel=1e-6)
    assert max(areas) / min(areas) < 1.01
    assert all(k.y1 - k.y0 >= 40 * 0.8 - 1e-6 for k in lay.pieces)
