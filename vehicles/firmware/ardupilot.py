"""ArduPilot (Copter, Rover) as measured with ArduPilot 4.7 SITL, and as `AP_Mission.cpp` stores items.

- A NaN in param1..4 is refused (`MAV_MISSION_INVALID_PARAMn`) except param4 (yaw) of a waypoint,
  take-off or landing, where the spec gives NaN a meaning ("keep the current heading"); so "not set"
  goes as 0 elsewhere, as QGroundControl sends it.
- Item 0 is the vehicle's home. An item is kept in a packed struct: a waypoint's delay, a loiter's
  time and radius are whole seconds and metres (uint16), a relay or servo number one byte, the
  altitude whole centimetres; a DO command keeps no position (frame, x, y, z read back as 0, but
  for the camera's shoot and command id in x and y); a loiter reads back its direction in param3
  (+1 clockwise) and a landing its yaw direction in param4. x/y are kept as the int32 the wire
  carried (raw in MAV_FRAME_MISSION) and read back as lat/lon·1e7 in frame 0.
- A fence item (AC_PolyFence_loader) reads back in frame 0 with no altitude, keeping in param1 only
  a vertex's polygon size or a circle's radius; a rally point (AP_Rally) keeps its altitude frame
  (without _INT) and whole metres (int16, truncated). Both read back with autocontinue 0.
- Refused: a DO_JUMP to item 0 or past the end (MAV_MISSION_ERROR), an altitude of 83 km or more
  (INVALID_PARAM7), a command it does not know (UNSUPPORTED), more items than it has room for
  (NO_SPACE, with "Only N items are supported" sent just after the ACK). Items are stored as they
  arrive, so after a refused item the vehicle holds the new items before it written over its old
  mission, whose later items stay (up to the new count): a mix of both.
- Arming needs a position estimate (Copter refuses with "PreArm: Need Position Estimate"; Rover
  arms without one, but then refuses AUTO with "Flight mode change failed"), so a rover is put in
  AUTO before it is armed, while mode changes are not checked. A copter arms in GUIDED (arming in
  AUTO needs AUTO_OPTIONS), goes AUTO, and MAV_CMD_MISSION_START takes off without throttle.
"""

from __future__ import annotations

import math
import struct
from collections.abc import Mapping
from dataclasses import dataclass, field, replace

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from vehicles.firmware.base import (
    ARM,
    BOOTING,
    MISSION_START,
    STREAMS,
    StartStep,
    custom_mode_params,
    mode,
)
from vehicles.items import MissionItem

C = mavlink

# custom_mode numbers (ArduCopter mode.h, Rover mode.h)
MODES: Mapping[str, Mapping[int, str]] = {
    "copter": {
        0: "STABILIZE",
        1: "ACRO",
        2: "ALT_HOLD",
        3: "AUTO",
        4: "GUIDED",
        5: "LOITER",
        6: "RTL",
        7: "CIRCLE",
        9: "LAND",
        11: "DRIFT",
        13: "SPORT",
        14: "FLIP",
        15: "AUTOTUNE",
        16: "POSHOLD",
        17: "BRAKE",
        18: "THROW",
        19: "AVOID_ADSB",
        20: "GUIDED_NOGPS",
        21: "SMART_RTL",
        22: "FLOWHOLD",
        23: "FOLLOW",
        24: "ZIGZAG",
        25: "SYSTEMID",
        26: "AUTOROTATE",
        27: "AUTO_RTL",
    },
    "rover": {
        0: "MANUAL",
        1: "ACRO",
        3: "STEERING",
        4: "HOLD",
        5: "LOITER",
        6: "FOLLOW",
        7: "SIMPLE",
        8: "DOCK",
        9: "CIRCLE",
        10: "AUTO",
        11: "RTL",
        12: "SMART_RTL",
        15: "GUIDED",
        16: "INITIALISING",
    },
}

# param4 (yaw) may be NaN for these (AP_Mission::sanity_check_params); every other NaN is refused
_YAW_NAN_OK = frozenset(
    {
        C.MAV_CMD_NAV_WAYPOINT,
        C.MAV_CMD_NAV_LAND,
        C.MAV_CMD_NAV_TAKEOFF,
        C.MAV_CMD_NAV_VTOL_TAKEOFF,
        C.MAV_CMD_NAV_VTOL_LAND,
    }
)

