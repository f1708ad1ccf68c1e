"""Real PX4 SITL (SIH quad 10040 and Ackermann rover 10045, `../shared/px4-sitl`), booted once for every check:
`gcs upload` verifies both (PX4 takes item 0 as the first item: the plan's home is not sent), a download
reads the plan's items back in the plan's numbers, and PX4's refusals reach the operator in its own words:
an item it rejects (and the mission it keeps), a mode it will not take."""

from __future__ import annotations

import asyncio
import subprocess
import sys

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from gcs.px4_sitl import GCS_URL
from gcs.safety_link import FleetSafety
from missions.loader import parse_mission
from tests.sitl.px4_missions import VEHICLES, beside_px4, fleet_plan, write_mission
from vehicles.items import MissionItem
from vehicles.link import CommandRejected, MissionRejected, open_link

pytestmark = pytest.mark.timeout(240)


def test_px4_upload_verify_download_and_its_refusals_in_its_own_words(px4_netns, tmp_path):
    path = write_mission(tmp_path)
    plan = fleet_plan()
    got: dict = {}

    async def body(fleet):
        # `gcs upload` as a user runs it, beside the two PX4 instances (both on udpin://127.0.0.1:14550)
        proc = subprocess.run(
            [
                sys.executable,
                "-m",
                "gcs.cli",
                "upload",
                str(path),
                "--workers",
                "1",
                "--quiet",
                "--wait",
                "60",
            ],
            capture_output=True,
            text=True,
            timeout=120,
        )
        got["upload"] = proc
        async with open_link(GCS_URL) as link:
            for v in VEHICLES:
                await link.vehicles.wait_ready(v.sysid, timeout=60)
                got[v.name] = await link.mission.download(v.sysid)
                assert link.registry.get(v.sysid).firmware.name == "PX4"
            # an item PX4 rejects: a region of interest of an unknown mode (MAV_ROI 7)
            bad = [
                *plan.items["r"][:3],
                MissionItem(
                    seq=3,
                    command=mavlink.MAV_CMD_DO_SET_ROI,
                    frame=mavlink.MAV_FRAME_MISSION,
                    param1=7.0,
                ),
            ]
            with pytest.raises(MissionRejected) as refused:
                await link.mission.upload(2, bad)
            got["refused"] = str(refused.value)
            await link.mission.verify(2, plan.items["r"])  # a refused upload leaves PX4's mission as it was
            # a command PX4 has not: said before anything is sent
            servo = [
                *plan.items["r"][:2],
                MissionItem(
                    seq=2,
                    command=mavlink.MAV_CMD_DO_SET_SERVO,
                    frame=mavlink.MAV_FRAME_MISSION,
                    param1=9,
                    param2=1900,
                ),
            ]
            with pytest.raises(MissionRejected) as unsent:
                await link.mission.upload(2, servo)
            got["unsent"] = str(unsent.value)
            await link.mission.verify(1, plan.items["q"])
            # a mode it will not take (armed, holding: no offboard setpoints), with its reason; then disarmed
            await link.command.arm(2)
            while not link.registry.get(2).armed:  # the ack comes before the heartbeat saying so (1 Hz)
                await asyncio.sleep(0.05)
            try:
                with pytest.raises(CommandRejected) as mode:
                    await link.command.set_mode(2, "OFFBOARD")
                got["mode"] = str(mode.value)
                got["still"] = link.registry.get(2).mode
                # the safety layer's hold and land, PX4's way: AUTO.LOITER; a rover has no landing: hold, disarm
                safety = FleetSafety(plan.mission, {GCS_URL: link})
                got["hold"] = (await safety.command("hold", "r")).lines()
                got["hold_mode"] = link.registry.get(2).mode
                got["land"] = (await safety.command("land", "r")).lines()
                deadline = link.now() + 5.0  # disarmed as its heartbeat says, within a few beats
                while link.registry.get(2).armed and link.now() < deadline:
                    await asyncio.sleep(0.05)
                got["armed"] = link.registry.get(2).armed
                got["nothing"] = (await safety.command("rtl", "q")).lines()
            finally:
                if link.registry.get(2).armed:
                    await link.command.disarm(2)
            # a mission start it refuses: no mission any more
            await link.mission.clear(1)
            with pytest.raises(CommandRejected) as start:
                await link.mission.start(1)
            got["start"] = str(start.value)

    beside_px4(px4_netns, VEHICLES, body, timeout=150)
    r = got["upload"]
    assert r.returncode == 0, r.stdout + r.stderr
    rows = {ln.split()[0]: ln.split() for ln in r.stdout.splitlines() if ln.split()[:1] in (["q"], ["r"])}
    assert rows["q"][1:3] == ["1", str(len(plan.items["q"]))] and rows["q"][-1] == "yes"
    assert rows["r"][1:3] == ["2", str(len(plan.items["r"]))] and rows["r"][-1] == "yes"
    for name, want in plan.items.items():
        back = got[name]
        # PX4 holds the plan's items 1.. (no home), read back in the plan's numbers, frame 3 as 6
        assert [it.seq for it in back] == [it.seq for it in want[1:]]
        assert [it.command for it in back] == [it.command for it in want[1:]]
        assert {it.frame for it in back if it.frame != mavlink.MAV_FRAME_MISSION} == {
            mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT
        }
    assert back[0].command == mavlink.MAV_CMD_NAV_LOITER_UNLIM  # the rover's first hold, not a home waypoint
    # PX4's words, though its telemetry brings them after the ACK, and "Preflight Fail: …" at boot is not one
    assert got["refused"] == (
        "vehicle 2 rejected the mission at item 2 (DO_SET_ROI): MAV_MISSION_INVALID_PARAM1 (param1 = 7): "
        '"IGN MISSION_ITEM: Invalid item"'
    ), got["refused"]
    assert got["unsent"].startswith(
        "vehicle 2 would refuse item 2 (MAV_CMD_DO_SET_SERVO): PX4 has no mission "
        "command DO_SET_SERVO (PX4 has DO_SET_ACTUATOR); nothing was sent"
    )
    assert got["mode"] == (
        "vehicle 2 refused mode OFFBOARD: MAV_RESULT_TEMPORARILY_REJECTED (Switching to Offboard "
        "is currently not available)"
    ), got["mode"]
    assert got["still"] == "AUTO.LOITER"
    assert got["hold"] == ["r: hold ok: mode HOLD"] and got["hold_mode"] == "AUTO.LOITER"
    assert got["land"] == ["r: land ok: mode HOLD, disarmed — a rover has no landing: HOLD, then disarm"]
    assert got["armed"] is False
    assert got["nothing"] == ["q: rtl ok: nothing to do: not armed"]
    # with no mission at all PX4 mostly says nothing more; while its navigator still holds the cleared
    # mission it says why in its own words (both seen on this binary, depending on timing)
    assert got["start"] in (
        "vehicle 1 refused MAV_CMD_MISSION_START: MAV_RESULT_DENIED",
        "vehicle 1 refused MAV_CMD_MISSION_START: MAV_RESULT_DENIED (Mission start denied! No valid mission)",
    ), got["start"]
    assert parse_mission(path.read_text()).vehicles["q"].firmware == "px4"
