"""What ArduPilot 4.7 keeps of a mission, fence or rally item, so a download returns what it returns.

ArduPilot does not store MISSION_ITEM_INT as sent: `AP_Mission::mavlink_int_to_mission_cmd` packs
each item into a 15-byte `Mission_Command` (a uint16 `p1`, a location with int32 lat/lng and an
altitude in whole centimetres, or a command-specific struct of small integers and floats), and
`mission_cmd_to_mavlink_int` rebuilds the item from it on a download. `AC_PolyFence_loader` and
`AP_Rally` keep even less. Every rule here was measured on ArduPilot 4.7 SITL (Copter and Rover
read items back identically; see docs/sitl-stub.md), one command at a time, with values chosen to
show each field's C type (fractions, negatives, values past 255 and 65535).

`store_mission(item)` returns the stored item (as a download returns it) or the MAV_MISSION_RESULT
that refuses it; `store_fence` and `store_rally` the same for the other lists.

Somewhat over 400 lines on purpose: the per-command table reads best whole, beside the checks it serves.
"""

from __future__ import annotations

import math
import struct
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from sitl_stub.item import Item, c_int, f32

C = mavlink
FLT_EPSILON = 1.1920928955078125e-07
LOCATION_ALT_MAX_M = 83000.0
# AP_Mission's "index none": no nav command loaded
INDEX_NONE = 65535


def _u8(v: float) -> float:
    return float(c_int(v, 8))


def _i8(v: float) -> float:
    return float(c_int(v, 8, signed=True))


def _u16(v: float) -> float:
    return float(c_int(v, 16))


def _i16(v: float) -> float:
    return float(c_int(v, 16, signed=True))


def _f(v: float) -> float:
    return f32(v)


def _0(v: float) -> float:
    return 0.0


def _f16(v: float) -> float:
    """A Float16_t field (NAV_SCRIPT_TIME's arguments): 70000 reads back as inf."""
    try:
        return struct.unpack("<e", struct.pack("<e", v))[0]
    except OverflowError:
        return math.copysign(math.inf, v)


def _cm(v: float) -> float:
    """A value kept as uint16 hundredths (payload place, engine height delay), read back ×0.01f."""
    return f32(c_int(f32(f32(v) * 100.0), 16) * f32(0.01))


def _positive(v: float) -> float:
    return 1.0 if v > 0 else 0.0


Params = tuple[float, float, float, float]
ParamRule = Callable[[Params], Params]


def _each(*conv: Callable[[float], float]) -> ParamRule:
    """param1..4 each through one converter (missing ones read back 0)."""
    conv = (*conv, *(_0,) * (4 - len(conv)))
    return lambda p: tuple(c(v) for c, v in zip(conv, p, strict=True))  # type: ignore[return-value]


def _signed_radius(v: float) -> float:
    """|v| as uint16 with the loiter direction flag (ccw when v < 0) giving its sign back."""
    r = _u16(abs(v))
    return -r if v < 0 else r


def _loiter_unlim(p: Params) -> Params:
    return (0.0, 0.0, _signed_radius(p[2]), 0.0)


def _loiter_turns(p: Params) -> Params:
    # Turns in the low byte of p1 (a fraction of 256 below one turn), the radius in the high
    # byte, tenths of it above 255 m (type_specific_bits).
    turns, radius = p[0], abs(p[2])
    fraction = 0 < turns < 1
    low = c_int(f32(turns * 256.0), 16) if fraction else c_int(min(255.0, turns), 16)
    if radius <= 255:
        high, scale = c_int(radius, 8), 1
    else:
        high, scale = c_int(min(255.0, radius * 0.1), 8), 10
    p1 = (low | (high << 8)) & 0xFFFF
    out_turns = (p1 & 0xFF) / 256.0 if fraction else float(p1 & 0xFF)
    out_radius = float((p1 >> 8) * scale)
    return (out_turns, 0.0, -out_radius if p[2] < 0 else out_radius, _positive(p[3]))