# commands whose position is kept (AP_Mission::stored_in_location)
_LOCATED = frozenset(
    {
        C.MAV_CMD_NAV_WAYPOINT,
        C.MAV_CMD_NAV_LOITER_UNLIM,
        C.MAV_CMD_NAV_LOITER_TURNS,
        C.MAV_CMD_NAV_LOITER_TIME,
        C.MAV_CMD_NAV_LAND,
        C.MAV_CMD_NAV_TAKEOFF,
        C.MAV_CMD_NAV_CONTINUE_AND_CHANGE_ALT,
        C.MAV_CMD_NAV_LOITER_TO_ALT,
        C.MAV_CMD_NAV_SPLINE_WAYPOINT,
        C.MAV_CMD_NAV_GUIDED_ENABLE,
        C.MAV_CMD_DO_SET_HOME,
        C.MAV_CMD_DO_LAND_START,
        C.MAV_CMD_DO_GO_AROUND,
        C.MAV_CMD_DO_SET_ROI,
        C.MAV_CMD_NAV_VTOL_TAKEOFF,
        C.MAV_CMD_NAV_VTOL_LAND,
        C.MAV_CMD_NAV_PAYLOAD_PLACE,
    }
)
_RELATIVE = frozenset({C.MAV_FRAME_GLOBAL_RELATIVE_ALT, C.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT})
_TERRAIN = frozenset({C.MAV_FRAME_GLOBAL_TERRAIN_ALT, C.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT})


def _f32(v: float) -> float:
    return struct.unpack("<f", struct.pack("<f", v))[0]


def _cast(v: float | None, bits: int, signed: bool = False) -> float:
    """A float stored in a C integer field, as x86 converts it (truncation, then wrap-around)."""
    if v is None or not math.isfinite(v):
        return 0.0
    n = int(v) & ((1 << bits) - 1)
    if signed and n >= 1 << (bits - 1):
        n -= 1 << bits
    return float(n)


def _float(v: float | None) -> float:
    return 0.0 if v is None else _f32(v)


U8 = lambda v: _cast(v, 8)  # noqa: E731
I8 = lambda v: _cast(v, 8, signed=True)  # noqa: E731
U16 = lambda v: _cast(v, 16)  # noqa: E731
I16 = lambda v: _cast(v, 16, signed=True)  # noqa: E731


def _ccw(v: float | None) -> bool:
    return v is not None and v < 0


def _loiter_unlim(p):
    radius = U16(abs(p[2]) if p[2] is not None else None)
    return (0.0, 0.0, -radius if _ccw(p[2]) else radius, 0.0)


def _loiter_time(p):
    return (U16(p[0]), 0.0, -1.0 if _ccw(p[2]) else 1.0, 1.0 if (p[3] or 0.0) > 0 else 0.0)


def _land(p):
    return (U16(p[0]), 0.0, 0.0, -1.0 if _ccw(p[3]) else 1.0)


# command -> what param1..4 read back as, from what was sent (AP_Mission.cpp, both directions)
_PARAMS = {
    C.MAV_CMD_NAV_WAYPOINT: lambda p: (U16(p[0]), 0.0, 0.0, 0.0),
    C.MAV_CMD_NAV_SPLINE_WAYPOINT: lambda p: (U16(p[0]), 0.0, 0.0, 0.0),
    C.MAV_CMD_NAV_LOITER_UNLIM: _loiter_unlim,
    C.MAV_CMD_NAV_LOITER_TIME: _loiter_time,
    C.MAV_CMD_NAV_RETURN_TO_LAUNCH: lambda p: (0.0, 0.0, 0.0, 0.0),
    C.MAV_CMD_NAV_LAND: _land,
    C.MAV_CMD_NAV_TAKEOFF: lambda p: (U16(p[0]), 0.0, 0.0, 0.0),
    C.MAV_CMD_NAV_DELAY: lambda p: (_float(p[0]), I8(p[1]), I8(p[2]), I8(p[3])),
    C.MAV_CMD_CONDITION_DELAY: lambda p: (_float(p[0]), 0.0, 0.0, 0.0),
    C.MAV_CMD_DO_JUMP: lambda p: (U16(p[0]), I16(p[1]), 0.0, 0.0),
    C.MAV_CMD_DO_CHANGE_SPEED: lambda p: (U8(p[0]), _float(p[1]), _float(p[2]), 0.0),
    C.MAV_CMD_DO_SET_RELAY: lambda p: (U8(p[0]), U8(p[1]), 0.0, 0.0),
    C.MAV_CMD_DO_SET_SERVO: lambda p: (U8(p[0]), U16(p[1]), 0.0, 0.0),
    C.MAV_CMD_DO_DIGICAM_CONTROL: lambda p: (U8(p[0]), U8(p[1]), I8(p[2]), U8(p[3])),
    C.MAV_CMD_IMAGE_START_CAPTURE: lambda p: (U8(p[0]), _float(p[1]), U16(p[2]), U16(p[3])),
    # cam_trigg_dist keeps the distance (float) and "trigger once now" (uint8); no shutter time
    C.MAV_CMD_DO_SET_CAM_TRIGG_DIST: lambda p: (_float(p[0]), 0.0, U8(p[2]), 0.0),
}
_START = {
    "copter": (mode("GUIDED"), ARM, mode("AUTO"), MISSION_START),
    "rover": (mode("AUTO"), ARM),
}
# commands that keep values in x and y although they have no position
_XY = {C.MAV_CMD_DO_DIGICAM_CONTROL: (U8, U8)}


