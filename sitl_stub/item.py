"""One mission, fence or rally item as MISSION_ITEM_INT carries it, and ArduPilot's float32 arithmetic."""

from __future__ import annotations

import math
import struct
from dataclasses import dataclass, replace

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from sitl_stub.wire import finite

MISSION = mavlink.MAV_MISSION_TYPE_MISSION
# commands whose x/y are not a position: ArduPilot passes them through legacy MISSION_ITEM unscaled
XY_NOT_POSITION = frozenset({mavlink.MAV_CMD_DO_DIGICAM_CONTROL, mavlink.MAV_CMD_DO_DIGICAM_CONFIGURE})


def f32(v: float) -> float:
    """v rounded to a C float, as every float field and float operation on ArduPilot is."""
    try:
        return struct.unpack("<f", struct.pack("<f", v))[0]
    except OverflowError:
        return math.copysign(math.inf, v)


def c_int(v: float, bits: int, signed: bool = False) -> int:
    """A float stored in a C integer field as x86 converts it: truncation to int32, then wrap-around.

    Out of int32 range (and NaN) x86 gives 0x80000000; ArduPilot SITL itself aborts there with a
    floating-point exception.
    """
    n = int(v) if math.isfinite(v) and -(2.0**31) <= v < 2.0**31 else -(2**31)
    n &= (1 << bits) - 1
    if signed and n >= 1 << (bits - 1):
        n -= 1 << bits
    return n


@dataclass(frozen=True, kw_only=True)
class Item:
    """One item exactly as MISSION_ITEM_INT carries it (x, y in degE7)."""

    seq: int
    frame: int
    command: int
    current: int = 0
    autocontinue: int = 1
    param1: float = 0.0
    param2: float = 0.0
    param3: float = 0.0
    param4: float = 0.0
    x: int = 0
    y: int = 0
    z: float = 0.0
    mission_type: int = MISSION

    @classmethod
    def from_message(cls, msg: mavlink.MAVLink_message) -> Item:
        """From MISSION_ITEM_INT, or from legacy MISSION_ITEM as ArduPilot converts it (see `from_legacy`)."""
        if msg.get_type() == "MISSION_ITEM":
            got = from_legacy(msg)
            if isinstance(got, int):
                raise ValueError(f"MISSION_ITEM refused with MAV_MISSION_RESULT {got}")
            return got
        return _item(msg, msg.x, msg.y)

    def to_message(self, target_system: int, target_component: int, *, legacy: bool = False) -> mavlink.MAVLink_message:
        """MISSION_ITEM_INT (or MISSION_ITEM when answering a legacy MISSION_REQUEST)."""
        message: type[mavlink.MAVLink_message] = mavlink.MAVLink_mission_item_int_message
        x: float = self.x
        y: float = self.y
        if legacy:
            message = mavlink.MAVLink_mission_item_message
            if self.command in XY_NOT_POSITION:
                x, y = float(self.x), float(self.y)
            else:  # int32 degE7 times 1.0e-7f, in float arithmetic
                x, y = f32(f32(self.x) * f32(1e-7)), f32(f32(self.y) * f32(1e-7))
        return message(
            target_system,
            target_component,
            self.seq,
            self.frame,
            self.command,
            self.current,
            self.autocontinue,
            self.param1,
            self.param2,
            self.param3,
            self.param4,
            x,
            y,
            self.z,
            self.mission_type,
        )


def from_legacy(msg: mavlink.MAVLink_message) -> Item | int:
    """A legacy MISSION_ITEM (float degrees) as ArduPilot converts it, or the result refusing it.

    `convert_MISSION_ITEM_to_MISSION_ITEM_INT`: |x| <= 90 and |y| <= 180 (else INVALID_PARAM5_X /
    6_Y, NaN included), then degrees times 1.0e7f in float arithmetic, truncated to int32 (so
    about 3 mm are lost); the camera commands' x/y are passed through as numbers.
    """
    x, y = msg.x, msg.y
    if msg.command in XY_NOT_POSITION:
        xi, yi = c_int(x, 32, signed=True), c_int(y, 32, signed=True)
    else:
        if not abs(x) <= 90.0:
            return mavlink.MAV_MISSION_INVALID_PARAM5_X
        if not abs(y) <= 180.0:
            return mavlink.MAV_MISSION_INVALID_PARAM6_Y
        xi = c_int(f32(f32(x) * f32(1e7)), 32, signed=True)
        yi = c_int(f32(f32(y) * f32(1e7)), 32, signed=True)
    return _item(msg, xi, yi)


def _item(msg: mavlink.MAVLink_message, x: int, y: int) -> Item:
    """The item a MISSION_ITEM(_INT) carries, its x and y (degE7 or plain numbers) as given."""
    return Item(
        seq=msg.seq,
        frame=msg.frame,
        command=msg.command,
        current=msg.current,
        autocontinue=msg.autocontinue,
        param1=msg.param1,
        param2=msg.param2,
        param3=msg.param3,
        param4=msg.param4,
        x=x,
        y=y,
        z=msg.z,
        mission_type=msg.mission_type,
    )


def is_nav(command: int) -> bool:
    """AP_Mission::is_nav_cmd: ids up to MAV_CMD_NAV_LAST, and the few nav commands past it."""
    return command <= mavlink.MAV_CMD_NAV_LAST or command in (
        mavlink.MAV_CMD_NAV_SET_YAW_SPEED,
        mavlink.MAV_CMD_NAV_SCRIPT_TIME,
        mavlink.MAV_CMD_NAV_ATTITUDE_TIME,
    )


def executable(it: Item) -> Item:
    """The item with non-finite numbers read as 0 (a Float16 argument may read back inf)."""
    if all(math.isfinite(v) for v in (it.param1, it.param2, it.param3, it.param4, it.z)):
        return it
    return replace(
        it,
        param1=finite(it.param1),
        param2=finite(it.param2),
        param3=finite(it.param3),
        param4=finite(it.param4),
        z=finite(it.z),
    )
