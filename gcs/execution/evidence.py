"""Evidence of work (issue 23, finding 2): a task whose items take pictures is done when its vehicles' cameras
say they took them (ArduPilot's CAMERA_FEEDBACK, PX4's CAMERA_TRIGGER, a MAVLink camera's
CAMERA_IMAGE_CAPTURED), not when its end transition fires. Pure: which tasks need it, whose photo it is.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import TYPE_CHECKING

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from gcs.fleetplan import FleetPlan
from vehicles.items import MissionItem

if TYPE_CHECKING:  # the monitor's Progress; the plan index (gcs.execution.active) imports this module
    from gcs.execution.monitor import Progress

# the messages a camera's picture is reported by, whichever sends it (autopilot or camera component)
PHOTO_MESSAGES = frozenset({"CAMERA_FEEDBACK", "CAMERA_TRIGGER", "CAMERA_IMAGE_CAPTURED"})


def shoots(it: MissionItem) -> bool:
    """The item takes a picture: DO_DIGICAM_CONTROL with shooting_cmd 1 (param5, kept in x) or IMAGE_START_CAPTURE.

    A survey lane's DO_SET_CAM_TRIGG_DIST is not counted yet: sitl_stub takes no picture for it (an interval
    series is not simulated), so a stub run could not show the evidence real firmware gives."""
    if it.command == mavlink.MAV_CMD_DO_DIGICAM_CONTROL:
        return it.x == 1
    return it.command == mavlink.MAV_CMD_IMAGE_START_CAPTURE


def photo_tasks(fleet: FleetPlan) -> dict[str, dict[str, str]]:
    """task -> vehicle -> the camera service whose photos are the task's evidence: for every task whose recipe
    uses a camera of the vehicle (a `cam*` service) and whose place in its items takes a picture. A place the
    projection shares with a task of no camera (a radio relay beside a stereo picture) asks for none."""
    net, schedule = fleet.net, fleet.schedule
    out: dict[str, dict[str, str]] = {}
    for v, items in fleet.items.items():
        for it in items:
            if not (shoots(it) and it.ref and it.ref in net.graph):
                continue
            task = net.place(it.ref).task
            if not task:
                continue
            try:
                needs = schedule.task(task).agents.get(v, {})
            except KeyError:
                continue
            cams = sorted(s for s in needs if s.startswith("cam"))
            if cams:
                out.setdefault(task, {})[v] = cams[0]
    return out


def photo_of(plan_photos: Mapping[str, Mapping[str, str]], p: Progress, vehicle: str) -> str | None:
    """The task a vehicle's photo is evidence for: one it is in (running) that wants its photo, else one whose
    end has fired while its photo was awaited (a report that came late); None if no task wants it."""
    for pool in (p.running, p.unproven):
        for task in sorted(pool):
            if vehicle in plan_photos.get(task, {}) and vehicle not in p.photos.get(task, set()):
                return task
    return None


def proven(plan_photos: Mapping[str, Mapping[str, str]], p: Progress, task: str) -> bool:
    """Every vehicle whose items shoot in the task has reported a photo (a task without a camera: always)."""
    return set(plan_photos.get(task, {})) <= p.photos.get(task, set())