def _loiter_time(p: Params) -> Params:
    return (_u16(p[0]), 0.0, -1.0 if p[2] < 0 else 1.0, _positive(p[3]))


def _land(p: Params) -> Params:
    # param4 is the yaw direction (plane deepstall); NaN keeps the default, clockwise
    ccw = not math.isnan(p[3]) and p[3] <= -FLT_EPSILON
    return (_u16(p[0]), 0.0, 0.0, -1.0 if ccw else 1.0)


def _loiter_to_alt(p: Params) -> Params:
    return (0.0, _signed_radius(p[1]), 0.0, _positive(p[3]))


def _engine_control(p: Params) -> Params:
    return (_positive(p[0]), _positive(p[1]), _cm(p[2]), float(c_int(p[3], 32) & 1))


def _attitude_time(p: Params) -> Params:
    # NAV_ATTITUDE_TIME (scripted flight): measured on a handful of values only; angles out of
    # range read back 0. An approximation, outside the comparison with SITL.
    def angle(v: float, limit: float) -> float:
        return float(int(v)) if -limit <= v <= limit else 0.0

    return (float(min(65535, max(0, int(p[0])))), angle(p[1], 180.0), angle(p[2], 90.0), angle(p[3], 360.0))


XYZ = tuple[int, int, float]
XYZRule = Callable[[int, int, float], XYZ]


@dataclass(frozen=True)
class Command:
    """How one command is kept: its name in "Mission: N <name>", position, params, x/y/z."""

    name: str | None
    located: bool
    params: ParamRule
    xyz: XYZRule | None = None  # for unlocated commands that keep something in x, y, z


def _c(name, located, params, xyz=None) -> Command:
    return Command(name, located, params, xyz)


U8, I8, U16, I16, F, Z = _u8, _i8, _u16, _i16, _f, _0

