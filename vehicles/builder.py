"""MAVLink mission items for one vehicle from its steps, by kind: what its autopilot will really execute."""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from elaia.errors import ElaiaError
from vehicles.geo import to_latlon
from vehicles.items import MissionItem
from vehicles.kinds import ArduKind, ServiceAction
from vehicles.steps import Goto, Hold, Step, Sweep, Waypoint, Work

REL = mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT
MISSION = mavlink.MAV_FRAME_MISSION


class ItemError(ElaiaError):
    """An item the vehicle's kind would not execute, or a service with no known action."""

    title = "mission items"


@dataclass(frozen=True, kw_only=True)
class Frame:
    """Where the local frame is and the vehicle's home in it."""

    origin_lat: float
    origin_lon: float
    home: Waypoint
    altitude: float  # cruise altitude above home, metres (0 for rovers)


def build_items(
    kind: ArduKind,
    steps: Iterable[Step],
    frame: Frame,
    *,
    services: Mapping[str, ServiceAction] | None = None,
    end: str = "land",
) -> tuple[MissionItem, ...]:
    """Seq 0 home, a copter's takeoff, the steps, then the end: a copter lands (`end`: land | rtl | stay)."""
    table = {**kind.services, **(services or {})}
    out: list[MissionItem] = []
    here = frame.home

    def add(
        command: int,
        *,
        ref: str | None,
        at: Waypoint | None = None,
        params=(None, None, None, None),
        alt: float | None = None,
        frame_id: int = REL,
    ) -> None:
        p = tuple(params) + (None,) * (7 - len(params))
        if at is not None:
            x, y = to_latlon(frame.origin_lat, frame.origin_lon, at.east, at.north)
            z = frame.altitude if alt is None else alt
        else:  # a command without a position carries param5..7 in x, y, z (MAV_FRAME_MISSION: raw values)
            x, y, z = (0.0 if v is None else float(v) for v in p[4:7])
        out.append(
            MissionItem(
                seq=len(out),
                command=command,
                frame=frame_id if at is not None else MISSION,
                param1=p[0],
                param2=p[1],
                param3=p[2],
                param4=p[3],
                x=x,
                y=y,
                z=z,
                ref=ref,
            )
        )

    # ArduPilot replaces seq 0 with home; we send our planned home so a download compares cleanly
    add(mavlink.MAV_CMD_NAV_WAYPOINT, ref="home", at=here, alt=0.0, frame_id=mavlink.MAV_FRAME_GLOBAL)
    if kind.flies:
        add(mavlink.MAV_CMD_NAV_TAKEOFF, ref="takeoff", at=here, params=(0.0, None, None, None))
    for step in steps:
        if isinstance(step, Goto):
            for wp in step.way:
                add(mavlink.MAV_CMD_NAV_WAYPOINT, ref=step.ref, at=wp, params=(0.0, 0.0, 0.0, None))
                here = wp
        elif isinstance(step, Sweep):
            for wp, trigger in step.way:
                add(mavlink.MAV_CMD_NAV_WAYPOINT, ref=step.ref, at=wp, params=(0.0, 0.0, 0.0, None))
                here = wp
                if trigger is not None:
                    # param3 = 1: a photo at once, where the lane starts (ArduPilot and PX4 both take it)
                    on = (float(round(trigger, 3)), 0.0, 1.0 if trigger > 0 else 0.0, None)
                    add(mavlink.MAV_CMD_DO_SET_CAM_TRIGG_DIST, ref=step.ref, params=on)
        elif isinstance(step, Hold):
            add(mavlink.MAV_CMD_NAV_LOITER_UNLIM, ref=step.ref, at=here, params=(None, None, 0.0, None))
        elif isinstance(step, Work):
            actions = [(s, table[s]) for s in sorted(step.services) if s in table]
            for _, a in actions:
                add(a.command, ref=step.ref, params=a.params)
            add(
                mavlink.MAV_CMD_NAV_LOITER_TIME,
                ref=step.ref,
                at=here,
                params=(float(round(step.duration, 3)), 0.0, 0.0, None),
            )
            for _, a in actions:
                if a.end_params is not None:
                    add(a.command, ref=step.ref, params=a.end_params)
    if kind.flies and end == "land":
        add(mavlink.MAV_CMD_NAV_LAND, ref="land", at=here, params=(0.0, 0.0, 0.0, None), alt=0.0)
    elif end == "rtl":
        add(mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH, ref="rtl")
    else:
        # a last item where the vehicle already is, so that releasing the final hold has somewhere to go
        add(mavlink.MAV_CMD_NAV_WAYPOINT, ref="end", at=here, params=(0.0, 0.0, 0.0, None))
    check_items(kind, out)
    return tuple(out)


def check_items(kind: ArduKind, items: Iterable[MissionItem]) -> None:
    """Refuse items the kind does not execute (no NAV_TAKEOFF for a rover); seq 0 is home."""
    bad = [f"item {it.seq}: {it.command_name}" for it in items if it.seq > 0 and not kind.can_execute(it.command)]
    if bad:
        raise ItemError(f"a {kind.name} does not execute: {', '.join(bad)}")


def service_action(command: str, params: list[float | None], end_params: list[float | None] | None) -> ServiceAction:
    """A service action from a mission file's `commands:` entry (command by MAV_CMD name)."""
    name = command if command.startswith("MAV_CMD_") else f"MAV_CMD_{command}"
    number = getattr(mavlink, name, None)
    if not isinstance(number, int):
        raise ItemError(f"unknown MAVLink command {command!r}")
    pad = lambda p: tuple((list(p) + [None] * 7)[:7])  # noqa: E731
    return ServiceAction(
        command=number,
        params=pad(params),
        end_params=pad(end_params) if end_params is not None else None,
    )
