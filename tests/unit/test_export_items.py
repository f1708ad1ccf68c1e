"""Per-vehicle files from `gcs export` that other tools read back, and items in `gcs project`."""

from __future__ import annotations

import json
import subprocess

from pymavlink import mavwp

from gcs.fleetplan import prepare
from missions.planner import PlannerConfig, plan
from tests.conftest import EXAMPLES
from tests.harness import gcs
from vehicles.files.qgc_plan import read_plan
from vehicles.firmware import ARDUPILOT
from vehicles.items import equal_on_wire


def _gcs(*args: str) -> subprocess.CompletedProcess:
    return gcs(*args, "--workers", "1", "--quiet")


def test_export_wpl_is_read_back_equal_by_pymavlink(tmp_path, paper_mission):
    r = _gcs("export", str(EXAMPLES / "paper.yaml"), "--format", "wpl", "--out", str(tmp_path))
    assert r.returncode == 0, r.stderr
    fleet = prepare(paper_mission, plan(paper_mission, PlannerConfig(workers=1, seed=0)))
    for name in paper_mission.vehicles:
        loader = mavwp.MAVWPLoader()
        n = loader.load(str(tmp_path / f"stereo-survey.{name}.waypoints"))
        items = fleet.items[name]
        assert n == len(items)
        for it in items:
            w = loader.wp(it.seq)
            assert (w.command, w.frame) == (it.command, it.frame)
            assert abs(w.x - it.x) < 1e-7 and abs(w.y - it.y) < 1e-7


def test_export_qgc_plan_round_trips(tmp_path, paper_mission):
    r = _gcs("export", str(EXAMPLES / "paper.yaml"), "--format", "qgc-plan", "--out", str(tmp_path))
    assert r.returncode == 0, r.stderr
    fleet = prepare(paper_mission, plan(paper_mission, PlannerConfig(workers=1, seed=0)))
    for name in paper_mission.vehicles:
        path = tmp_path / f"stereo-survey.{name}.plan"
        doc = json.loads(path.read_text())
        assert doc["fileType"] == "Plan" and "plannedHomePosition" in doc["mission"]
        back = read_plan(path).mission_items()
        want = fleet.items[name]
        assert len(back) == len(want)
        assert doc["mission"]["firmwareType"] == 3  # paper.yaml's vehicles are ArduPilot's (the default)
        assert all(equal_on_wire(ARDUPILOT.on_wire(a), b) for a, b in zip(want[1:], back[1:], strict=True))


def test_project_shows_a_vehicles_items():
    r = _gcs("project", str(EXAMPLES / "paper.yaml"), "--agent", "c")
    assert r.returncode == 0, r.stderr
    assert "MAVLink mission items of c (rover, sysid 3" in r.stdout
    assert "NAV_LOITER_UNLIM" in r.stdout and "NAV_TAKEOFF" not in r.stdout
    r = _gcs("project", str(EXAMPLES / "paper.yaml"), "--agent", "AA")
    assert r.returncode == 0 and "MAVLink mission items" not in r.stdout