# AP_Mission::Mission_Command::type() names, where known (4.7 adds some this table lacks)
COMMANDS: dict[int, Command] = {
    C.MAV_CMD_NAV_WAYPOINT: _c("WP", True, _each(U16)),
    C.MAV_CMD_NAV_LOITER_UNLIM: _c("LoitUnlim", True, _loiter_unlim),
    C.MAV_CMD_NAV_LOITER_TURNS: _c("LoitTurns", True, _loiter_turns),
    C.MAV_CMD_NAV_LOITER_TIME: _c("LoitTime", True, _loiter_time),
    C.MAV_CMD_NAV_RETURN_TO_LAUNCH: _c("RTL", False, _each()),
    C.MAV_CMD_NAV_LAND: _c("Land", True, _land),
    C.MAV_CMD_NAV_TAKEOFF: _c("Takeoff", True, _each(U16)),
    C.MAV_CMD_NAV_CONTINUE_AND_CHANGE_ALT: _c("ContinueAndChangeAlt", True, _each(U16)),
    C.MAV_CMD_NAV_LOITER_TO_ALT: _c("LoitAltitude", True, _loiter_to_alt),
    C.MAV_CMD_NAV_SPLINE_WAYPOINT: _c("SplineWP", True, _each(U16)),
    C.MAV_CMD_NAV_ALTITUDE_WAIT: _c("AltitudeWait", False, _each(F, F, U8)),
    C.MAV_CMD_NAV_VTOL_TAKEOFF: _c("VTOLTakeoff", True, _each()),
    C.MAV_CMD_NAV_VTOL_LAND: _c("VTOLLand", True, _each(U16)),
    C.MAV_CMD_NAV_GUIDED_ENABLE: _c("GuidedEnable", True, _each(U16)),
    C.MAV_CMD_NAV_DELAY: _c("Delay", False, _each(F, I8, I8, I8)),
    C.MAV_CMD_NAV_PAYLOAD_PLACE: _c("PayloadPlace", True, _each(_cm)),
    C.MAV_CMD_CONDITION_DELAY: _c("CondDelay", False, _each(F)),
    C.MAV_CMD_CONDITION_DISTANCE: _c("CondDist", False, _each(F)),
    C.MAV_CMD_CONDITION_YAW: _c("CondYaw", False, _each(F, F, I8, U8)),
    C.MAV_CMD_DO_JUMP: _c("Jump", False, _each(U16, I16)),
    C.MAV_CMD_DO_CHANGE_SPEED: _c("ChangeSpeed", False, _each(U8, F, F)),
    C.MAV_CMD_DO_SET_HOME: _c("SetHome", True, _each(U16)),
    C.MAV_CMD_DO_SET_RELAY: _c("SetRelay", False, _each(U8, U8)),
    C.MAV_CMD_DO_REPEAT_RELAY: _c("RepeatRelay", False, _each(U8, I16, F)),
    C.MAV_CMD_DO_SET_SERVO: _c("SetServo", False, _each(U8, U16)),
    C.MAV_CMD_DO_REPEAT_SERVO: _c("RepeatServo", False, _each(U8, U16, I16, F)),
    C.MAV_CMD_DO_RETURN_PATH_START: _c(None, True, _each()),
    C.MAV_CMD_DO_LAND_START: _c("LandStart", True, _each()),
    C.MAV_CMD_DO_GO_AROUND: _c("Go Around", True, _each()),
    C.MAV_CMD_DO_PAUSE_CONTINUE: _c("PauseContinue", False, _each(U16)),
    C.MAV_CMD_DO_SET_REVERSE: _c("SetReverse", False, _each(U16)),
    C.MAV_CMD_DO_SET_ROI_LOCATION: _c(None, True, _each(U16)),
    C.MAV_CMD_DO_SET_ROI_NONE: _c(None, False, _each(U16)),
    C.MAV_CMD_DO_SET_ROI: _c("SetROI", True, _each(U16)),
    C.MAV_CMD_DO_DIGICAM_CONFIGURE: _c(
        "DigiCamCfg", False, _each(U8, U16, U8, U8), lambda x, y, z: (c_int(x, 8), c_int(y, 8), f32(z))
    ),
    C.MAV_CMD_DO_DIGICAM_CONTROL: _c(
        "DigiCamCtrl", False, _each(U8, U8, I8, U8), lambda x, y, z: (c_int(x, 8), c_int(y, 8), 0.0)
    ),
    # the mount's mode (MAV_MOUNT_MODE_MAVLINK_TARGETING) comes back in z
    C.MAV_CMD_DO_MOUNT_CONTROL: _c("MountControl", False, _each(F, F, F), lambda x, y, z: (0, 0, 2.0)),
    C.MAV_CMD_DO_SET_CAM_TRIGG_DIST: _c("SetCamTrigDst", False, _each(F, Z, U8)),
    C.MAV_CMD_DO_FENCE_ENABLE: _c("FenceEnable", False, _each(U16)),
    C.MAV_CMD_DO_PARACHUTE: _c("Parachute", False, _each(U16)),
    C.MAV_CMD_DO_INVERTED_FLIGHT: _c("InvertedFlight", False, _each(U16)),
    C.MAV_CMD_DO_GRIPPER: _c("Gripper", False, _each(U8, U8)),
    C.MAV_CMD_DO_AUTOTUNE_ENABLE: _c("AutoTuneEnable", False, _each(U16)),
    C.MAV_CMD_NAV_SET_YAW_SPEED: _c("SetYawSpd", False, _each(F, F, U8)),
    C.MAV_CMD_DO_SET_RESUME_REPEAT_DIST: _c("SetRepeatDist", False, _each(U16)),
    C.MAV_CMD_DO_SPRAYER: _c("Sprayer", False, _each(U16)),
    C.MAV_CMD_DO_SEND_SCRIPT_MESSAGE: _c("Scripting", False, _each(U16, F, F, F)),
    C.MAV_CMD_DO_AUX_FUNCTION: _c("AuxFunction", False, _each(U16, U8)),
    C.MAV_CMD_DO_GUIDED_LIMITS: _c("GuidedLimits", False, _each(U16, F, F, F)),
    C.MAV_CMD_DO_ENGINE_CONTROL: _c("EngineControl", False, _engine_control),
    C.MAV_CMD_SET_CAMERA_ZOOM: _c(None, False, _each(U8, F)),
    C.MAV_CMD_SET_CAMERA_FOCUS: _c(None, False, _each(U8, F)),
    C.MAV_CMD_SET_CAMERA_SOURCE: _c(None, False, _each(U8, U8, U8)),
    C.MAV_CMD_JUMP_TAG: _c(None, False, _each(U16)),
    C.MAV_CMD_DO_JUMP_TAG: _c(None, False, _each(U16, I16)),
    # gimbal manager flags in x, the gimbal id in z
    C.MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW: _c(
        "GimbalPitchYaw", False, _each(I8, I16, I8, I8), lambda x, y, z: (c_int(x, 8), 0, float(c_int(z, 8)))
    ),
    C.MAV_CMD_IMAGE_START_CAPTURE: _c("ImageStartCapture", False, _each(U8, F, U16, U16)),
    C.MAV_CMD_IMAGE_STOP_CAPTURE: _c(None, False, _each(U16)),
    C.MAV_CMD_VIDEO_START_CAPTURE: _c(None, False, _each(U8)),
    C.MAV_CMD_VIDEO_STOP_CAPTURE: _c(None, False, _each(U8)),
    C.MAV_CMD_DO_VTOL_TRANSITION: _c("VTOLTransition", False, _each(U8)),
    C.MAV_CMD_DO_WINCH: _c("Winch", False, _each(U8, U8, F, F)),
    C.MAV_CMD_NAV_SCRIPT_TIME: _c(
        "NavScriptTime",
        False,
        _each(U8, U8, _f16, _f16),
        lambda x, y, z: (c_int(x, 16, signed=True), c_int(y, 16, signed=True), 0.0),
    ),
    C.MAV_CMD_NAV_ATTITUDE_TIME: _c(
        "NavAttitudeTime", False, _attitude_time, lambda x, y, z: (c_int(x, 16, signed=True), 0, 0.0)
    ),
}

