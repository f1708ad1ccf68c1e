"""`gcs export --format qgc-plan` of a survey writes QGC's `survey` complex item (polygon, manual camera,
TransectStyleComplexItem with its flattened items); `gcs import` of it gives an area and a survey task."""

from __future__ import annotations

import json

import pytest

from missions.loader import load_mission
from tests.conftest import EXAMPLES
from tests.unit.test_import_cli import export, gcs, plan_json
from vehicles.files import read_plan
from vehicles.geo import to_local

pytestmark = pytest.mark.timeout(300)


@pytest.fixture(scope="module")
def exported(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("qgc")
    return tmp, export(tmp, "survey.yaml", "qgc-plan"), plan_json(EXAMPLES / "survey.yaml")


def test_each_vehicles_survey_run_is_one_qgc_survey_item_holding_its_items(exported):
    _, out, planned = exported
    runs = {r["vehicle"]: (s, r) for s in planned["surveys"] for r in s["runs"]}
    mission = load_mission(EXAMPLES / "survey.yaml")
    for v in "abc":
        doc = json.loads((out / f"field-survey.{v}.plan").read_text())
        complex_items = [i for i in doc["mission"]["items"] if i["type"] == "ComplexItem"]
        assert len(complex_items) == 1, v
        (c,) = complex_items
        survey, run = runs[v]
        assert (c["complexItemType"], c["version"], c["TransectStyleComplexItem"]["version"]) == ("survey", 5, 2)
        calc = c["TransectStyleComplexItem"]["CameraCalc"]
        assert calc["CameraName"] == "Manual (no camera specs)"
        assert calc["AdjustedFootprintFrontal"] == pytest.approx(run["trigger"], abs=1e-3)
        area = mission.areas[survey["area"]]
        o = mission.origin
        got = [x for a, b in c["polygon"] for x in to_local(o.lat, o.lon, a, b)]
        assert got == pytest.approx([x for p in area.polygon for x in p], abs=0.01)
        inner = c["TransectStyleComplexItem"]["Items"]
        # the lanes' camera switches are inside it: one on (> 0 m) and one off per lane
        trig = [i["params"][0] for i in inner if i["command"] == 206]
        assert sum(1 for t in trig if t > 0) == sum(1 for t in trig if t == 0) == len(run["lanes"])
        assert c["TransectStyleComplexItem"]["CameraShots"] == run["photos"]
        # and a reader that flattens complex items gets back every item, in order, numbered on
        plan = read_plan(out / f"field-survey.{v}.plan")
        assert [it.seq for it in plan.items] == list(range(1, len(plan.items) + 1))
        assert len(plan.surveys) == 1 and plan.surveys[0].last - plan.surveys[0].first + 1 == len(inner)


def test_the_plan_imported_back_is_an_area_and_a_survey_task_that_plans_to_cover_it(exported):
    tmp, out, _ = exported
    path = tmp / "imported.yaml"
    r = gcs("import", str(out / "field-survey.a.plan"), "--out", str(path), "--vehicle", "a")
    assert r.returncode == 0, r.stderr
    mission = load_mission(path)
    assert list(mission.areas) == ["survey1"]
    task = mission.surveys["survey1"]
    assert task.survey is not None and task.survey.area == "survey1"
    (v,) = mission.vehicles.values()
    assert "cam" in v.services
    planned = plan_json(path)
    assert planned["status"] == "optimal" and not planned["dropped"]
    (survey,) = planned["surveys"]
    assert survey["covered"] >= 0.995
