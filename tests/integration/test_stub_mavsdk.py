"""mavsdk (MAVSDK C++ through its ctypes binding), an independent MAVLink GCS, against
stub vehicles over real UDP on 127.0.0.1: upload, download identical, start, progress."""

from __future__ import annotations

import asyncio
import contextlib
from collections.abc import AsyncIterator
from typing import Any

import pytest
from mavsdk import ComponentType, Configuration
from mavsdk.asyncio import Mavsdk
from mavsdk.asyncio.plugins.action import ActionAsync
from mavsdk.asyncio.plugins.mission_raw import MissionRawAsync
from mavsdk.plugins.mission_raw import MissionItem
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from sitl_stub import StubFleet, VehicleSpec
from sitl_stub.kinematics import offset

pytestmark = [pytest.mark.slow, pytest.mark.timeout(120)]

M = mavlink
LAT, LON, ALT = 43.5650, 1.4740, 150.0


def mission(sysid_home: tuple[float, float, float]) -> list[MissionItem]:
    """Home (as the vehicle reports it), takeoff, two waypoints, land."""
    lat, lon, alt = sysid_home
    wp1, wp2 = offset(lat, lon, 60.0, 0.0), offset(lat, lon, 60.0, 60.0)

    def it(seq, frame, cmd, x=0, y=0, z=0.0, current=0, p1=0.0):
        return MissionItem(
            seq=seq,
            frame=frame,
            command=cmd,
            current=current,
            autocontinue=1,
            param1=p1,
            param2=0.0,
            param3=0.0,
            param4=0.0,
            x=x,
            y=y,
            z=z,
            mission_type=0,
        )

    rel = M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT
    return [
        it(0, M.MAV_FRAME_GLOBAL, M.MAV_CMD_NAV_WAYPOINT, round(lat * 1e7), round(lon * 1e7), alt, current=1),
        it(1, rel, M.MAV_CMD_NAV_TAKEOFF, z=15.0),
        it(2, rel, M.MAV_CMD_NAV_WAYPOINT, round(wp1[0] * 1e7), round(wp1[1] * 1e7), 15.0, p1=2.0),
        it(3, rel, M.MAV_CMD_NAV_WAYPOINT, round(wp2[0] * 1e7), round(wp2[1] * 1e7), 15.0),
        it(4, rel, M.MAV_CMD_NAV_LAND),
    ]


def fields(items) -> list[tuple]:
    return [
        (
            i.seq,
            i.frame,
            i.command,
            i.current,
            i.autocontinue,
            i.param1,
            i.param2,
            i.param3,
            i.param4,
            i.x,
            i.y,
            round(i.z, 3),
            i.mission_type,
        )
        for i in items
    ]


def as_ardupilot_keeps(items) -> list[tuple]:
    """`fields` of the mission as ArduPilot reads it back: relative frames without _INT, current 0,
    a landing's yaw direction +1 in param4."""
    out = []
    for row in fields(items):
        seq, frame, cmd, _, ac, p1, p2, p3, p4, x, y, z, mt = row
        frame = {M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT: M.MAV_FRAME_GLOBAL_RELATIVE_ALT}.get(frame, frame)
        p4 = 1.0 if cmd == M.MAV_CMD_NAV_LAND else p4
        out.append((seq, frame, cmd, 0, ac, p1, p2, p3, p4, x, y, z, mt))
    return out


async def booted(fleet: StubFleet, sysid: int) -> None:
    # mavsdk does not wait for MAV_STATE_BOOT to end (ArduPilot refuses missions until then)
    await fleet.wait_until(lambda f: not f.state(sysid).booting)


# MAVSDK's ground station is sysid 245: the stub obeys it when told (as ArduPilot with MAV_GCS_SYSID 245)
MAVSDK_GCS = (245,)


def one_vehicle(kind: str, sysid: int, **options: Any) -> StubFleet:
    """A fleet of one stub vehicle at the test's home, obeying mavsdk's ground station."""
    spec = VehicleSpec(kind=kind, sysid=sysid, lat=LAT, lon=LON, alt=ALT)
    return StubFleet([spec], link="udpout://127.0.0.1:0", gcs_sysids=MAVSDK_GCS, **options)


@contextlib.asynccontextmanager
async def mavsdk_on(fleet: StubFleet) -> AsyncIterator[Mavsdk]:
    """A mavsdk ground station on the fleet's port, destroyed on exit."""
    sdk = Mavsdk(Configuration.create_with_component_type(ComponentType.GROUND_STATION))
    try:
        # The stub binds the port; mavsdk sends to it (GCS-side udpout) from a free port.
        await sdk.add_any_connection(f"udpout://127.0.0.1:{fleet.address()[1]}")
        yield sdk
    finally:
        sdk.destroy()


