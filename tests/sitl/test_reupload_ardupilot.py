"""A copter re-uploaded on ArduCopter SITL while it is inside its photo task carries on there (issue 23,
item 1): its partner is killed, the repair gives it the partner's work, and the copter's own CAMERA_FEEDBACK
counts one picture per photo task it started, not one more for the task it was in. The camera backend is
made at boot: CAM1_TYPE is set, then each vehicle rebooted, before the run (as in
tests/sitl/test_camera_ardupilot.py; given with --defaults it reads back 0)."""

from __future__ import annotations

import asyncio
import contextlib
from pathlib import Path

import pytest
from pymavlink.dialects.v20 import ardupilotmega as C

from gcs.sitl import SitlFleet, SitlVehicle, vehicles_for
from missions.loader import load_mission
from tests.sitl.conftest import in_netns
from tests.sitl.test_link_ardupilot import READY
from tests.sitl.test_run_ardupilot import SPEEDUP, Run, frames
from vehicles.link import Received, open_link

pytestmark = pytest.mark.timeout(300)

# a photographs the west for 60 s; b the east, then the far point. b is killed as a's photo begins: far
# goes to a, whose mission is rewritten while it waits out the west
PAIR = """
mission: sitl-reupload
origin: {lat: 43.5650, lon: 1.4740, alt: 0}
weights: {time: 1.0, reward: 10.0, cost: 0.1}
map:
  points: {base: [0, 0], west: [-80, 30], east: [80, 30], far: [120, 60]}
vehicles:
  a: {kind: copter, sysid: 31, link: udpin://127.0.0.1:14550, start: base, speed: 8, services: {fly: 1, cam_ir: 1}}
  b: {kind: copter, sysid: 32, link: udpin://127.0.0.1:14550, start: base, speed: 8, services: {fly: 1, cam_ir: 1}}
goals:
  g: {all: [west, east, far]}
tasks:
  west: {at: west, recipes: [{name: ir, needs: {cam_ir: 1}, duration: [60, 60], reward: 5, cost: 1}]}
  east: {at: east, recipes: [{name: ir, needs: {cam_ir: 1}, duration: [10, 10], reward: 5, cost: 1}]}
  far:
    at: far
    after: [east]
    recipes: [{name: ir, needs: {cam_ir: 1}, duration: [10, 10], reward: 5, cost: 1}]
"""


async def with_camera(v: SitlVehicle) -> None:
    """CAM1_TYPE 1 (servo) set, read back, and the vehicle rebooted so that its camera backend exists."""
    async with open_link(v.url) as link:
        await link.vehicles.wait_ready(v.sysid, timeout=READY)

        async def set_param() -> None:
            async with contextlib.aclosing(link.events()) as stream:
                link.send(C.MAVLink_param_set_message(v.sysid, 1, b"CAM1_TYPE", 1.0, C.MAV_PARAM_TYPE_INT8), v.sysid)
                async for ev in stream:
                    m = ev.msg if isinstance(ev, Received) else None
                    if (
                        m is not None
                        and m.get_type() == "PARAM_VALUE"
                        and m.param_id == "CAM1_TYPE"
                        and m.param_value == 1
                    ):
                        return

        await asyncio.wait_for(set_param(), 30)
        await link.command.send(v.sysid, C.MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN, 1, 0, 0, 0, 0, 0, 0)
        await asyncio.sleep(2)  # the reboot: then the vehicle is back and ready
        await link.vehicles.wait_ready(v.sysid, timeout=READY)


def test_a_copter_re_uploaded_inside_its_photo_takes_the_photo_once(netns, tmp_path: Path):
    raw = tmp_path / "raw.yaml"
    raw.write_text(PAIR)
    vehicles = vehicles_for(load_mission(raw))
    text = PAIR
    for v in vehicles:
        text = text.replace(f"sysid: {v.sysid}, link: udpin://127.0.0.1:14550", f"sysid: {v.sysid}, link: {v.url}")
    path = tmp_path / "mission.yaml"
    path.write_text(text)
    a = next(v for v in vehicles if v.name == "a")

    def body():
        # a fresh directory: nothing to wipe, and the parameter kept over the reboot
        with SitlFleet(vehicles, speedup=SPEEDUP, wipe=False) as fleet:
            for v in vehicles:
                asyncio.run(with_camera(v))
            run = Run(path, tmp_path, "--heartbeat-timeout", "2")
            plan = run.wait_for(lambda r: r["type"] == "plan")
            assert plan["tasks"]["west"]["agents"] == ["a"] and plan["tasks"]["far"]["agents"] == ["b"], plan
            run.wait_for(lambda r: r["type"] == "firing" and "west" in r["started"])
            fleet.kill("b")
            rc = run.finish()
            return rc, run.lines(), run.stderr()

    rc, lines, err = in_netns(netns, body, timeout=280)
    assert rc == 0, err[-2000:] + "\n".join(map(str, lines[-12:]))
    v2 = next(r for r in lines if r["type"] == "plan" and r["version"] == 2)
    assert "a" in v2["uploaded"] and v2["tasks"]["far"]["agents"] == ["a"], v2
    assert v2["tasks"]["west"]["start"] == next(r for r in lines if r["type"] == "plan")["tasks"]["west"]["start"]
    firings = [r for r in lines if r["type"] == "firing"]
    began = [r for r in firings if "west" in r["started"]]
    assert len(began) == 1, f"west started again after the re-upload: {firings}"
    finished = next(r for r in lines if r["type"] == "finished")
    assert finished["status"] == "complete" and "far" in finished["done"], finished
    # a's own pictures, from its CAMERA_FEEDBACK: one per photo task it started (west, far, and east when
    # b had not started it), not one more for the west it was in when its mission was rewritten
    mine = [t for t in ("west", "east", "far") if any(t in r["started"] and "a" in r["vehicles"] for r in firings)]
    log = frames(tmp_path / "tlog-run", a.url)
    feedback = [m for m in log if m.get_type() == "CAMERA_FEEDBACK"]
    assert len(feedback) == len(mine), (len(feedback), mine)
    # and ArduCopter's own account of its mission: the camera item started once per task (it restarts the
    # wait it was in after the upload: "Mission: 6 LoitTime" twice, "DigiCamCtrl" not again)
    texts = [m.text for m in log if m.get_type() == "STATUSTEXT" and m.get_srcSystem() == a.sysid]
    assert sum(t.startswith("Mission: ") and t.endswith("DigiCamCtrl") for t in texts) == len(mine), texts
    # and the west lasted its 60 s, not 60 s more from the re-upload: the wait carried on with the time left
    ended = next(r["time"] for r in firings if "west" in r["finished"])
    assert ended - began[0]["time"] < 60.0 + 15.0, (began[0]["time"], ended)