# params that may be NaN (AP_Mission::sanity_check_params; 4.7 adds LOITER_UNLIM's yaw)
NAN_OK: dict[int, frozenset[int]] = {
    C.MAV_CMD_NAV_WAYPOINT: frozenset({3}),
    C.MAV_CMD_NAV_LOITER_UNLIM: frozenset({3}),
    C.MAV_CMD_NAV_LAND: frozenset({3}),
    C.MAV_CMD_NAV_TAKEOFF: frozenset({3}),
    C.MAV_CMD_NAV_VTOL_TAKEOFF: frozenset({3}),
    C.MAV_CMD_NAV_VTOL_LAND: frozenset({2, 3}),
}

_ABSOLUTE = frozenset({C.MAV_FRAME_GLOBAL, C.MAV_FRAME_MISSION, C.MAV_FRAME_GLOBAL_INT})
_RELATIVE = frozenset({C.MAV_FRAME_GLOBAL_RELATIVE_ALT, C.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT})
_TERRAIN = frozenset({C.MAV_FRAME_GLOBAL_TERRAIN_ALT, C.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT})

# commands whose execution AP_Mission verifies itself: they never report MISSION_ITEM_REACHED
SELF_VERIFIED = frozenset(
    {
        C.MAV_CMD_DO_GRIPPER,
        C.MAV_CMD_DO_SET_SERVO,
        C.MAV_CMD_DO_SET_RELAY,
        C.MAV_CMD_DO_REPEAT_SERVO,
        C.MAV_CMD_DO_REPEAT_RELAY,
        C.MAV_CMD_DO_DIGICAM_CONFIGURE,
        C.MAV_CMD_DO_DIGICAM_CONTROL,
        C.MAV_CMD_DO_SET_CAM_TRIGG_DIST,
        C.MAV_CMD_DO_PARACHUTE,
        C.MAV_CMD_DO_SET_RESUME_REPEAT_DIST,
        C.MAV_CMD_IMAGE_START_CAPTURE,
        C.MAV_CMD_IMAGE_STOP_CAPTURE,
        C.MAV_CMD_VIDEO_START_CAPTURE,
        C.MAV_CMD_VIDEO_STOP_CAPTURE,
        C.MAV_CMD_SET_CAMERA_ZOOM,
        C.MAV_CMD_SET_CAMERA_FOCUS,
        C.MAV_CMD_SET_CAMERA_SOURCE,
    }
)

