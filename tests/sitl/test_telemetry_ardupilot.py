"""What the operator reads, from real ArduCopter and ArduRover 4.7 SITL: the fleet table's altitude, ground
speed, GPS fix and satellites, home and distance to it fill in from the vehicle's own messages (the link asks
for GPS_RAW_INT and HOME_POSITION); its STATUSTEXTs reach the registry with their severity; a refused mode
change names the mode the firmware's way. SITL runs in the test's private network namespace."""

from __future__ import annotations

import asyncio
import contextlib
import time

import pytest

from gcs.console.fleet_table import cells
from gcs.console.model import VehicleRow, vehicle_messages
from missions.loader import parse_mission
from tests.sitl.ardupilot_missions import beside_sitl, mission_text, sitl_vehicles
from vehicles.link import CommandRejected, LinkError, open_link

pytestmark = pytest.mark.timeout(240)

READY = 60.0  # wall seconds a vehicle may take to boot on a loaded machine
FIXED = 120.0  # wall seconds for its GPS fix, home and position estimate


def test_the_fleet_table_telemetry_fills_in_from_arducopter_and_ardurover(netns):
    vehicles = sitl_vehicles()
    mission = parse_mission(mission_text({v.name: v.url for v in vehicles}))

    async def body(_fleet):
        async with contextlib.AsyncExitStack() as stack:
            links = {v.name: await stack.enter_async_context(open_link(v.url)) for v in vehicles}
            for v in vehicles:
                await links[v.name].vehicles.wait_ready(v.sysid, timeout=READY)

            def complete(v) -> bool:
                st = links[v.name].registry.get(v.sysid)
                return (
                    st is not None
                    and st.gps is not None
                    and st.gps.fix_type >= 3
                    and st.home is not None
                    and st.position is not None
                    and st.position.fixed
                    and st.home_distance is not None
                )

            deadline = time.monotonic() + FIXED
            while not all(complete(v) for v in vehicles):
                if time.monotonic() > deadline:
                    states = [links[v.name].registry.get(v.sysid) for v in vehicles if not complete(v)]
                    raise AssertionError(f"telemetry not complete within {FIXED:g} s: {states}")
                await asyncio.sleep(0.2)
            rows = {
                v.name: VehicleRow.from_state(
                    mission, v.name, links[v.name].registry.get(v.sysid), link_now=links[v.name].now()
                )
                for v in vehicles
            }
            texts = {v.name: links[v.name].registry.texts() for v in vehicles}
            # an ArduRover with no mission refuses AUTO; asked by number, it is still named
            rover = next(v for v in vehicles if v.kind == "rover")
            refusal = None
            try:
                await links[rover.name].command.set_mode(rover.sysid, 10)
            except (CommandRejected, LinkError) as e:
                refusal = str(e)
            return rows, texts, refusal, {v.name: links[v.name].now() for v in vehicles}

    rows, texts, refusal, now = beside_sitl(netns, vehicles, body, timeout=FIXED + READY + 30)
    for row in rows.values():
        assert row.gps_fix in ("3D", "DGPS", "RTK float", "RTK fixed"), row
        assert row.satellites is not None and row.satellites >= 6, row
        assert row.altitude is not None and abs(row.altitude) < 2.0, row  # on the ground, above home
        assert row.ground_speed is not None and row.ground_speed < 1.0, row
        assert row.home_distance is not None and row.home_distance < 5.0, row
        assert row.home is not None and abs(row.home[0]) < 5 and abs(row.home[1]) < 5, row  # home at the base
        shown = cells(row)
        assert all(
            (shown[c] if isinstance(shown[c], str) else shown[c].plain) != "—"
            for c in ("alt m", "speed", "gps", "home m")
        ), shown
    for name, said in texts.items():
        assert said, f"{name}: no STATUSTEXT heard"
        assert all(
            t.severity_name in ("EMERGENCY", "ALERT", "CRITICAL", "ERROR", "WARNING", "NOTICE", "INFO", "DEBUG")
            and t.text
            for t in said
        )
        sysid = mission.vehicles[name].sysid
        shown = vehicle_messages(said, {sysid: name}, link_now=now[name], wall_now=time.time())
        assert {m.vehicle for m in shown} == {name}
    assert refusal is not None and "AUTO" in refusal and " 10" not in refusal, refusal
