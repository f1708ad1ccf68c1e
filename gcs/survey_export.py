"""A vehicle's survey runs as QGC survey complex items over the stretches of its items that fly them:
from the waypoint where the camera first goes on to the item that turns it off for the last time."""

from __future__ import annotations

from collections.abc import Sequence

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from missions.model import Mission
from missions.schedule import Schedule
from missions.survey.camera import lane_spacing
from missions.survey.pieces import layout_of
from vehicles.files.qgc_survey import QgcSurvey
from vehicles.geo import to_latlon
from vehicles.items import MissionItem

TRIGGER = mavlink.MAV_CMD_DO_SET_CAM_TRIGG_DIST
WAYPOINT = mavlink.MAV_CMD_NAV_WAYPOINT


def stretches(items: Sequence[MissionItem]) -> list[tuple[int, int]]:
    """(first, last) seq of each stretch of waypoints and camera triggers that turns the camera on and off."""
    out: list[tuple[int, int]] = []
    i = 0
    while i < len(items) - 1:
        if items[i].command == WAYPOINT and items[i + 1].command == TRIGGER and (items[i + 1].param1 or 0) > 0:
            j, last = i + 1, i + 1
            while j < len(items) and items[j].command in (WAYPOINT, TRIGGER):
                if items[j].command == TRIGGER and not items[j].param1:
                    last = j
                j += 1
            out.append((items[i].seq, items[last].seq))
            i = last + 1
        else:
            i += 1
    return out


def qgc_surveys(
    mission: Mission, schedule: Schedule, vehicle: str, items: Sequence[MissionItem]
) -> tuple[QgcSurvey, ...]:
    """The vehicle's survey runs, in time order, over its items' camera stretches (items numbered from 1
    after home, as QGC's doJumpId); none if the two do not pair up one for one."""
    runs = sorted(
        ((r, s.task) for s in schedule.surveys for r in s.runs if r.vehicle == vehicle), key=lambda rt: rt[0].start
    )
    found = stretches(items)
    if len(found) != len(runs):
        return ()
    o = mission.origin
    alt = mission.vehicles[vehicle].altitude
    out = []
    for (run, task), (first, last) in zip(runs, found, strict=True):
        survey = mission.surveys[task].survey
        assert survey is not None
        area = mission.areas[survey.area]
        footprint = layout_of(mission, task).flyer(vehicle).footprint
        out.append(
            QgcSurvey(
                first=first,
                last=last,
                polygon=tuple(to_latlon(o.lat, o.lon, e, n) for e, n in area.polygon),
                angle=survey.angle,
                altitude=alt if alt is not None else items[first].z,
                spacing=lane_spacing(footprint, survey.side),
                trigger=run.trigger,
                turnaround=survey.turnaround,
                shots=run.photos,
                transects=tuple(to_latlon(o.lat, o.lon, e, n) for lane in run.lanes for e, n in lane),
            )
        )
    return tuple(out)