MAX_ITEMS = {C.MAV_MISSION_TYPE_MISSION: 650, C.MAV_MISSION_TYPE_FENCE: 70, C.MAV_MISSION_TYPE_RALLY: 46}


def check_lat(x: float) -> bool:
    return -900000000 <= x <= 900000000


def check_lng(y: float) -> bool:
    return -1800000000 <= y <= 1800000000


def _sanity(item: Item) -> int | None:
    """AP_Mission::sanity_check_params: a NaN where the command gives it no meaning, or an inf."""
    nan_ok = NAN_OK.get(item.command, frozenset())
    for i, v in enumerate((item.param1, item.param2, item.param3, item.param4)):
        if math.isinf(v) or (math.isnan(v) and i not in nan_ok):
            return C.MAV_MISSION_INVALID_PARAM1 + i
    return None


def store_mission(item: Item) -> Item | int:
    """A mission item as ArduPilot keeps it (what a download returns), or the result refusing it."""
    bad = _sanity(item)
    if bad is not None:
        return bad
    if item.command in (0, 1):  # reserved: they mark 16-bit command ids in storage
        return C.MAV_MISSION_INVALID
    spec = COMMANDS.get(item.command)
    if spec is None:
        return C.MAV_MISSION_UNSUPPORTED
    p1, p2, p3, p4 = spec.params((item.param1, item.param2, item.param3, item.param4))
    out = replace(item, current=0, autocontinue=1, param1=p1, param2=p2, param3=p3, param4=p4)
    if not spec.located:
        x, y, z = spec.xyz(item.x, item.y, item.z) if spec.xyz is not None else (0, 0, 0.0)
        return replace(out, frame=C.MAV_FRAME_GLOBAL, x=x, y=y, z=z)
    if not check_lat(item.x):
        return C.MAV_MISSION_INVALID_PARAM5_X
    if not check_lng(item.y):
        return C.MAV_MISSION_INVALID_PARAM6_Y
    if math.isnan(item.z) or abs(item.z) >= LOCATION_ALT_MAX_M:
        return C.MAV_MISSION_INVALID_PARAM7
    if item.frame in _ABSOLUTE:
        frame = C.MAV_FRAME_GLOBAL
    elif item.frame in _RELATIVE:
        frame = C.MAV_FRAME_GLOBAL_RELATIVE_ALT
    elif item.frame in _TERRAIN:
        frame = C.MAV_FRAME_GLOBAL_TERRAIN_ALT
    else:
        return C.MAV_MISSION_UNSUPPORTED_FRAME
    # int32 centimetres from float arithmetic, read back as cm * 0.01f (measured: not cm / 100)
    centimetres = c_int(f32(f32(item.z) * 100.0), 32, signed=True)
    return replace(out, frame=frame, z=f32(centimetres * f32(0.01)))


def mission_text(command: int) -> str | None:
    """The name ArduPilot prints in "Mission: N <name>" when it starts a command, where known."""
    spec = COMMANDS.get(command)
    return spec.name if spec is not None else None


# -- fences (AC_PolyFence_loader) and rally points (AP_Rally) ---------------------------------

FENCE_COMMANDS = frozenset(
    {
        C.MAV_CMD_NAV_FENCE_RETURN_POINT,
        C.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION,
        C.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_EXCLUSION,
        C.MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION,
        C.MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION,
    }
)
VERTICES = (C.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION, C.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_EXCLUSION)
_CIRCLES = (C.MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION, C.MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION)
_GEO_FRAMES = _ABSOLUTE - {C.MAV_FRAME_MISSION} | _RELATIVE | _TERRAIN


