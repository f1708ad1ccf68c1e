"""Observations in: the link's frames as the controller's observations."""

from __future__ import annotations

import re
from collections.abc import Callable, Mapping

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from gcs.execution.evidence import PHOTO_MESSAGES
from gcs.execution.fleetlinks import FleetLinks
from gcs.execution.signals import (
    BatteryLevel,
    ComponentStatus,
    Heartbeat,
    ItemReached,
    MissionCurrent,
    Observation,
    Outcome,
    PhotoTaken,
    PositionFix,
    SensorsHealth,
    StatusText,
)
from vehicles.geo import to_local
from vehicles.link import Link, Received

NON_PAYLOAD = frozenset({"fly", "drive", "radio", "nav", "move"})
OUTCOME = re.compile(r"\s*outcome:\s*(\S+)", re.IGNORECASE)
BAD_STATES = frozenset({mavlink.MAV_STATE_CRITICAL, mavlink.MAV_STATE_EMERGENCY})


def component_services(services: Mapping[str, int]) -> dict[int, str]:
    """Component id -> payload service, by the MAVLink convention the stub and ArduPilot cameras follow:
    cameras MAV_COMP_ID_CAMERA (100), 101, … in declaration order, a gimbal MAV_COMP_ID_GIMBAL, other
    payloads MAV_COMP_ID_USER1 (25), 26, …."""
    out: dict[int, str] = {}
    cam, user = mavlink.MAV_COMP_ID_CAMERA, mavlink.MAV_COMP_ID_USER1
    for s in services:
        if s in NON_PAYLOAD:
            continue
        if s.startswith("cam"):
            out[cam], cam = s, cam + 1
        elif s == "gimbal":
            out[mavlink.MAV_COMP_ID_GIMBAL] = s
        else:
            out[user], user = s, user + 1
    return out


SAME_PICTURE_S = 0.5  # an autopilot's and its camera's reports of one picture come within this (vehicle time)


class Listener:
    """Each open link's frames as the controller's observations, for the mission's vehicles only. It owns
    the payload components' names; its ports: the fleet's links and `feed`."""

    def __init__(
        self,
        fleet: FleetLinks,
        feed: Callable[[Observation], None],
        watch: Callable[[str, str, object], None] | None = None,
    ) -> None:
        # watch: the autopilot's frames as they come (vehicle, type, message), for the surveys' progress
        self.fleet, self.feed, self.watch = fleet, feed, watch
        mission = fleet.mission
        self.origin = mission.origin
        self.payloads = {n: component_services(v.services) for n, v in mission.vehicles.items()}
        # vehicle -> (from its autopilot, its boot time in s) of the last picture reported
        self._shots: dict[str, tuple[bool, float]] = {}

    async def listen(self, url: str, link: Link) -> None:
        async for item in link.events():
            if not isinstance(item, Received):
                continue
            name = self.fleet.name_of.get((url, item.sysid))
            if name is None:
                continue
            for obs in self.observations(name, link, item):
                self.feed(obs)

    def _same_picture(self, v: str, kind: str, msg) -> bool:
        """A picture the vehicle already reported the other way: an autopilot that triggers a MAVLink camera
        says CAMERA_FEEDBACK (or CAMERA_TRIGGER) and the camera CAMERA_IMAGE_CAPTURED, for one picture.
        Told apart by the vehicle's own boot time (within SAME_PICTURE_S), never by our clock."""
        autopilot = kind != "CAMERA_IMAGE_CAPTURED"
        at = msg.time_usec / 1e6 if autopilot else msg.time_boot_ms / 1e3
        last = self._shots.get(v)
        self._shots[v] = (autopilot, at)
        return last is not None and last[0] != autopilot and abs(at - last[1]) <= SAME_PICTURE_S

    def observations(self, v: str, link: Link, r: Received) -> list[Observation]:
        msg, kind = r.msg, r.msg.get_type()
        state = link.registry.get(r.sysid)
        if state is None:
            return []
        if kind == "HEARTBEAT":
            if r.compid == state.compid:
                # the mode's role (PX4's AUTO.MISSION is AUTO): the controller speaks of what a mode does
                return [Heartbeat(vehicle=v, wall=r.time, mode=state.role, armed=state.armed)]
            service = self.payloads[v].get(r.compid)
            if service is None:
                return []
            return [ComponentStatus(vehicle=v, service=service, ok=msg.system_status not in BAD_STATES, wall=r.time)]
        if self.watch is not None and r.compid == state.compid:
            self.watch(v, kind, msg)  # the surveys' progress: lanes reached, the autopilot's photos
        if kind in PHOTO_MESSAGES:
            # ArduPilot's CAMERA_FEEDBACK and PX4's CAMERA_TRIGGER come from the autopilot, a MAVLink camera's
            # CAMERA_IMAGE_CAPTURED from its component (a failed capture says capture_result 0: no picture)
            if kind == "CAMERA_IMAGE_CAPTURED" and msg.capture_result != 1:
                return []
            if self._same_picture(v, kind, msg):
                return []
            return [PhotoTaken(vehicle=v, message=kind, service=self.payloads[v].get(r.compid))]
        if r.compid != state.compid:
            return []
        if kind == "MISSION_CURRENT":
            done = getattr(msg, "mission_state", 0) == mavlink.MISSION_STATE_COMPLETE
            return [MissionCurrent(vehicle=v, seq=msg.seq, complete=done)]
        if kind == "MISSION_ITEM_REACHED":
            return [ItemReached(vehicle=v, seq=msg.seq)]
        if kind == "STATUSTEXT":
            text = msg.text if isinstance(msg.text, str) else bytes(msg.text).decode("utf-8", "replace")
            text = text.rstrip("\x00")
            # a vehicle (or its payload's software) reports a predicted event's outcome as "outcome: NAME"
            m = OUTCOME.match(text)
            if m:
                return [StatusText(vehicle=v, text=text), Outcome(event=m.group(1))]
            return [StatusText(vehicle=v, text=text)]
        if kind == "SYS_STATUS":
            out: list[Observation] = [SensorsHealth(vehicle=v, healthy=bool(state.sensors_healthy))]
            if msg.battery_remaining >= 0:
                out.append(BatteryLevel(vehicle=v, remaining=float(msg.battery_remaining)))
            return out
        if kind == "BATTERY_STATUS" and msg.id == 0 and msg.battery_remaining >= 0:
            # PX4 streams it beside SYS_STATUS; the first battery is the one SYS_STATUS speaks of
            return [BatteryLevel(vehicle=v, remaining=float(msg.battery_remaining))]
        if kind == "GLOBAL_POSITION_INT":
            e, n = to_local(self.origin.lat, self.origin.lon, msg.lat / 1e7, msg.lon / 1e7)
            return [PositionFix(vehicle=v, east=e, north=n)]
        return []
