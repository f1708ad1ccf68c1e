"""Pre-flight: can each vehicle give the evidence its tasks need? A vehicle with photo tasks takes pictures
only with a camera: a MAVLink camera component heard, or its autopilot's camera backend set (ArduPilot's
CAM1_TYPE, PX4's TRIG_MODE, read with `link.params`). Said as a warning before the start: its photo
tasks would end as `service_lost` (gcs.execution.evidence)."""

from __future__ import annotations

import asyncio
from collections.abc import Callable, Mapping

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from gcs.execution.fleetlinks import FleetLinks
from gcs.execution.records import Warned

CAMERA_PARAM = {mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA: "CAM1_TYPE", mavlink.MAV_AUTOPILOT_PX4: "TRIG_MODE"}
HEARD_S = 2.0  # wall seconds a camera component gets to be heard (it beats at 1 Hz)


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
