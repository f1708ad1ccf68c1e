"""`gcs run` of the bundled survey on stub vehicles over UDP: the lanes flown come from MISSION_ITEM_REACHED,
the photos from the stub's CAMERA_FEEDBACK, and their footprints cover the areas less holes."""

from __future__ import annotations

import json
import re

import pytest

from sitl_stub import faults as F
from tests import harness
from tests.integration.conftest import mission_on_free_port
from tests.integration.test_run_cases import SYSID, Gcs, stub

pytestmark = [pytest.mark.slow, pytest.mark.timeout(240)]


def test_the_survey_is_flown_and_its_photos_counted_from_camera_feedback_cover_the_field(tmp_path):
    path, _ = mission_on_free_port(tmp_path, "survey.yaml")
    with stub(path) as fleet:
        gcs = Gcs(path, tmp_path, "--max-seconds", "120")
        assert gcs.finish(120) == 0, gcs.stderr()
        taken = {v: fleet.state(s).images for v, s in {"a": 1, "b": 2, "c": 3}.items()}
    planned = json.loads(harness.gcs("plan", str(path), "--json", "--workers", "1").stdout)
    plan = {s["task"]: s for s in planned["surveys"]}
    reported = {r["task"]: r for r in gcs.of("survey")}
    assert set(reported) == {"map_field", "sweep_road"}
    for task, r in reported.items():
        lanes = sum(len(run["lanes"]) for run in plan[task]["runs"])
        assert r["flown"] == r["lanes"] == lanes, r
        assert r["covered"] >= 0.995, (task, r["covered"])
    field = reported["map_field"]["photos"]
    # every photo the stub copters took was reported and counted (none lost on the link, none invented)
    assert {v: len(p) for v, p in field.items()} == {"a": taken["a"], "b": taken["b"]}, taken
    assert len(reported["sweep_road"]["photos"]["c"]) == taken["c"]
    assert len(gcs.of("survey_lane")) == sum(r["lanes"] for r in reported.values())
    assert gcs.of("finished")[-1]["status"] == "complete"


def test_the_survey_demo_runs_headless_to_its_end_with_the_field_covered_from_the_photos_reported():
    r = harness.gcs("demo", "--survey", "--headless", "--speed", "10", "--max-seconds", "150", timeout=200)
    assert r.returncode == 0, r.stderr[-2000:]
    lines = [json.loads(ln) for ln in r.stdout.splitlines() if ln.startswith("{")]
    reported = {x["task"]: x for x in lines if x["type"] == "survey"}
    assert set(reported) == {"map_field", "sweep_road"}
    assert all(x["flown"] == x["lanes"] and x["covered"] >= 0.995 for x in reported.values()), reported
    assert set(reported["map_field"]["photos"]) == {"a", "b"}
    assert lines[-1]["type"] == "finished" and lines[-1]["status"] == "complete"


@pytest.mark.xfail(
    strict=True,
    reason="known fault (issue 21, docs/survey.md 'Not done yet'): after the re-upload that gives b the lost "
    "copter's piece, b's lane in flight reports 1 photo where 8 were due, and the field ends 93.6 % covered; "
    "found when the re-upload's carry-on (issue 23) and the survey landed together",
)
def test_a_copter_lost_mid_survey_leaves_its_piece_to_the_other_and_the_field_stays_covered(tmp_path):
    path, _ = mission_on_free_port(tmp_path, "survey-faults.yaml")
    with stub(path) as fleet:
        gcs = Gcs(path, tmp_path, "--max-seconds", "200")
        first = gcs.wait_for(lambda r: r["type"] == "survey_lane" and r["task"] == "map_field")
        lost = first["vehicle"]
        fleet.inject(SYSID[lost], F.LinkLoss(duration=10_000))
        gcs.finish(200)
    other = ({"a", "b"} - {lost}).pop()
    repair = gcs.of("repair")
    assert repair and repair[0]["seconds"] <= 1.0, repair
    assert lost not in repair[0]["changed_vehicles"]
    reported = {r["task"]: r for r in gcs.of("survey")}
    field = reported["map_field"]
    assert field["covered"] >= 0.995, field
    # the lanes the lost copter had not flown were the other's in the repaired plan, and it flew them
    assert field["flown"] == field["lanes"], field
    assert set(field["photos"]) == {"a", "b"} and len(field["photos"][other]) > len(field["photos"][lost])
    assert gcs.of("finished")[-1]["status"] == "complete"


def test_the_survey_demo_s_copter_lost_fault_is_repaired_and_the_field_still_covered():
    r = harness.gcs(
        "demo", "--survey", "--headless", "--fault", "copter-lost", "--speed", "10", "--max-seconds", "150", timeout=200
    )
    assert r.returncode == 0, r.stderr[-2000:]
    lost = re.search(r"injected: (\w+): lost mid-survey", r.stderr)
    assert lost, r.stderr[-2000:]
    other = ({"a", "b"} - {lost.group(1)}).pop()
    lines = [json.loads(ln) for ln in r.stdout.splitlines() if ln.startswith("{")]
    (repair,) = [x for x in lines if x["type"] == "repair"]
    assert repair["seconds"] <= 1.0 and set(repair["changed_vehicles"]) == {other, "c"}, repair
    field = next(x for x in lines if x["type"] == "survey" and x["task"] == "map_field")
    assert field["flown"] == field["lanes"] and field["covered"] >= 0.995, field
    assert lines[-1]["type"] == "finished" and lines[-1]["status"] == "complete"


def test_the_survey_fault_is_refused_without_survey_and_the_paper_s_with_it():
    assert harness.gcs("demo", "--headless", "--fault", "copter-lost").returncode == 2
    assert harness.gcs("demo", "--survey", "--headless", "--fault", "ir-camera").returncode == 2
