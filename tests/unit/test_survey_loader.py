"""The survey keys of mission.yaml: areas, sensors, survey tasks; each mistake named with its key path and line."""

from __future__ import annotations

import pytest

from gcs.cli import main
from missions import load_mission, parse_mission
from missions.loader.places import latlon
from missions.model import Origin
from tests.conftest import EXAMPLES
from tests.unit.test_mission_loader import problems

FILE = """\
mission: m
origin: {lat: 43.5, lon: 1.4}
map:
  points: {base: [0, 0]}
areas:
  field:
    polygon: [[100, 0], [500, 0], [500, 200], [300, 200], [300, 400], [100, 400]]
    holes: [[[150, 250], [250, 250], [250, 330], [150, 330]]]
vehicles:
  a:
    kind: copter
    sysid: 1
    start: base
    speed: 10
    services: {fly: 1, cam_eo: 1}
    sensors: {cam_eo: {footprint: [60, 45]}}
  b:
    kind: copter
    sysid: 2
    start: base
    speed: 8
    services: {fly: 1, cam_eo: 1}
    sensors:
      cam_eo: {sensor_width: 13.2, sensor_height: 8.8, focal_length: 8.8, image_width: 5472, image_height: 3648, altitude: 40}
tasks:
  map_field:
    survey: {area: field, service: cam_eo, overlap: {side: 0.2, front: 0.3}, angle: 0}
    recipes: [{name: eo, needs: {cam_eo: 1}}]
"""


def test_a_survey_task_becomes_its_pieces_with_one_recipe_per_vehicle():
    m = parse_mission(FILE)
    assert set(m.surveys) == {"map_field"}
    assert m.vehicles["b"].sensors["cam_eo"].across == pytest.approx(60.0)
    pieces = [n for n, t in m.tasks.items() if t.piece and t.piece[0] == "map_field"]
    assert pieces and all(n in m.map.points for n in pieces)
    assert m.goals["map_field"].children == tuple(pieces)
    t = m.tasks[pieces[0]]
    assert {r.vehicle for r in t.recipes} == {"a", "b"}
    a, b = (t.recipe(f"eo.{v}").duration[0] for v in "ab")
    assert a < b  # b flies at 8 m/s with the same spacing: it takes longer
    assert all(float(r.duration[0]).is_integer() for r in t.recipes)  # whole seconds: the grid stays 1 s


def test_a_polygon_in_degrees_is_the_same_area_in_metres():
    o = Origin(lat=43.5, lon=1.4)
    ring = [[100, 0], [500, 0], [500, 200], [300, 200], [300, 400], [100, 400]]
    degrees = [list(latlon(o, e, n)) for e, n in ring]
    text = FILE.replace(
        "    polygon: [[100, 0], [500, 0], [500, 200], [300, 200], [300, 400], [100, 400]]\n",
        f"    degrees: true\n    polygon: {degrees}\n",
    ).replace("    holes: [[[150, 250], [250, 250], [250, 330], [150, 330]]]\n", "")
    m = parse_mission(text)
    for (e, n), (e2, n2) in zip(ring, m.areas["field"].polygon, strict=True):
        assert (e2, n2) == (pytest.approx(e, abs=1e-6), pytest.approx(n, abs=1e-6))


@pytest.mark.parametrize(
    ("old", "new", "expected"),
    [
        (
            "[[100, 0], [500, 0], [500, 200], [300, 200], [300, 400], [100, 400]]",
            "[[0, 0], [400, 400], [400, 0], [0, 400]]",
            "m.yaml:7: areas.field.polygon: the ring crosses itself (near [200 200])",
        ),
        (
            "[[100, 0], [500, 0], [500, 200], [300, 200], [300, 400], [100, 400]]",
            "[[0, 0], [100, 0], [200, 0]]",
            "m.yaml:7: areas.field.polygon: the ring encloses no area (0 m²): its vertices lie on one line or repeat",
        ),
        (
            "[[[150, 250], [250, 250], [250, 330], [150, 330]]]",
            "[[[600, 50], [650, 50], [650, 90]]]",
            "m.yaml:8: areas.field.holes[0]: the hole is not inside the polygon (it must lie within it, apart from "
            "touching)",
        ),
        (
            "area: field,",
            "area: feild,",
            "m.yaml:27: tasks.map_field.survey.area: unknown area 'feild'; areas has field",
        ),
        (
            "needs: {cam_eo: 1}}",
            "needs: {cam_eo: 1}, duration: 30}",
            "m.yaml:28: tasks.map_field.recipes[0].duration: a survey recipe has no duration: it follows from the "
            "pattern",
        ),
        (
            "footprint: [60, 45]",
            "footprint: [60]",
            "m.yaml:16: vehicles.a.sensors.cam_eo.footprint: expected [across, along] in metres, got [60]",
        ),
        (
            "altitude: 40}",
            "}",
            "m.yaml:24: vehicles.b.sensors.cam_eo: expected 'footprint: [across, along]' or the optics; missing "
            "altitude",
        ),
    ],
)
def test_a_wrong_survey_key_is_named_with_its_line(old, new, expected):
    assert old in FILE
    assert expected in problems(FILE.replace(old, new))


def test_no_vehicle_with_the_footprint_is_refused():
    text = FILE.replace("    sensors: {cam_eo: {footprint: [60, 45]}}\n", "")
    text = text[: text.index("    sensors:\n      cam_eo: {sensor")] + text[text.index("tasks:") :]
    (msg,) = [p for p in problems(text) if "survey" in p]
    assert msg.startswith("m.yaml:24: tasks.map_field.survey.service: no vehicle can fly survey 'map_field'")


def test_gcs_plan_exits_2_on_a_degenerate_area(tmp_path, capsys):
    path = tmp_path / "bad.yaml"
    path.write_text(
        FILE.replace("[[150, 250], [250, 250], [250, 330], [150, 330]]", "[[600, 50], [650, 50], [650, 90]]")
    )
    assert main(["plan", str(path), "--workers", "1"]) == 2
    err = capsys.readouterr().err
    assert f"{path}:8: areas.field.holes[0]: the hole is not inside the polygon" in err


def test_the_bundled_survey_example_loads():
    m = load_mission(EXAMPLES / "survey.yaml")
    assert set(m.surveys) == {"map_field", "sweep_road"}
    assert m.areas["road"].ground and not m.areas["field"].ground
    road = [t for t in m.tasks.values() if t.piece and t.piece[0] == "sweep_road"]
    assert {r.vehicle for t in road for r in t.recipes} == {"c"}  # only the rover has the ground camera
    field = [t for t in m.tasks.values() if t.piece and t.piece[0] == "map_field"]
    assert {r.vehicle for t in field for r in t.recipes} == {"a", "b"}


def test_a_survey_too_big_to_lay_out_is_refused_not_computed():
    text = FILE.replace("footprint: [60, 45]", "footprint: [0.05, 0.04]")
    (msg,) = [p for p in problems(text) if "lanes" in p]
    assert msg.startswith("m.yaml:27: tasks.map_field.survey: vehicle 'a' would fly 10,000 lanes")
