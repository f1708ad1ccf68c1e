"""Guided "go to" for one vehicle, by the operator (issue 22): the vehicle leaves its mission for a point
(a named point of the map, latitude/longitude, or metres east/north of the origin) or an altitude; the team
plan holds it (an operator hold: the plan stops counting on it) and a repair is proposed as for an
operator replan.

ArduPilot (Copter, Rover): mode GUIDED, then SET_POSITION_TARGET_GLOBAL_INT (frame
GLOBAL_RELATIVE_ALT_INT, position only), what its guided mode takes. PX4: MAV_CMD_DO_REPOSITION with the
change-mode flag (PX4 switches to its hold mode, AUTO.LOITER, and goes there), its altitude above mean
sea level (home's plus the relative one)."""

from __future__ import annotations

import math
from collections.abc import Callable, Coroutine
from dataclasses import dataclass
from typing import Any

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from gcs.execution.controller import Controller
from gcs.execution.fleetlinks import FleetLinks
from gcs.execution.records import GuidedGoto, Record
from gcs.execution.signals import Action
from missions.model import Mission
from vehicles.geo import to_latlon
from vehicles.link import LinkError

POSITION_ONLY = 0b0000_1111_1111_1000  # SET_POSITION_TARGET's type_mask: use x, y, z; ignore the rest
CHANGE_MODE = 1  # MAV_DO_REPOSITION_FLAGS_CHANGE_MODE
MAX_ALT = 10_000.0  # metres above home: more is a typing error


class GotoError(ValueError):
    """A go-to the GCS cannot send (a bad point, an altitude for a rover, no position known yet)."""


@dataclass(frozen=True, kw_only=True)
class GotoTarget:
    """Where to go: `lat`/`lon` None keeps the vehicle where it is (an altitude change), `alt` (metres above
    home) None keeps its altitude."""

    lat: float | None = None
    lon: float | None = None
    alt: float | None = None


def parse_point(mission: Mission, text: str) -> tuple[float, float]:
    """A map point's name, `LAT,LON` (degrees) or `EAST,NORTHm` (metres from the mission's origin)."""
    text = text.strip()
    points = mission.map.points
    if text in points:
        east, north = points[text]
        return to_latlon(mission.origin.lat, mission.origin.lon, east, north)
    metres = text.lower().endswith("m")
    parts = text.removesuffix("m").removesuffix("M").split(",")
    try:
        a, b = (float(p) for p in parts)
    except ValueError:
        known = ", ".join(sorted(points)) or "none"
        raise GotoError(f"not a point: {text!r} (a map point: {known}; LAT,LON; or EAST,NORTHm)") from None
    if not (math.isfinite(a) and math.isfinite(b)):
        raise GotoError(f"not a point: {text!r}")
    if metres:
        return to_latlon(mission.origin.lat, mission.origin.lon, a, b)
    if not (-90 <= a <= 90 and -180 <= b <= 180):
        raise GotoError(f"not a latitude,longitude: {text!r}")
    return a, b


def parse_alt(text: str) -> float:
    """An altitude in metres above home."""
    try:
        alt = float(text)
    except ValueError:
        raise GotoError(f"not an altitude: {text!r} (metres above home)") from None
    if not (math.isfinite(alt) and 0 <= alt <= MAX_ALT):
        raise GotoError(f"altitude {text!r} out of range (0 to {MAX_ALT:g} m above home)")
    return alt


class Guiding:
    """The runner's go-to. It owns nothing; its ports: the fleet's links, the `controller` (while the mission
    runs: `live`), `dispatch` (the plan's hold), `record`, the clock and `replan` (the repair proposed)."""

    def __init__(
        self,
        fleet: FleetLinks,
        *,
        controller: Callable[[], Controller | None],
        live: Callable[[], bool],
        dispatch: Callable[[list[Action]], None],
        record: Callable[[Record], None],
        now: Callable[[], float],
        replan: Callable[[str, str], Coroutine[Any, Any, bool]],
        spawn: Callable[[Coroutine[Any, Any, bool]], None],
    ) -> None:
        self.fleet, self.controller, self.live = fleet, controller, live
        self.dispatch, self.record, self.now = dispatch, record, now
        self.replan, self.spawn = replan, spawn

    async def goto(self, name: str, target: GotoTarget) -> GuidedGoto:
        """Send vehicle `name` to `target`; KeyError for an unknown vehicle, GotoError for a target it cannot
        take. A refusal of the vehicle's is in the record (ok false): the plan holds it all the same."""
        mission = self.fleet.mission
        if name not in mission.vehicles:
            raise KeyError(f"no vehicle {name!r}; the fleet is {', '.join(mission.vehicles)}")
        state = self.fleet.state(name)
        if state is None or state.position is None:
            raise GotoError(f"{name}: no position heard yet")
        rover = mission.vehicles[name].kind == "rover"
        if rover and target.alt is not None:
            raise GotoError(f"{name} is a rover: it has no altitude to change")
        pos = state.position
        lat = pos.lat if target.lat is None else target.lat
        lon = pos.lon if target.lon is None else target.lon
        alt = 0.0 if rover else (pos.relative_alt if target.alt is None else target.alt)
        px4 = state.firmware.name == "PX4"
        mode = ("HOLD" if rover else "LOITER") if px4 else "GUIDED"  # the mode's role in the GCS's words
        self._hold(name, mode)
        link, sysid = self.fleet.link(name), self.fleet.sysid[name]
        how = "MAV_CMD_DO_REPOSITION" if px4 else "GUIDED + SET_POSITION_TARGET_GLOBAL_INT"
        error = None
        try:
            if px4:
                if state.home is None:
                    raise GotoError(f"{name}: no HOME_POSITION heard (PX4 takes the altitude above sea level)")
                amsl = state.home.alt + alt
                await link.command.send(
                    sysid, mavlink.MAV_CMD_DO_REPOSITION, -1, CHANGE_MODE, 0, math.nan, lat, lon, amsl
                )
            else:
                await link.command.set_mode(sysid, "GUIDED")
                link.send(position_target(sysid, state.compid, lat, lon, alt), sysid)
        except (LinkError, GotoError) as e:
            error = str(e)
        rec = GuidedGoto(
            time=self.now(), vehicle=name, lat=lat, lon=lon, alt=alt, how=how, ok=error is None, error=error
        )
        self.record(rec)
        if self._running():
            self.spawn(self.replan(f"operator go-to {name}", name))
        return rec

    def _running(self) -> bool:
        ctrl = self.controller()
        return ctrl is not None and self.live() and not ctrl.course.ended

    def _hold(self, name: str, mode: str) -> None:
        """While the mission runs, the plan holds the vehicle (the operator's hold; `resume` gives it back)."""
        ctrl = self.controller()
        if ctrl is not None and self._running():
            self.dispatch(ctrl.operator.operator_safety([name], "goto", {name: mode}, self.now()))


def position_target(sysid: int, compid: int, lat: float, lon: float, alt: float) -> mavlink.MAVLink_message:
    """SET_POSITION_TARGET_GLOBAL_INT to a point, `alt` metres above home."""
    return mavlink.MAVLink_set_position_target_global_int_message(
        0,
        sysid,
        compid,
        mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
        POSITION_ONLY,
        round(lat * 1e7),
        round(lon * 1e7),
        alt,
        0,
        0,
        0,
        0,
        0,
        0,
        0,
        0,
    )
