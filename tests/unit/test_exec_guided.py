"""The go-to's targets (gcs.execution.guided): a map point, LAT,LON, EAST,NORTHm, an altitude; bad ones
refused with a message that says what is expected."""

from __future__ import annotations

import pytest

from gcs.console.guide_keys import parse_target
from gcs.execution.guided import GotoError, GotoTarget, parse_alt, parse_point
from vehicles.geo import to_latlon


def test_a_map_point_coordinates_and_metres_from_the_origin(paper_mission):
    o = paper_mission.origin
    assert parse_point(paper_mission, "hill") == to_latlon(o.lat, o.lon, 250, 420)
    assert parse_point(paper_mission, "43.57,1.48") == (43.57, 1.48)
    assert parse_point(paper_mission, "300,50m") == to_latlon(o.lat, o.lon, 300, 50)
    assert parse_point(paper_mission, "-20.5,0M") == to_latlon(o.lat, o.lon, -20.5, 0)
    assert parse_alt("30") == 30.0


@pytest.mark.parametrize(
    ("text", "says"),
    [
        ("nowhere", "not a point: 'nowhere' (a map point: base, bridge, ford, goal, hill, ridge"),
        ("91,0", "not a latitude,longitude"),
        ("1,2,3", "not a point"),
        ("nan,0", "not a point"),
        ("inf,1m", "not a point"),
    ],
)
def test_a_bad_point_says_what_a_point_is(paper_mission, text, says):
    with pytest.raises(GotoError) as e:
        parse_point(paper_mission, text)
    assert says in str(e.value)


@pytest.mark.parametrize("text", ["-1", "1e9", "nan", "high"])
def test_a_bad_altitude_is_refused(text):
    with pytest.raises(GotoError):
        parse_alt(text)


def test_the_console_s_target_line(paper_mission):
    o = paper_mission.origin
    assert parse_target(paper_mission, "alt 45") == GotoTarget(alt=45.0)
    lat, lon = to_latlon(o.lat, o.lon, 300, 50)
    assert parse_target(paper_mission, "ford 20") == GotoTarget(lat=lat, lon=lon, alt=20.0)
    assert parse_target(paper_mission, "ford") == GotoTarget(lat=lat, lon=lon)
    with pytest.raises(GotoError, match="not a target"):
        parse_target(paper_mission, "ford 20 more")
