"""A small survey flown by ArduCopter SITL under `gcs run`: the camera backend made at boot (CAM1_TYPE 1 in
the defaults SITL starts with), the lanes' DO_SET_CAM_TRIGG_DIST take pictures by distance, and the GCS counts
them from the vehicle's own CAMERA_FEEDBACK and finds the field covered by their footprints."""

from __future__ import annotations

import asyncio

import pytest
from pymavlink.dialects.v20 import ardupilotmega as C

from gcs.sitl import SitlFleet, vehicles_for
from missions.loader import load_mission
from tests.sitl.conftest import in_netns
from tests.sitl.test_link_ardupilot import READY
from tests.sitl.test_run_ardupilot import Run, frames
from vehicles.link import open_link

pytestmark = [pytest.mark.timeout(400)]

SURVEY = """
mission: sitl-survey
origin: {lat: 43.5650, lon: 1.4740, alt: 0}
weights: {time: 1.0, reward: 10.0, cost: 0.1}
map:
  points: {base: [0, 0]}
areas:
  patch:
    polygon: [[20, 20], [120, 20], [120, 100], [20, 100]]
vehicles:
  a:
    kind: copter
    sysid: 31
    link: udpin://127.0.0.1:14550
    start: base
    speed: 6
    services: {fly: 1, cam_eo: 1}
    sensors: {cam_eo: {footprint: [40, 30]}}
goals:
  g: {all: [map_patch]}
tasks:
  map_patch:
    survey: {area: patch, service: cam_eo, overlap: {side: 0.2, front: 0.3}}
    recipes: [{name: eo, needs: {fly: 1, cam_eo: 1}, reward: 10}]
"""


async def camera_at_boot(v) -> None:
    """CAM1_TYPE 1 and a reboot: ArduPilot makes its camera backend at boot (tests/sitl/test_camera_ardupilot.py)."""
    async with open_link(v.url) as link:
        await link.vehicles.wait_ready(v.sysid, timeout=READY)
        link.send(C.MAVLink_param_set_message(v.sysid, 1, b"CAM1_TYPE", 1.0, C.MAV_PARAM_TYPE_INT8), v.sysid)
        await asyncio.sleep(2)  # the parameter stored before the reboot
        await link.command.send(v.sysid, C.MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN, 1, 0, 0, 0, 0, 0, 0)
        await asyncio.sleep(2)  # the reboot: the link waits for the vehicle to be back and ready
        await link.vehicles.wait_ready(v.sysid, timeout=READY)


def test_a_survey_flown_on_arducopter_is_counted_from_its_camera_feedback_and_covers_the_patch(netns, tmp_path):
    raw = tmp_path / "raw.yaml"
    raw.write_text(SURVEY)
    vehicles = vehicles_for(load_mission(raw), params={"a": {"CAM1_TYPE": 1}})
    (v,) = vehicles
    path = tmp_path / "mission.yaml"
    path.write_text(SURVEY.replace("link: udpin://127.0.0.1:14550", f"link: {v.url}"))

    def body():
        with SitlFleet(vehicles, speedup=Run.time_scale):
            asyncio.run(camera_at_boot(v))
            run = Run(path, tmp_path)
            return run.finish(), run.lines(), run.stderr()

    rc, lines, err = in_netns(netns, body, timeout=380)
    assert rc == 0, err[-2000:] + "\n".join(map(str, lines[-12:]))
    (report,) = [r for r in lines if r["type"] == "survey"]
    feedback = [m for m in frames(tmp_path / "tlog-run", v.url) if m.get_type() == "CAMERA_FEEDBACK"]
    assert feedback, "ArduCopter sent no CAMERA_FEEDBACK"
    # every photo the copter reported on a lane is counted, at the place it reported
    assert len(report["photos"]["a"]) == len(feedback)
    assert report["flown"] == report["lanes"] > 0
    assert report["covered"] >= 0.995, report["covered"]
    assert lines[-1]["type"] == "finished" and lines[-1]["status"] == "complete"
    print(f"photos {len(feedback)} lanes {report['lanes']} covered {report['covered']}")
