"""PX4 (multicopter, rover) as measured with PX4 SITL in SIH mode, and as `mavlink_mission.cpp` stores items.

- Item 0 is the first item of the mission: PX4 keeps no home in it. The plan's item 0 (home, for
  ArduPilot) is not sent, so the vehicle's item k is the plan's item k + 1 (`seq_offset`).
- A located item is kept as a lat/lon (double) and a float altitude with a relative flag, and read back in
  MAV_FRAME_GLOBAL_RELATIVE_ALT_INT (6) or MAV_FRAME_GLOBAL_INT (5); params are kept per command: a
  waypoint its hold time and acceptance radius, a loiter its radius, a timed loiter its time and two
  flags (param2 force heading, param4 exit on the tangent, each read back 0 or 1), a take-off or landing
  only its yaw (NaN stays NaN). A command without a position (MAV_FRAME_MISSION) keeps params and x/y/z
  as sent. Only MAV_FRAME_MISSION and the global frames are taken.
- Refused with MAV_MISSION_UNSUPPORTED and "IGN MISSION_ITEM: Invalid item": every command it does not
  list (DO_SET_SERVO, DO_SET_RELAY among them: PX4 has DO_SET_ACTUATOR). A refused upload leaves the
  previous mission as it was (PX4 writes a new mission into its other store, switched on the last ACK).
- No MISSION_WRITE_PARTIAL_LIST: a changed mission goes up whole.
- custom_mode packs the main mode in byte 2 and the AUTO sub mode in byte 3 (50593792 = AUTO.LOITER,
  where a booted vehicle sits). Arming works in AUTO.LOITER and AUTO.MISSION; MAV_CMD_MISSION_START
  switches to AUTO.MISSION. Until its estimator settles PX4 refuses to arm ("Preflight Fail: heading
  estimate not stable"), and its first heartbeats say MAV_STATE_UNINIT.
"""

from __future__ import annotations

import math
import struct
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from typing import overload

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from vehicles.firmware.base import ARM, STREAMS, StartStep, mode
from vehicles.items import MissionItem

C = mavlink

_MAIN = {
    1: "MANUAL",
    2: "ALTCTL",
    3: "POSCTL",
    4: "AUTO",
    5: "ACRO",
    6: "OFFBOARD",
    7: "STABILIZED",
    9: "SIMPLE",
    10: "TERMINATION",
}
_AUTO = {
    1: "READY",
    2: "TAKEOFF",
    3: "LOITER",
    4: "MISSION",
    5: "RTL",
    6: "LAND",
    8: "FOLLOW_TARGET",
    9: "PRECLAND",
    10: "VTOL_TAKEOFF",
}
_POSCTL = {1: "ORBIT", 2: "SLOW"}


def pack(main: int, sub: int = 0) -> int:
    """A HEARTBEAT custom_mode from PX4's main and sub mode (px4_custom_mode.h)."""
    return (main << 16) | (sub << 24)


def _names() -> dict[int, str]:
    out = {pack(n): name for n, name in _MAIN.items() if n != 4}
    out |= {pack(4, s): f"AUTO.{name}" for s, name in _AUTO.items()}
    out |= {pack(3, s): f"POSCTL.{name}" for s, name in _POSCTL.items()}
    return out


MODES: Mapping[int, str] = _names()
# the GCS's words for what a mode does (ArduPilot's names, which the controller and the safety layer use),
# and back: the PX4 mode each means
ROLES: Mapping[str, Mapping[str, str]] = {
    "copter": {
        "AUTO.MISSION": "AUTO",
        "AUTO.LOITER": "LOITER",
        "AUTO.RTL": "RTL",
        "AUTO.LAND": "LAND",
    },
    "rover": {"AUTO.MISSION": "AUTO", "AUTO.LOITER": "HOLD", "AUTO.RTL": "RTL"},
}
ALIASES: Mapping[str, Mapping[str, str]] = {
    "copter": {
        "AUTO": "AUTO.MISSION",
        "LOITER": "AUTO.LOITER",
        "BRAKE": "AUTO.LOITER",
        "HOLD": "AUTO.LOITER",
        "POSHOLD": "AUTO.LOITER",
        "RTL": "AUTO.RTL",
        "LAND": "AUTO.LAND",
        "GUIDED": "AUTO.LOITER",
    },
    "rover": {
        "AUTO": "AUTO.MISSION",
        "HOLD": "AUTO.LOITER",
        "LOITER": "AUTO.LOITER",
        "RTL": "AUTO.RTL",
    },
}

