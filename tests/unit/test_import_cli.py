"""`gcs import FILE.plan|FILE.waypoints`: another tool's mission becomes a mission file `gcs plan` takes (export ->
import -> plan), a QGC Survey its stored transects, fence and rally carried over; bad input names the line or
JSON path, exit 2."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import pytest

from missions.loader import load_mission
from tests.conftest import EXAMPLES
from vehicles.files import read_plan, read_wpl
from vehicles.geo import to_local


def gcs(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "gcs.cli", *args], capture_output=True, text=True, timeout=120)


def export(tmp_path: Path, example: str, fmt: str) -> Path:
    out = tmp_path / "out"
    r = gcs("export", str(EXAMPLES / example), "--format", fmt, "--out", str(out), "--workers", "1", "--quiet")
    assert r.returncode == 0, r.stderr
    return out


def plan_json(path: Path) -> dict:
    r = gcs("plan", str(path), "--json", "--workers", "1")
    assert r.returncode == 0, r.stderr
    return json.loads(r.stdout)


def distinct_places(origin, items) -> list[tuple[float, float]]:
    """The located items' places in metres, consecutive repeats once (where the route goes)."""
    out: list[tuple[float, float]] = []
    for it in items:
        if it.command in (16, 17, 19) and (it.x, it.y) != (0.0, 0.0):
            e, n = to_local(origin.lat, origin.lon, it.x, it.y)
            if not out or math.dist(out[-1], (e, n)) > 1e-3:
                out.append((e, n))
    return out


@pytest.mark.parametrize("fmt", ["qgc-plan", "wpl"])
def test_export_import_plan_flies_the_same_route(tmp_path, fmt):
    out = export(tmp_path, "paper.yaml", fmt)
    source = out / ("stereo-survey.a.plan" if fmt == "qgc-plan" else "stereo-survey.a.waypoints")
    mission_path = tmp_path / "imported.yaml"
    speed = () if fmt == "qgc-plan" else ("--speed", "10")  # a .plan says its speed, a .waypoints does not
    r = gcs("import", str(source), "--out", str(mission_path), "--sysid", "7", *speed)
    assert r.returncode == 0, r.stderr
    assert "DO_DIGICAM_CONTROL not carried over" in r.stderr  # said, not dropped silently
    mission = load_mission(mission_path)
    (v,) = mission.vehicles.values()
    assert (v.kind, v.sysid, v.speed, v.start) == ("copter", 7, 10.0, "home")
    items = read_plan(source).mission_items() if fmt == "qgc-plan" else read_wpl(source)
    want = distinct_places(mission.origin, items[1:])
    plan = plan_json(mission_path)
    assert plan["status"] == "optimal" and not plan["dropped"]
    tasks = sorted(plan["tasks"], key=lambda t: t["start"])
    got = [tuple(mission.map.points[t["at"]]) for t in tasks]
    assert len(got) == len(want) and all(math.dist(a, b) < 0.01 for a, b in zip(got, want, strict=True))
    # the route's duration follows from its legs at the vehicle's speed, and the holds of the file
    legs = sum(math.dist(a, b) for a, b in zip([(0.0, 0.0), *got], got, strict=False))
    holds = sum(t["end"] - t["start"] for t in tasks)
    assert holds == 60.0  # the paper's three tasks for copter a: 20 + 30 + 10 s
    # (each leg rounded up to the planner's 1 s grid)
    assert legs / v.speed + holds <= plan["makespan"] <= legs / v.speed + holds + len(got)


def test_fence_and_rally_are_carried_over_from_a_plan_and_from_waypoints(tmp_path):
    source = load_mission(EXAMPLES / "fence.yaml")
    for fmt, name in (("qgc-plan", "fenced-survey.a.plan"), ("wpl", "fenced-survey.a.waypoints")):
        out = export(tmp_path / fmt, "fence.yaml", fmt)
        path = tmp_path / f"{fmt}.yaml"
        r = gcs("import", str(out / name), "--out", str(path))
        assert r.returncode == 0, r.stderr
        mission = load_mission(path)
        assert mission.geofence == source.fence_of("a")
        assert [(round(p.lat, 7), round(p.lon, 7), p.alt) for p in mission.rally] == [
            (round(p.lat, 7), round(p.lon, 7), p.alt) for p in source.rally_of("a")
        ]
        plan_json(path)


