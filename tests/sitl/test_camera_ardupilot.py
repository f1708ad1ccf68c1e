"""The camera command the GCS puts in a copter's mission (`DO_DIGICAM_CONTROL`, shoot = 1) takes a picture
on ArduCopter 4.7 SITL: CAMERA_FEEDBACK comes, CAMERA_CAPTURE_STATUS counts it; shoot = 0 takes none (what
the stub does too). The camera backend is made at boot, so CAM1_TYPE is set, then the vehicle rebooted
(SITL without -w keeps its parameters across the reboot)."""

from __future__ import annotations

import asyncio
import contextlib

import pytest
from pymavlink.dialects.v20 import ardupilotmega as C

from gcs.sitl import SitlFleet
from tests.sitl.ardupilot_missions import fleet_plan
from tests.sitl.conftest import SPEEDUP, in_netns
from tests.sitl.test_link_ardupilot import READY, vehicle
from vehicles.link import Received, open_link

pytestmark = pytest.mark.timeout(200)
STATUS = C.MAVLINK_MSG_ID_CAMERA_CAPTURE_STATUS


def test_the_gcs_s_camera_command_takes_a_picture_on_arducopter_and_shoot_0_takes_none(netns):
    v = vehicle("copter")
    cam = next(it for it in fleet_plan().items["a"] if it.command == C.MAV_CMD_DO_DIGICAM_CONTROL)
    shoot = (cam.param1 or 0.0, cam.param2 or 0.0, cam.param3 or 0.0, cam.param4 or 0.0, cam.x, cam.y, cam.z)
    assert shoot[4] == 1.0  # param5, in x for a command without a position

    async def body():
        async with open_link(v.url) as link:
            await link.vehicles.wait_ready(v.sysid, timeout=READY)
            link.send(C.MAVLink_param_set_message(v.sysid, 1, b"CAM1_TYPE", 1.0, C.MAV_PARAM_TYPE_INT8), v.sysid)
            got: list = []

            async def watch():
                async with contextlib.aclosing(link.events()) as stream:
                    async for ev in stream:
                        if isinstance(ev, Received) and ev.msg.get_type() in (
                            "CAMERA_FEEDBACK",
                            "CAMERA_CAPTURE_STATUS",
                            "PARAM_VALUE",
                        ):
                            got.append(ev.msg)

            watcher = asyncio.create_task(watch())

            async def until(pred, what: str, timeout: float = 30.0):
                async def wait():
                    while not (hit := [m for m in got if pred(m)]):
                        await asyncio.sleep(0.05)
                    return hit[-1]

                try:
                    return await asyncio.wait_for(wait(), timeout)
                except TimeoutError:
                    raise AssertionError(f"{what}: not within {timeout:g} s") from None

            await until(
                lambda m: m.get_type() == "PARAM_VALUE" and m.param_id == "CAM1_TYPE" and m.param_value == 1,
                "CAM1_TYPE set",
            )
            await link.command.send(v.sysid, C.MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN, 1, 0, 0, 0, 0, 0, 0)
            await asyncio.sleep(2)  # the reboot: the link waits for the vehicle to be back and ready
            await link.vehicles.wait_ready(v.sysid, timeout=READY)

            async def images() -> int:
                n = len(got)
                await link.command.send(v.sysid, C.MAV_CMD_REQUEST_MESSAGE, STATUS, 0, 0, 0, 0, 0, 0)
                return (
                    await until(
                        lambda m: m.get_type() == "CAMERA_CAPTURE_STATUS" and got.index(m) >= n, "CAMERA_CAPTURE_STATUS"
                    )
                ).image_count

            out = {"before": await images()}
            await link.command.send(v.sysid, C.MAV_CMD_DO_DIGICAM_CONTROL, *shoot[:4], 0.0, *shoot[5:])
            out["after shoot=0"] = await images()
            out["feedback after shoot=0"] = sum(m.get_type() == "CAMERA_FEEDBACK" for m in got)
            await link.command.send(v.sysid, C.MAV_CMD_DO_DIGICAM_CONTROL, *shoot)
            feedback = await until(lambda m: m.get_type() == "CAMERA_FEEDBACK", "CAMERA_FEEDBACK")
            out["after shoot=1"] = await images()
            out["feedback image"] = feedback.img_idx  # its position is the estimate's: 0 before the EKF has one
            watcher.cancel()
            return out

    def run():
        with SitlFleet([v], speedup=SPEEDUP, wipe=False):  # a fresh directory: nothing to wipe; kept over the reboot
            return asyncio.run(asyncio.wait_for(body(), 150))

    out = in_netns(netns, run, timeout=180)
    assert out == {
        "before": 0,
        "after shoot=0": 0,
        "feedback after shoot=0": 0,
        "after shoot=1": 1,
        "feedback image": 1,
    }
