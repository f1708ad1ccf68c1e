"""Evidence of work on ArduPilot SITL (issue 23, finding 2): the copter's photo task is done by its own
CAMERA_FEEDBACK (SITL given a camera, CAM1_TYPE 1, set and rebooted as ArduPilot needs); a copter with no
camera backend (CAM1_TYPE 0) takes no picture, so its photo task is a diagnosed `service_lost`, never done."""

from __future__ import annotations

import pytest

from gcs.sitl import SitlFleet, vehicles_for
from missions.loader import load_mission
from tests.sitl.conftest import in_netns
from tests.sitl.test_run_ardupilot import SPEEDUP, TEAM, Run, write_mission

pytestmark = pytest.mark.timeout(320)


def run_team(netns, tmp_path, params):
    path, _ = write_mission(tmp_path, TEAM)
    vehicles = vehicles_for(load_mission(path), params)

    def body():
        with SitlFleet(vehicles, speedup=SPEEDUP):
            run = Run(path, tmp_path)
            return run.finish(), run.lines(), run.stderr()

    rc, lines, err = in_netns(netns, body, timeout=300)
    return rc, lines, err


def test_the_copter_s_photo_is_counted_from_its_camera_feedback(netns, tmp_path):
    rc, lines, err = run_team(netns, tmp_path, None)  # a carries cam_ir: SITL gets CAM1_TYPE 1
    assert rc == 0, err[-2000:] + "\n".join(map(str, lines[-12:]))
    photos = [r for r in lines if r["type"] == "photo"]
    assert [(r["vehicle"], r["message"], r["task"]) for r in photos] == [("a", "CAMERA_FEEDBACK", "photo")], photos
    finished = lines[-1]
    assert finished["type"] == "finished" and finished["status"] == "complete"
    assert finished["done"] == ["mark", "meet", "photo"]


def test_a_copter_without_a_camera_backend_has_its_photo_task_diagnosed_service_lost(netns, tmp_path):
    _, lines, _ = run_team(netns, tmp_path, {"a": {"CAM1_TYPE": 0}})
    warned = [r for r in lines if r["type"] == "warning" and r.get("vehicle") == "a"]
    assert warned and "CAM1_TYPE 0: no camera backend" in warned[0]["detail"], lines[:12]
    assert not [r for r in lines if r["type"] == "photo"]
    lost = [r for r in lines if r["type"] == "event" and r.get("kind") == "service_lost"]
    assert lost and (lost[0]["vehicle"], lost[0]["service"], lost[0]["task"]) == ("a", "cam_ir", "photo"), lines
    finished = next(r for r in lines if r["type"] == "finished")
    assert "photo" not in (finished.get("done") or []), finished