def _survey_plan() -> dict:
    """A QGC 4 plan: take-off, a Survey with the items QGC stored for it, return to launch (a PX4 quad)."""

    def simple(command, jump, lat, lon, p1=0):
        return {"autoContinue": True, "command": command, "doJumpId": jump, "frame": 3, "type": "SimpleItem"} | {
            "params": [p1, 0, 0, None, lat, lon, 40]
        }

    transects = [
        simple(16, 2, 47.3980, 8.5450),
        simple(206, 3, 0, 0, 25),  # DO_SET_CAM_TRIGG_DIST
        simple(16, 4, 47.3990, 8.5450),
        simple(16, 5, 47.3990, 8.5460),
        simple(16, 6, 47.3980, 8.5460),
    ]
    survey = {
        "type": "ComplexItem",
        "complexItemType": "survey",
        "version": 5,
        "polygon": [[47.398, 8.545], [47.399, 8.545], [47.399, 8.546], [47.398, 8.546]],
        "TransectStyleComplexItem": {"Items": transects, "version": 1},
    }
    return {
        "fileType": "Plan",
        "groundStation": "QGroundControl",
        "version": 1,
        "geoFence": {"circles": [], "polygons": [], "version": 2},
        "rallyPoints": {"points": [], "version": 2},
        "mission": {
            "firmwareType": 12,
            "vehicleType": 2,
            "hoverSpeed": 5,
            "cruiseSpeed": 15,
            "plannedHomePosition": [47.3977, 8.5456, 488],
            "version": 2,
            "items": [simple(22, 1, 47.3977, 8.5456), survey, simple(20, 7, 0, 0)],
        },
    }


def test_a_qgc_survey_becomes_a_fixed_route_of_its_transects(tmp_path):
    src = tmp_path / "survey.plan"
    src.write_text(json.dumps(_survey_plan()))
    path = tmp_path / "survey.yaml"
    r = gcs("import", str(src), "--out", str(path))
    assert r.returncode == 0, r.stderr
    assert "TransectStyleComplexItem.Items[1]: DO_SET_CAM_TRIGG_DIST not carried over" in r.stderr
    mission = load_mission(path)
    (v,) = mission.vehicles.values()
    assert (v.kind, v.firmware, v.speed, v.altitude) == ("copter", "px4", 5.0, 40.0)
    assert list(mission.tasks) == ["item2", "item4", "item5", "item6"]
    assert mission.tasks["item5"].after == ("item4",)
    assert plan_json(path)["status"] == "optimal"


def test_a_rover_route_drives_the_roads_of_its_legs(tmp_path):
    out = export(tmp_path, "paper.yaml", "qgc-plan")
    path = tmp_path / "rover.yaml"
    assert gcs("import", str(out / "stereo-survey.c.plan"), "--out", str(path)).returncode == 0
    mission = load_mission(path)
    (v,) = mission.vehicles.values()
    assert v.kind == "rover" and mission.map.roads
    assert plan_json(path)["status"] == "optimal"


BAD_PLAN = {"fileType": "Plan", "mission": {"plannedHomePosition": [47, 8, 0], "items": []}}


@pytest.mark.parametrize(
    ("name", "text", "message"),
    [
        ("a.plan", '{"fileType": "Plan",\n "mission": [}', "a.plan:2: not JSON"),
        (
            "b.plan",
            json.dumps(BAD_PLAN | {"mission": BAD_PLAN["mission"] | {"items": [{"type": "SimpleItem", "params": []}]}}),
            "b.plan: mission.items[0].params: expected 7 values, got 0",
        ),
        (
            "c.plan",
            json.dumps(
                BAD_PLAN
                | {
                    "mission": BAD_PLAN["mission"]
                    | {"items": [{"type": "SimpleItem", "command": 31999, "frame": 3, "params": [0] * 7}]}
                }
            ),
            "c.plan: mission.items[0]: unknown MAVLink command 31999",
        ),
        (
            "d.waypoints",
            "QGC WPL 110\n0\t1\t0\t16\t0\t0\t0\t0\t43.5\t1.4\t0\t1\n1\t0\t3\t16\t0\t0\t0\n",
            "d.waypoints:3:",
        ),
        (
            "e.waypoints",
            "QGC WPL 110\n0\t1\t0\t16\t0\t0\t0\t0\t43.5\t1.4\t0\t1\n\n1\t0\t3\t31999\t0\t0\t0\t0\t43.5\t1.4\t9\t1\n",
            "e.waypoints: line 4: unknown MAVLink command 31999",
        ),
        ("f.txt", "hello\n", "f.txt: line 1: neither a QGroundControl plan (JSON) nor a QGC WPL 110 file"),
        ("g.plan", json.dumps(BAD_PLAN), "g.plan: no waypoint to fly"),
    ],
)
def test_bad_input_names_the_line_or_json_path_exit_2(tmp_path, name, text, message):
    (tmp_path / name).write_text(text)
    r = gcs("import", str(tmp_path / name), "--out", str(tmp_path / "m.yaml"))
    assert r.returncode == 2, r.stdout + r.stderr
    assert message in r.stderr and "Traceback" not in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "m.yaml").exists()


def test_a_fixed_wing_plan_asks_for_the_kind(tmp_path):
    doc = _survey_plan()
    doc["mission"]["vehicleType"] = 1
    (tmp_path / "w.plan").write_text(json.dumps(doc))
    r = gcs("import", str(tmp_path / "w.plan"))
    assert r.returncode == 2 and "vehicleType 1 (MAV_TYPE_FIXED_WING)" in r.stderr and "--kind" in r.stderr
    r = gcs("import", str(tmp_path / "w.plan"), "--kind", "copter")
    assert r.returncode == 0 and r.stdout.startswith("# imported by `gcs import`")