# commands PX4 takes in a mission (MavlinkMissionManager::parse_mavlink_mission_item)
LOCATED = frozenset(
    {
        C.MAV_CMD_NAV_WAYPOINT,
        C.MAV_CMD_NAV_LOITER_UNLIM,
        C.MAV_CMD_NAV_LOITER_TIME,
        C.MAV_CMD_NAV_LAND,
        C.MAV_CMD_NAV_TAKEOFF,
        C.MAV_CMD_NAV_LOITER_TO_ALT,
        C.MAV_CMD_DO_SET_ROI,
        C.MAV_CMD_NAV_ROI,
        C.MAV_CMD_DO_SET_ROI_LOCATION,
        C.MAV_CMD_NAV_VTOL_TAKEOFF,
        C.MAV_CMD_NAV_VTOL_LAND,
        C.MAV_CMD_CONDITION_GATE,
    }
)
UNLOCATED = frozenset(
    {
        C.MAV_CMD_DO_JUMP,
        C.MAV_CMD_DO_SET_ROI,
        C.MAV_CMD_NAV_ROI,
        C.MAV_CMD_DO_WINCH,
        C.MAV_CMD_DO_GRIPPER,
        C.MAV_CMD_DO_CHANGE_SPEED,
        C.MAV_CMD_DO_SET_HOME,
        C.MAV_CMD_DO_LAND_START,
        C.MAV_CMD_DO_TRIGGER_CONTROL,
        C.MAV_CMD_DO_DIGICAM_CONTROL,
        C.MAV_CMD_DO_MOUNT_CONFIGURE,
        C.MAV_CMD_DO_MOUNT_CONTROL,
        C.MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW,
        C.MAV_CMD_SET_CAMERA_FOCUS,
        C.MAV_CMD_DO_GIMBAL_MANAGER_CONFIGURE,
        C.MAV_CMD_IMAGE_START_CAPTURE,
        C.MAV_CMD_IMAGE_STOP_CAPTURE,
        C.MAV_CMD_VIDEO_START_CAPTURE,
        C.MAV_CMD_VIDEO_STOP_CAPTURE,
        C.MAV_CMD_DO_CONTROL_VIDEO,
        C.MAV_CMD_DO_SET_CAM_TRIGG_DIST,
        C.MAV_CMD_OBLIQUE_SURVEY,
        C.MAV_CMD_DO_SET_CAM_TRIGG_INTERVAL,
        C.MAV_CMD_SET_CAMERA_MODE,
        C.MAV_CMD_SET_CAMERA_SOURCE,
        C.MAV_CMD_DO_VTOL_TRANSITION,
        C.MAV_CMD_NAV_DELAY,
        C.MAV_CMD_NAV_RETURN_TO_LAUNCH,
        C.MAV_CMD_DO_SET_ROI_WPNEXT_OFFSET,
        C.MAV_CMD_DO_SET_ROI_NONE,
        C.MAV_CMD_CONDITION_DELAY,
        C.MAV_CMD_CONDITION_DISTANCE,
        C.MAV_CMD_DO_SET_ACTUATOR,
    }
)
_GLOBAL = frozenset({C.MAV_FRAME_GLOBAL, C.MAV_FRAME_GLOBAL_INT})
_RELATIVE = frozenset({C.MAV_FRAME_GLOBAL_RELATIVE_ALT, C.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT})
# MAVLink commands with a PX4 equivalent a mission file can use instead
INSTEAD = {C.MAV_CMD_DO_SET_SERVO: "DO_SET_ACTUATOR", C.MAV_CMD_DO_SET_RELAY: "DO_SET_ACTUATOR"}


@overload
def _f32(v: float) -> float: ...
@overload
def _f32(v: None) -> None: ...
def _f32(v: float | None) -> float | None:
    return None if v is None else struct.unpack("<f", struct.pack("<f", v))[0]


def _keep(v: float | None) -> float | None:
    """A float param as PX4 keeps it (float32; NaN stays NaN)."""
    return _f32(v)


def _flag(v: float | None) -> float:
    return 1.0 if v is not None and v > 0 else 0.0


def _yaw(v: float | None) -> float | None:
    """degrees(wrap_2pi(radians(v))) in float32, as PX4 keeps a yaw; NaN ("not set") stays NaN."""
    if v is None or not math.isfinite(v):
        return None
    r = _f32(math.radians(v))
    return _f32(math.degrees(_f32(r % (2 * math.pi))))


# command -> param1..4 as read back, from what was sent (format_mavlink_mission_item)
_PARAMS = {
    C.MAV_CMD_NAV_WAYPOINT: lambda p: (_keep(p[0]), _keep(p[1]), 0.0, _yaw(p[3])),
    C.MAV_CMD_NAV_LOITER_UNLIM: lambda p: (0.0, 0.0, _keep(p[2]), _yaw(p[3])),
    C.MAV_CMD_NAV_LOITER_TIME: lambda p: (_keep(p[0]), _flag(p[1]), _keep(p[2]), _flag(p[3])),
    C.MAV_CMD_NAV_LAND: lambda p: (0.0, _keep(p[1]), 0.0, _yaw(p[3])),
    C.MAV_CMD_NAV_TAKEOFF: lambda p: (0.0, 0.0, 0.0, _yaw(p[3])),
    C.MAV_CMD_NAV_LOITER_TO_ALT: lambda p: (_flag(p[0]), _keep(p[1]), 0.0, _flag(p[3])),
    C.MAV_CMD_NAV_VTOL_TAKEOFF: lambda p: (0.0, 0.0, 0.0, _yaw(p[3])),
    C.MAV_CMD_NAV_VTOL_LAND: lambda p: (0.0, 0.0, 0.0, _yaw(p[3])),
}

