"""The safety layer (gcs.safety, gcs.safety_link) on real ArduCopter and ArduRover 4.7 SITL: a flying copter's
disarm refused by the GCS and by ArduPilot itself (its COMMAND_ACK and words), hold (BRAKE), RTL and land to
the ground, where ArduPilot disarms it; a rover's land (HOLD, then disarm). Both instances and the links run in
the test's private network namespace."""

from __future__ import annotations

import asyncio
import time

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from gcs.safety import Decision, Step
from gcs.safety_link import FleetSafety
from missions import parse_mission
from tests.conftest import until
from tests.sitl.ardupilot_missions import beside_sitl, mission_text, sitl_vehicles
from vehicles.link import LinkError, ProtocolTimeouts, open_link

pytestmark = pytest.mark.timeout(300)
READY = 90.0  # wall seconds a vehicle may take to get a position on a loaded machine


async def arm_in(link, sysid: int, mode: str, timeout: float = READY) -> None:
    """Switch to `mode` and arm, again and again while the vehicle has no position yet."""
    deadline = time.monotonic() + timeout
    while True:
        try:
            await link.command.set_mode(sysid, mode)
            await link.command.arm(sysid)
            return
        except LinkError:
            if time.monotonic() > deadline:
                raise
            await asyncio.sleep(1.0)


def test_disarm_rtl_land_and_hold_on_the_real_copter_and_rover(netns):
    vehicles = sitl_vehicles()
    by_kind = {v.kind: v for v in vehicles}
    copter, rover = by_kind["copter"], by_kind["rover"]
    mission = parse_mission(mission_text({v.name: v.url for v in vehicles}))

    async def body(fleet):
        out: dict = {}
        timeouts = ProtocolTimeouts(arm_timeout=5.0)
        async with open_link(copter.url, timeouts=timeouts) as cl, open_link(rover.url, timeouts=timeouts) as rl:
            links = {copter.url: cl, rover.url: rl}
            safety = FleetSafety(mission, links)
            await cl.vehicles.wait_ready(copter.sysid, timeout=READY)
            await rl.vehicles.wait_ready(rover.sysid, timeout=READY)
            out["idle"] = await safety.command("disarm", None)
            # the copter takes off in GUIDED to 15 m
            await arm_in(cl, copter.sysid, "GUIDED")
            await cl.command.send(copter.sysid, mavlink.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 15)

            def alt() -> float:
                st = cl.registry.get(copter.sysid)
                return st.position.relative_alt if st.position is not None else 0.0

            await until(lambda: alt() > 8.0, 60, "the copter above 8 m")
            out["gcs_refuses"] = (await safety.command("disarm", copter.name)).outcome(copter.name)
            # what ArduPilot itself says to a plain disarm in flight (the GCS's check bypassed)
            plain = Decision(vehicle=copter.name, command="disarm", steps=(Step(action="disarm"),))
            out["ardupilot_refuses"] = (await safety.carry_out("disarm", [plain], why="test")).outcome(copter.name)
            out["still_armed"] = cl.registry.get(copter.sysid).armed
            out["hold"] = (await safety.command("hold", copter.name)).outcome(copter.name)
            out["hold_mode"] = cl.registry.get(copter.sysid).mode
            out["rtl"] = (await safety.command("rtl", copter.name)).outcome(copter.name)
            out["rtl_mode"] = cl.registry.get(copter.sysid).mode
            out["land"] = (await safety.command("land", copter.name)).outcome(copter.name)
            await until(lambda: not cl.registry.get(copter.sysid).armed, 120, "the copter landed and disarmed")
            out["landed_alt"] = alt()
            # the rover: armed in MANUAL, held, then "landed": HOLD and disarmed
            await arm_in(rl, rover.sysid, "MANUAL")
            await until(lambda: rl.registry.get(rover.sysid).armed, 10, "the rover's heartbeat saying armed")
            out["rover_hold"] = (await safety.command("hold", rover.name)).outcome(rover.name)
            out["rover_land"] = (await safety.command("land", rover.name)).outcome(rover.name)
            await until(lambda: not rl.registry.get(rover.sysid).armed, 10, "the rover disarmed")
            out["rover_mode"] = rl.registry.get(rover.sysid).mode
            out["texts"] = [t.text for t in cl.registry.texts()]
        return out

    out = beside_sitl(netns, vehicles, body, speedup=5.0, timeout=260)
    assert [o.done for o in out["idle"].outcomes] == ["nothing to do: not armed"] * 2
    assert not out["gcs_refuses"].ok and "refused: flying" in out["gcs_refuses"].done
    refused = out["ardupilot_refuses"]
    assert not refused.ok and refused.reason is not None and "disarm" in refused.done, refused
    assert out["still_armed"] is True
    assert out["hold"].ok and out["hold"].done == "mode BRAKE" and out["hold_mode"] == "BRAKE"
    assert out["rtl"].ok and out["rtl_mode"] == "RTL"
    assert out["land"].ok and out["land"].done == "mode LAND"
    assert out["landed_alt"] < 1.0
    assert out["rover_hold"].ok and out["rover_hold"].done == "mode HOLD"
    assert out["rover_land"].ok and out["rover_land"].done.startswith("mode HOLD, disarmed")
    assert out["rover_mode"] == "HOLD"
    print("\nArduCopter refusing a plain disarm in flight:", refused.line())
    print("GCS refusing it:", out["gcs_refuses"].line())
    print("rover land:", out["rover_land"].line())