def store_fence(item: Item) -> Item | int:
    """A fence item as read back (frame 0, no altitude, param1 only), or the result refusing it.

    ArduPilot SITL aborts on a NaN here (floating-point exception); the stub refuses it instead.
    """
    if item.command not in FENCE_COMMANDS:
        return C.MAV_MISSION_UNSUPPORTED
    if item.frame not in _GEO_FRAMES:
        return C.MAV_MISSION_UNSUPPORTED_FRAME
    for i, v in enumerate((item.param1, item.param2, item.param3, item.param4)):
        if not math.isfinite(v):
            return C.MAV_MISSION_INVALID_PARAM1 + i
    p1 = _u8(item.param1) if item.command in VERTICES else f32(item.param1) if item.command in _CIRCLES else 0.0
    return replace(
        item, frame=C.MAV_FRAME_GLOBAL, current=0, autocontinue=0, param1=p1, param2=0.0, param3=0.0, param4=0.0, z=0.0
    )


def check_fence(items: Sequence[Item]) -> str | None:
    """Why a complete fence list is refused (AC_PolyFence_loader's validation text), or None."""
    i = 0
    while i < len(items):
        it = items[i]
        if not (check_lat(it.x) and check_lng(it.y)):
            return "Bad lat or lon"
        if it.command in VERTICES:
            n = int(it.param1)
            if n < 3:
                return f"Invalid vertex count ({n})"
            group = items[i : i + n]
            if len(group) != n or any(g.command != it.command or int(g.param1) != n for g in group):
                return "Incorrect item count"
            if not all(check_lat(g.x) and check_lng(g.y) for g in group):
                return "Bad lat or lon"
            i += n
            continue
        if it.command in _CIRCLES and not it.param1 > 0:
            return "Non-positive circle radius"
        i += 1
    return None


_RALLY_FRAME = {
    C.MAV_FRAME_GLOBAL: C.MAV_FRAME_GLOBAL,
    C.MAV_FRAME_GLOBAL_INT: C.MAV_FRAME_GLOBAL,
    C.MAV_FRAME_GLOBAL_RELATIVE_ALT: C.MAV_FRAME_GLOBAL_RELATIVE_ALT,
    C.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT: C.MAV_FRAME_GLOBAL_RELATIVE_ALT,
    C.MAV_FRAME_GLOBAL_TERRAIN_ALT: C.MAV_FRAME_GLOBAL_TERRAIN_ALT,
    C.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT: C.MAV_FRAME_GLOBAL_TERRAIN_ALT,
}


def store_rally(item: Item) -> Item | int:
    """A rally point as read back (its altitude frame, whole metres as int16), or the result refusing it."""
    if item.command != C.MAV_CMD_NAV_RALLY_POINT:
        return C.MAV_MISSION_UNSUPPORTED
    frame = _RALLY_FRAME.get(item.frame)
    if frame is None:
        return C.MAV_MISSION_UNSUPPORTED_FRAME
    if not check_lat(item.x):
        return C.MAV_MISSION_INVALID_PARAM5_X
    if not check_lng(item.y):
        return C.MAV_MISSION_INVALID_PARAM6_Y
    if not abs(item.z) <= 32767:  # NaN too (SITL aborts on it)
        return C.MAV_MISSION_INVALID_PARAM7
    return replace(
        item,
        frame=frame,
        current=0,
        autocontinue=0,
        param1=0.0,
        param2=0.0,
        param3=0.0,
        param4=0.0,
        z=float(int(item.z)),
    )


STORE = {
    C.MAV_MISSION_TYPE_MISSION: store_mission,
    C.MAV_MISSION_TYPE_FENCE: store_fence,
    C.MAV_MISSION_TYPE_RALLY: store_rally,
}