# param4 is a yaw for these: NaN ("keep the heading") has a meaning there and is sent as NaN
_YAW = frozenset(
    {
        C.MAV_CMD_NAV_WAYPOINT,
        C.MAV_CMD_NAV_LOITER_UNLIM,
        C.MAV_CMD_NAV_LAND,
        C.MAV_CMD_NAV_TAKEOFF,
        C.MAV_CMD_NAV_VTOL_TAKEOFF,
        C.MAV_CMD_NAV_VTOL_LAND,
    }
)

_START = {"copter": (mode("AUTO.MISSION"), ARM), "rover": (mode("AUTO.MISSION"), ARM)}


@dataclass(frozen=True, kw_only=True)
class PX4:
    """PX4 Autopilot (multicopter, rover), 1.15 and later."""

    name: str = "PX4"
    home_at_item0: bool = False
    seq_offset: int = 1
    partial_writes: bool = False
    set_current_command: bool = False  # UNSUPPORTED on PX4 SITL (measured, tests/sitl/test_stub_matches_px4.py)
    booting_states: frozenset[int] = frozenset({C.MAV_STATE_UNINIT, C.MAV_STATE_BOOT, C.MAV_STATE_CALIBRATING})
    reason_wait: float = 1.5  # its STATUSTEXT goes out with its telemetry, up to a second after the ACK
    # its mission protocol's words (mavlink_mission.cpp); "Preflight Fail: …" at boot is no reason for a refusal
    mission_reasons: tuple[str, ...] = (
        "IGN MISSION",
        "WPM:",
        "REJ. MIS",
        "Unable to write",
        "Received unknown",
        "Mission rejected",
    )
    modes: Mapping[int, str] = field(default_factory=lambda: MODES)
    streams: Mapping[int, float] = field(default_factory=lambda: STREAMS)

    def refusal(self, item: MissionItem) -> str | None:
        """Why PX4 would refuse the item (MAV_MISSION_UNSUPPORTED), None if it takes it."""
        if item.mission_type != C.MAV_MISSION_TYPE_MISSION:
            return None
        if item.frame == C.MAV_FRAME_MISSION:
            ok = item.command in UNLOCATED
        elif item.frame in _GLOBAL | _RELATIVE:
            ok = item.command in LOCATED
        else:
            return f"PX4 takes no mission item in frame {item.frame}"
        if ok:
            return None
        instead = INSTEAD.get(item.command)
        hint = f" (PX4 has {instead})" if instead else ""
        return f"PX4 has no mission command {item.command_name.removeprefix('MAV_CMD_')}{hint}"

    def on_wire(self, item: MissionItem) -> MissionItem:
        # PX4 keeps a NaN radius or time as it came and flies it so: "not set" goes as 0, as QGC sends it
        p = [0.0 if v is None or math.isnan(v) else v for v in (item.param1, item.param2, item.param3)]
        yaw = item.param4
        if yaw is None or math.isnan(yaw):
            yaw = None if item.command in _YAW else 0.0
        return replace(item, param1=p[0], param2=p[1], param3=p[2], param4=yaw)

    def stored(self, item: MissionItem) -> MissionItem:
        if item.mission_type != C.MAV_MISSION_TYPE_MISSION:
            return item
        out = replace(item, current=0)
        if item.frame == C.MAV_FRAME_MISSION:
            return out
        sent = (item.param1, item.param2, item.param3, item.param4)
        rule = _PARAMS.get(item.command)
        p = rule(sent) if rule is not None else (0.0, 0.0, 0.0, 0.0)
        frame = C.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT if item.frame in _RELATIVE else C.MAV_FRAME_GLOBAL_INT
        return replace(out, frame=frame, param1=p[0], param2=p[1], param3=p[2], param4=p[3], z=_f32(item.z))

    def mode_name(self, kind: str, custom_mode: int) -> str:
        name = self.modes.get(custom_mode & 0xFFFF0000)
        return name if name is not None else f"MODE({custom_mode >> 16 & 0xFF}.{custom_mode >> 24})"

    def mode_number(self, kind: str, name: str) -> int | None:
        wanted = name.strip().upper()
        wanted = ALIASES.get(kind, {}).get(wanted, wanted)
        return next((n for n, label in self.modes.items() if label == wanted), None)

    def mode_role(self, kind: str, name: str) -> str:
        return ROLES.get(kind, {}).get(name, name)

    def set_mode_params(self, custom_mode: int) -> tuple[float, float, float]:
        """param1..3 of MAV_CMD_DO_SET_MODE: PX4 takes main and sub mode apart."""
        return (
            float(C.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED),
            float(custom_mode >> 16 & 0xFF),
            float(custom_mode >> 24 & 0xFF),
        )

    def start_steps(self, kind: str) -> tuple[StartStep, ...]:
        return _START.get(kind, _START["copter"])


PX4_FIRMWARE = PX4()
