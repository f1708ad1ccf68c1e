"""The MAVLink mission item value: what one vehicle is told to do at one step."""

from __future__ import annotations

import math
import struct
from dataclasses import dataclass, replace

from pymavlink.dialects.v20 import ardupilotmega as mavlink

# Frames whose x/y are latitude/longitude (MISSION_ITEM_INT carries them as degrees * 1e7).
GLOBAL_FRAMES = frozenset(
    {
        mavlink.MAV_FRAME_GLOBAL,
        mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT,
        mavlink.MAV_FRAME_GLOBAL_INT,
        mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
        mavlink.MAV_FRAME_GLOBAL_TERRAIN_ALT,
        mavlink.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT,
    }
)
# Local frames carry metres * 1e4 in MISSION_ITEM_INT; MAV_FRAME_MISSION carries raw ints.
LOCAL_FRAMES = frozenset(
    {
        mavlink.MAV_FRAME_LOCAL_NED,
        mavlink.MAV_FRAME_LOCAL_ENU,
        mavlink.MAV_FRAME_LOCAL_OFFSET_NED,
        mavlink.MAV_FRAME_BODY_NED,
        mavlink.MAV_FRAME_BODY_OFFSET_NED,
        mavlink.MAV_FRAME_BODY_FRD,
        mavlink.MAV_FRAME_LOCAL_FRD,
        mavlink.MAV_FRAME_LOCAL_FLU,
    }
)

_INT32 = (-(2**31), 2**31 - 1)


def _xy_scale(frame: int) -> float:
    if frame in GLOBAL_FRAMES:
        return 1e7
    if frame in LOCAL_FRAMES:
        return 1e4
    return 1.0


def _f32(value: float | None) -> float:
    """The value as the float32 the wire carries (NaN for "not set")."""
    if value is None:
        return math.nan
    return struct.unpack("<f", struct.pack("<f", value))[0]


def _param(value: float) -> float | None:
    return None if math.isnan(value) else float(value)


@dataclass(frozen=True, kw_only=True)
class MissionItem:
    """One mission item; params are `None` where MAVLink would carry NaN ("not set")."""

    seq: int
    command: int
    frame: int = mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT
    current: int = 0
    autocontinue: int = 1
    param1: float | None = None
    param2: float | None = None
    param3: float | None = None
    param4: float | None = None
    x: float = 0.0  # latitude in degrees for global frames
    y: float = 0.0  # longitude in degrees for global frames
    z: float = 0.0  # altitude in metres
    mission_type: int = mavlink.MAV_MISSION_TYPE_MISSION
    ref: str | None = None  # the plan place or transition this item serves (never on the wire)

    @property
    def command_name(self) -> str:
        entry = mavlink.enums["MAV_CMD"].get(self.command)
        return entry.name if entry else str(self.command)

    @property
    def xy_scale(self) -> float:
        """What x and y are multiplied by in MISSION_ITEM_INT (1e7 for lat/lon)."""
        return _xy_scale(self.frame)

    def wire_xy(self) -> tuple[int, int]:
        """x and y as the int32 MISSION_ITEM_INT carries; out-of-range values raise ValueError."""
        scale = _xy_scale(self.frame)
        out = []
        for v in (self.x, self.y):
            if not math.isfinite(v):
                raise ValueError(f"item {self.seq}: x/y must be finite, got {v}")
            i = round(v * scale)
            if not _INT32[0] <= i <= _INT32[1]:
                raise ValueError(f"item {self.seq}: {v} does not fit MISSION_ITEM_INT")
            out.append(i)
        return out[0], out[1]

    def to_wire(self, target_system: int, target_component: int) -> mavlink.MAVLink_mission_item_int_message:
        """The MISSION_ITEM_INT message carrying this item to a vehicle."""
        x, y = self.wire_xy()
        return mavlink.MAVLink_mission_item_int_message(
            target_system=target_system,
            target_component=target_component,
            seq=self.seq,
            frame=self.frame,
            command=self.command,
            current=self.current,
            autocontinue=self.autocontinue,
            param1=_f32(self.param1),
            param2=_f32(self.param2),
            param3=_f32(self.param3),
            param4=_f32(self.param4),
            x=x,
            y=y,
            z=self.z,
            mission_type=self.mission_type,
        )

    @classmethod
    def from_wire(cls, msg) -> MissionItem:
        """An item from a decoded MISSION_ITEM_INT (or legacy float MISSION_ITEM) message."""
        scale = _xy_scale(msg.frame)
        is_int = msg.get_type() == "MISSION_ITEM_INT"
        return cls(
            seq=msg.seq,
            frame=msg.frame,
            command=msg.command,
            current=msg.current,
            autocontinue=msg.autocontinue,
            param1=_param(msg.param1),
            param2=_param(msg.param2),
            param3=_param(msg.param3),
            param4=_param(msg.param4),
            x=msg.x / scale if is_int else float(msg.x),
            y=msg.y / scale if is_int else float(msg.y),
            z=float(msg.z),
            mission_type=getattr(msg, "mission_type", 0),
        )

    def with_seq(self, seq: int) -> MissionItem:
        return replace(self, seq=seq)


def _wire_key(item: MissionItem) -> tuple:
    params = tuple("nan" if p is None else _f32(p) for p in (item.param1, item.param2, item.param3, item.param4))
    return (
        item.seq,
        item.frame,
        item.command,
        item.autocontinue,
        params,
        item.wire_xy(),
        _f32(item.z),
        item.mission_type,
    )


def equal_on_wire(a: MissionItem, b: MissionItem) -> bool:
    """True when a and b would be the same MISSION_ITEM_INT (ignoring `current` and `ref`)."""
    return _wire_key(a) == _wire_key(b)


def wire_differences(a: MissionItem, b: MissionItem) -> list[str]:
    """Names of the fields where a and b differ on the wire, for a readable verify failure."""
    names = ("seq", "frame", "command", "autocontinue", "params", "x/y", "z", "mission_type")
    return [n for n, u, v in zip(names, _wire_key(a), _wire_key(b), strict=True) if u != v]
