"""A mission file's geofence and rally points as MAVLink items (mission types 1 and 2), as QGroundControl
sends them: a polygon's vertices each carry the vertex count in param1, a circle its radius."""

from __future__ import annotations

from collections.abc import Sequence

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from missions.model import FenceZone, RallyPoint
from vehicles.items import MissionItem

FENCE = mavlink.MAV_MISSION_TYPE_FENCE
RALLY = mavlink.MAV_MISSION_TYPE_RALLY
_VERTEX = {
    True: mavlink.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION,
    False: mavlink.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_EXCLUSION,
}
_CIRCLE = {True: mavlink.MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION, False: mavlink.MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION}


def fence_items(zones: Sequence[FenceZone]) -> tuple[MissionItem, ...]:
    """The zones as fence items, numbered from 0 (a polygon's vertices in order, then the next zone)."""
    out: list[MissionItem] = []
    for z in zones:
        if z.center is not None:
            places = [(z.center, _CIRCLE[z.inclusion], float(z.radius or 0.0))]
        else:
            places = [(v, _VERTEX[z.inclusion], float(len(z.polygon))) for v in z.polygon]
        for (lat, lon), command, p1 in places:
            out.append(
                MissionItem(
                    seq=len(out),
                    command=command,
                    frame=mavlink.MAV_FRAME_GLOBAL,
                    param1=p1,
                    x=lat,
                    y=lon,
                    z=0.0,
                    mission_type=FENCE,
                    ref="geofence",
                )
            )
    return tuple(out)


def rally_items(points: Sequence[RallyPoint]) -> tuple[MissionItem, ...]:
    """The rally points as items, altitude above home."""
    return tuple(
        MissionItem(
            seq=i,
            command=mavlink.MAV_CMD_NAV_RALLY_POINT,
            frame=mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT,
            x=p.lat,
            y=p.lon,
            z=p.alt,
            mission_type=RALLY,
            ref="rally",
        )
        for i, p in enumerate(points)
    )