async def test_mavsdk_uploads_downloads_identical_starts_and_sees_progress():
    fleet = one_vehicle("copter", 1, speedup=20.0, ready_after=1.0)
    async with fleet, mavsdk_on(fleet) as sdk:
        system = await sdk.first_autopilot(timeout_s=20.0)
        assert system is not None and await system.get_system_id() == 1
        raw = MissionRawAsync(system)
        items = mission((LAT, LON, ALT))
        await booted(fleet, 1)
        await raw.upload_mission(items)
        assert len(fleet.state(1).mission) == 5
        back = await raw.download_mission()
        assert fields(back) == as_ardupilot_keeps(items)

        await fleet.wait_until(lambda f: f.state(1).ready)
        await ActionAsync(system).arm()
        await raw.start_mission()
        seen = []
        progress = raw.subscribe_mission_progress()

        async def follow():
            async for p in progress:
                seen.append(p.current)
                if p.current >= 4:  # the landing
                    return

        await asyncio.wait_for(follow(), 40.0)
        await progress.aclose()
        assert seen == sorted(seen) and seen[-1] == 4 and len(set(seen)) >= 3
        await fleet.wait_until(lambda f: not f.state(1).armed, timeout=40.0)
        s = fleet.state(1)
        # landed and disarmed: no MISSION_ITEM_REACHED for the landing, the mission back at 1
        assert s.reached == (1, 2, 3) and s.mode_name == "AUTO" and s.landed
        assert (s.current_seq, s.mission_state) == (1, M.MISSION_STATE_ACTIVE)


async def test_mavsdk_sees_several_vehicles_on_one_port_and_routes_by_sysid():
    specs = [
        VehicleSpec(kind=k, sysid=s, lat=LAT, lon=LON + 1e-4 * s, alt=ALT)
        for k, s in (("copter", 1), ("copter", 2), ("rover", 3))
    ]
    fleet = StubFleet(specs, link="udpout://127.0.0.1:0", speedup=5.0, ready_after=0.0, gcs_sysids=MAVSDK_GCS)
    async with fleet, mavsdk_on(fleet) as sdk:
        for _ in range(200):
            systems = await sdk.get_systems()
            ids = {await s.get_system_id() for s in systems if await s.has_autopilot()}
            if ids == {1, 2, 3}:
                break
            await asyncio.sleep(0.1)
        assert ids == {1, 2, 3}
        by_id = {await s.get_system_id(): s for s in systems}
        second = by_id[2]
        for sysid in (1, 2, 3):
            await booted(fleet, sysid)
        await fleet.wait_until(lambda f: all(s.ready for s in f.states().values()))
        await MissionRawAsync(second).upload_mission(mission((LAT, LON + 2e-4, ALT)))
        states = fleet.states()
        assert len(states[2].mission) == 5
        assert len(states[1].mission) == 1 and len(states[3].mission) == 1  # home only
        back = await MissionRawAsync(second).download_mission()
        assert back[0].y == round((LON + 2e-4) * 1e7)  # vehicle 2's own home


async def test_mavsdk_also_answers_the_legacy_mission_request_of_ardupilot_mode():
    # Measured with mavsdk 4.1.0: it answers MISSION_REQUEST (msg 40) with MISSION_ITEM_INT.
    fleet = one_vehicle("rover", 7, ardupilot_legacy=True)
    sent: list[str] = []
    server = fleet.vehicles[7].protocol
    original = server._request
    server._request = lambda up, now: sent.append(type(r := original(up, now)).__name__) or r
    async with fleet, mavsdk_on(fleet) as sdk:
        system = await sdk.first_autopilot(timeout_s=20.0)
        items = mission((LAT, LON, ALT))
        await fleet.wait_until(lambda f: f.state(7).ready)  # home is all zeros before a position
        await MissionRawAsync(system).upload_mission(items)
        assert fields(await MissionRawAsync(system).download_mission()) == as_ardupilot_keeps(items)
    assert sent and set(sent) == {"MAVLink_mission_request_message"}
    assert server.stats["retries"] == 0


async def test_mavsdk_sets_a_do_item_current_while_disarmed():
    # Issue 23: MAVSDK's set_current_mission_item waits for MISSION_CURRENT to say the seq it asked for;
    # ArduCopter SITL echoes it (0.55 s), the stub answered the next nav item and MAVSDK looped forever
    fleet = one_vehicle("copter", 1, speedup=5.0, ready_after=1.0)
    async with fleet, mavsdk_on(fleet) as sdk:
        system = await sdk.first_autopilot(timeout_s=20.0)
        raw = MissionRawAsync(system)
        items = mission((LAT, LON, ALT))
        speed = MissionItem(2, M.MAV_FRAME_MISSION, M.MAV_CMD_DO_CHANGE_SPEED, 0, 1, 1, 3, -1, 0, 0, 0, 0, 0)
        items = [*items[:2], speed, *(replace_seq(it, it.seq + 1) for it in items[2:])]
        await booted(fleet, 1)
        await raw.upload_mission(items)
        await asyncio.wait_for(raw.set_current_mission_item(2), 15.0)
        s = fleet.state(1)
        assert (s.current_seq, s.mission_state, s.armed) == (3, M.MISSION_STATE_NOT_STARTED, False)


def replace_seq(it: MissionItem, seq: int) -> MissionItem:
    return MissionItem(
        seq,
        it.frame,
        it.command,
        it.current,
        it.autocontinue,
        it.param1,
        it.param2,
        it.param3,
        it.param4,
        it.x,
        it.y,
        it.z,
        it.mission_type,
    )