# what AC_PolyFence_loader keeps in param1: a polygon vertex its polygon's size, a circle its radius
_FENCE_P1 = {
    C.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION: U8,
    C.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_EXCLUSION: U8,
    C.MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION: _float,
    C.MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION: _float,
}
# AP_Rally keeps the altitude frame, not whether the position came as integers
_RALLY_FRAME = {
    C.MAV_FRAME_GLOBAL_INT: C.MAV_FRAME_GLOBAL,
    C.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT: C.MAV_FRAME_GLOBAL_RELATIVE_ALT,
    C.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT: C.MAV_FRAME_GLOBAL_TERRAIN_ALT,
}


def _fence_stored(item: MissionItem) -> MissionItem:
    """A fence item as read back: its position (frame 0, no altitude) and param1, autocontinue 0."""
    keep = _FENCE_P1.get(item.command)
    return replace(
        item,
        frame=C.MAV_FRAME_GLOBAL,
        param1=keep(item.param1) if keep else 0.0,
        param2=0.0,
        param3=0.0,
        param4=0.0,
        z=0.0,
        current=0,
        autocontinue=0,
    )


def _rally_stored(item: MissionItem) -> MissionItem:
    """A rally point as read back: its position, its altitude frame, whole metres (int16), autocontinue 0."""
    return replace(
        item,
        frame=_RALLY_FRAME.get(item.frame, item.frame),
        param1=0.0,
        param2=0.0,
        param3=0.0,
        param4=0.0,
        z=I16(item.z),
        current=0,
        autocontinue=0,
    )


@dataclass(frozen=True, kw_only=True)
class ArduPilot:
    """ArduPilot Copter and Rover 4.x."""

    name: str = "ArduPilot"
    home_at_item0: bool = True
    seq_offset: int = 0
    partial_writes: bool = True
    set_current_command: bool = True
    booting_states: frozenset[int] = BOOTING
    reason_wait: float = 0.0  # its reason comes just after the ACK: the item time-out is enough
    mission_reasons: tuple[str, ...] = ()
    modes: Mapping[str, Mapping[int, str]] = field(default_factory=lambda: MODES)
    streams: Mapping[int, float] = field(default_factory=lambda: STREAMS)

    def on_wire(self, item: MissionItem) -> MissionItem:
        params = [item.param1, item.param2, item.param3, item.param4]
        for i, p in enumerate(params):
            if p is None or (isinstance(p, float) and math.isnan(p)):
                keep_nan = i == 3 and item.command in _YAW_NAN_OK
                params[i] = None if keep_nan else 0.0
        return replace(item, param1=params[0], param2=params[1], param3=params[2], param4=params[3])

    def stored(self, item: MissionItem) -> MissionItem:
        if item.mission_type == C.MAV_MISSION_TYPE_FENCE:
            return _fence_stored(item)
        if item.mission_type == C.MAV_MISSION_TYPE_RALLY:
            return _rally_stored(item)
        sent = (item.param1, item.param2, item.param3, item.param4)
        rule = _PARAMS.get(item.command)
        p = rule(sent) if rule is not None else tuple(0.0 if v is None else v for v in sent)
        out = replace(item, param1=p[0], param2=p[1], param3=p[2], param4=p[3], current=0, autocontinue=1)
        # x/y are kept as the int32 the wire carried (raw in MAV_FRAME_MISSION), read back in frame 0
        x, y = item.wire_xy()
        if item.command in _LOCATED:
            frame = (
                C.MAV_FRAME_GLOBAL_TERRAIN_ALT
                if item.frame in _TERRAIN
                else C.MAV_FRAME_GLOBAL_RELATIVE_ALT
                if item.frame in _RELATIVE
                else C.MAV_FRAME_GLOBAL
            )
            centimetres = int(_f32(_f32(item.z) * 100.0))
            return replace(out, frame=frame, x=x / 1e7, y=y / 1e7, z=_f32(centimetres * _f32(0.01)))
        # no position: frame 0 (MAV_FRAME_GLOBAL) and zeros, but for the values some keep in x and y
        keep = _XY.get(item.command)
        kx, ky = (keep[0](x), keep[1](y)) if keep else (0.0, 0.0)
        return replace(out, frame=C.MAV_FRAME_GLOBAL, x=kx / 1e7, y=ky / 1e7, z=0.0)

    def mode_name(self, kind: str, custom_mode: int) -> str:
        return self.modes.get(kind, {}).get(custom_mode, f"MODE({custom_mode})")

    def mode_number(self, kind: str, name: str) -> int | None:
        wanted = name.strip().upper()
        return next((n for n, label in self.modes.get(kind, {}).items() if label == wanted), None)

    def mode_role(self, kind: str, name: str) -> str:
        return name

    def set_mode_params(self, custom_mode: int) -> tuple[float, float, float]:
        return custom_mode_params(custom_mode)

    def refusal(self, item: MissionItem) -> str | None:
        return None

    def start_steps(self, kind: str) -> tuple[StartStep, ...]:
        return _START[kind]


ARDUPILOT = ArduPilot()
