"""Pre-flight: can each vehicle give the evidence its tasks need? A vehicle with photo tasks takes pictures
only with a camera: a MAVLink camera component heard, or its autopilot's camera backend set (ArduPilot's
CAM1_TYPE, PX4's TRIG_MODE, read with `link.params`). Said as a warning before the start: its photo
tasks would end as `service_lost` (gcs.execution.evidence)."""

from __future__ import annotations

import asyncio
import math
from collections.abc import Callable, Mapping

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from gcs.execution.fleetlinks import FleetLinks
from gcs.execution.records import Warned
from missions.model import Mission
from vehicles.geo import to_local

CAMERA_PARAM = {mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA: "CAM1_TYPE", mavlink.MAV_AUTOPILOT_PX4: "TRIG_MODE"}
HEARD_S = 2.0  # wall seconds a camera component gets to be heard (it beats at 1 Hz)
# metres a vehicle may stand from its start point unsaid: GPS wander on the ground (a few metres) passes, a
# vehicle set down at the wrong place does not (its first leg and the plan's times are wrong)
START_BOUND = {"copter": 10.0, "rover": 10.0}
COMPASS = ("north", "north-east", "east", "south-east", "south", "south-west", "west", "north-west")


def away_from_start(mission: Mission, positions: Mapping[str, tuple[float, float]], now: float) -> list[Warned]:
    """A warning for each vehicle whose reported position (lat, lon) is beyond its kind's bound from its start
    point in the mission file: how far and which way."""
    out = []
    for v, (lat, lon) in sorted(positions.items()):
        vehicle = mission.vehicles[v]
        east, north = to_local(mission.origin.lat, mission.origin.lon, lat, lon)
        se, sn = mission.map.points[vehicle.start]
        de, dn = east - se, north - sn
        far, bound = math.hypot(de, dn), START_BOUND[vehicle.kind]
        if far <= bound:
            continue
        way = COMPASS[round(math.degrees(math.atan2(de, dn)) / 45.0) % 8]
        out.append(
            Warned(
                time=now,
                vehicle=v,
                detail=f"{v} is {far:.0f} m {way} of its start point {vehicle.start} (more than {bound:g} m for a "
                f"{vehicle.kind}): its first leg and the plan's times start from {vehicle.start}",
            )
        )
    return out


async def cameras(links: FleetLinks, photos: Mapping[str, Mapping[str, str]], now: Callable[[], float]) -> list[Warned]:
    """A warning for each vehicle whose photo tasks it cannot give evidence for (no camera component heard,
    its camera backend parameter 0), or may not (the parameter unanswered)."""
    tasks: dict[str, list[str]] = {}
    for task, by in sorted(photos.items()):
        for v in by:
            tasks.setdefault(v, []).append(task)

    async def one(v: str) -> Warned | None:
        link, sysid = links.link(v), links.sysid[v]

        def camera_heard() -> bool:
            st = link.registry.get(sysid)
            return st is not None and any(c.mav_type == mavlink.MAV_TYPE_CAMERA for c in st.components)

        if await link.vehicles.wait_until(camera_heard, HEARD_S):
            return None
        st = link.registry.get(sysid)
        name = CAMERA_PARAM.get(st.autopilot) if st is not None else None
        got = (await link.params.read(sysid, (name,))).get(name) if name is not None else None
        value = got.value if got is not None else None
        if value is not None and value != 0:
            return None
        said = (
            f"{name} {value:g}: no camera backend"
            if value is not None
            else f"{name or 'no camera parameter'} unanswered"
        )
        return Warned(
            time=now(),
            vehicle=v,
            detail=f"{v} may take no picture ({said}, no camera component heard): "
            f"{', '.join(tasks[v])} would end as service_lost",
        )

    found = await asyncio.gather(*(one(v) for v in sorted(tasks)))
    return [w for w in found if w is not None]
