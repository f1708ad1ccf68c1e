"""PX4 (multicopter, rover) on the wire, as measured on PX4 SITL (SIH, `../shared/px4-sitl`, main at
02e73e3b) by `tests/sitl/test_stub_matches_px4.py`. The vehicle's rules stay its kind's; PX4 differs in:

- HEARTBEAT autopilot 12, system_status UNINIT while booting; custom_mode packs the main mode in byte 2
  and the AUTO sub mode in byte 3; base_mode STABILIZE|GUIDED|AUTO in AUTO modes, MANUAL_INPUT|STABILIZE
  in the others; it boots in AUTO.LOITER.
- Mission item 0 is the first command (no home); the current item reads back current=1 (item 0 before
  a start). A located item is kept in MAV_FRAME_GLOBAL_RELATIVE_ALT_INT (6) or MAV_FRAME_GLOBAL_INT (5),
  params per command (`_KEPT`); a command it does not list is refused MAV_MISSION_UNSUPPORTED and the
  old mission stays (it writes a new one aside and switches on the last ACK). No text on an upload.
- MISSION_WRITE_PARTIAL_LIST gets no answer; DO_SET_MISSION_CURRENT, DO_SET_SERVO and DO_SET_RELAY as
  commands are UNSUPPORTED (MISSION_SET_CURRENT works).
- MAV_CMD_MISSION_START with a mission switches to AUTO.MISSION and arms; without one it is DENIED.
- MISSION_CURRENT counts every item (total), mission_mode 1 in AUTO.MISSION, else 2.
"""

from __future__ import annotations

import math
import struct
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from sitl_stub.dispatch import unsupported
from sitl_stub.item import Item
from sitl_stub.kinds.copter import AUTO_OPTION_ARM, AUTO_OPTION_TAKEOFF
from sitl_stub.mission_protocol import MISSION, MissionRules

if TYPE_CHECKING:
    from sitl_stub.firmware.base import Handler
    from sitl_stub.kinds.base import Kind
    from sitl_stub.parts import Parts
    from sitl_stub.wire import Out

C = mavlink


def pack(main: int, sub: int = 0) -> int:
    """A HEARTBEAT custom_mode from PX4's main and sub mode (px4_custom_mode.h)."""
    return (main << 16) | (sub << 24)


AUTO_MISSION, AUTO_LOITER, AUTO_RTL, AUTO_LAND, AUTO_TAKEOFF = (pack(4, s) for s in (4, 3, 5, 6, 2))
MANUAL, ALTCTL, POSCTL, ACRO, OFFBOARD, STABILIZED = (pack(m) for m in (1, 2, 3, 5, 6, 7))
NAMES = {
    MANUAL: "MANUAL",
    ALTCTL: "ALTCTL",
    POSCTL: "POSCTL",
    ACRO: "ACRO",
    STABILIZED: "STABILIZED",
    OFFBOARD: "OFFBOARD",
    AUTO_MISSION: "AUTO.MISSION",
    AUTO_LOITER: "AUTO.LOITER",
    AUTO_RTL: "AUTO.RTL",
    AUTO_LAND: "AUTO.LAND",
    AUTO_TAKEOFF: "AUTO.TAKEOFF",
}
# each PX4 mode by the name the kind's rules know it by (AUTO.LOITER is a copter's LOITER, a rover's HOLD)
_ROLES = {
    "copter": {
        "AUTO": AUTO_MISSION,
        "LOITER": AUTO_LOITER,
        "RTL": AUTO_RTL,
        "LAND": AUTO_LAND,
        "TAKEOFF": AUTO_TAKEOFF,
        "POSCTL": POSCTL,
        "ALTCTL": ALTCTL,
        "STABILIZE": MANUAL,
        "STABILIZED": STABILIZED,
        "ACRO": ACRO,
        "OFFBOARD": OFFBOARD,
    },
    "rover": {
        "AUTO": AUTO_MISSION,
        "HOLD": AUTO_LOITER,
        "RTL": AUTO_RTL,
        "MANUAL": MANUAL,
        "POSCTL": POSCTL,
        "OFFBOARD": OFFBOARD,
    },
}
_AUTO_FLAGS = C.MAV_MODE_FLAG_STABILIZE_ENABLED | C.MAV_MODE_FLAG_GUIDED_ENABLED | C.MAV_MODE_FLAG_AUTO_ENABLED
_OTHER_FLAGS = C.MAV_MODE_FLAG_MANUAL_INPUT_ENABLED | C.MAV_MODE_FLAG_STABILIZE_ENABLED


def _f32(v: float) -> float:
    return struct.unpack("<f", struct.pack("<f", v))[0]


def _flag(v: float) -> float:
    return 1.0 if v > 0 else 0.0


def _yaw(v: float) -> float:
    """degrees(wrap_2pi(radians(v))) in float32, as PX4 keeps a yaw; NaN ("not set") stays NaN."""
    if not math.isfinite(v):
        return math.nan
    return _f32(math.degrees(_f32(_f32(math.radians(v)) % (2 * math.pi))))


# commands PX4 takes with a position (frames 0, 3, 5, 6), and what it keeps of param1..4
# (MavlinkMissionManager::parse_mavlink_mission_item / format_mavlink_mission_item)
_KEPT = {
    C.MAV_CMD_NAV_WAYPOINT: lambda p: (_f32(p[0]), _f32(p[1]), 0.0, _yaw(p[3])),
    C.MAV_CMD_NAV_LOITER_UNLIM: lambda p: (0.0, 0.0, _f32(p[2]), _yaw(p[3])),
    C.MAV_CMD_NAV_LOITER_TIME: lambda p: (_f32(p[0]), _flag(p[1]), _f32(p[2]), _flag(p[3])),
    C.MAV_CMD_NAV_LAND: lambda p: (0.0, _f32(p[1]), 0.0, _yaw(p[3])),
    C.MAV_CMD_NAV_TAKEOFF: lambda p: (0.0, 0.0, 0.0, _yaw(p[3])),
    C.MAV_CMD_NAV_LOITER_TO_ALT: lambda p: (_flag(p[0]), _f32(p[1]), 0.0, _flag(p[3])),
}
_LOCATED_ZERO = frozenset({C.MAV_CMD_DO_SET_ROI, C.MAV_CMD_DO_SET_ROI_LOCATION, C.MAV_CMD_NAV_ROI})
# commands PX4 takes without a position (MAV_FRAME_MISSION), params and x, y, z kept as sent. The GCS's
# vehicles/firmware/px4.py has the same list on purpose: the stub imports nothing of the GCS, so that one
# model's mistake cannot hide in both (test_stub_matches_px4 checks this one against the binary)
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
        C.MAV_CMD_IMAGE_START_CAPTURE,
        C.MAV_CMD_IMAGE_STOP_CAPTURE,
        C.MAV_CMD_DO_SET_CAM_TRIGG_DIST,
        C.MAV_CMD_DO_SET_CAM_TRIGG_INTERVAL,
        C.MAV_CMD_NAV_DELAY,
        C.MAV_CMD_NAV_RETURN_TO_LAUNCH,
        C.MAV_CMD_DO_SET_ROI_NONE,
        C.MAV_CMD_CONDITION_DELAY,
        C.MAV_CMD_CONDITION_DISTANCE,
        C.MAV_CMD_DO_SET_ACTUATOR,
    }
)
_RELATIVE = frozenset({C.MAV_FRAME_GLOBAL_RELATIVE_ALT, C.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT})
_GLOBAL = frozenset({C.MAV_FRAME_GLOBAL, C.MAV_FRAME_GLOBAL_INT})


def store(it: Item) -> Item | int:
    """A mission item as PX4 keeps it, or MAV_MISSION_UNSUPPORTED (DO_SET_SERVO, DO_SET_RELAY, …)."""
    if it.frame == C.MAV_FRAME_MISSION:
        return it if it.command in UNLOCATED else C.MAV_MISSION_UNSUPPORTED
    if it.frame not in _RELATIVE | _GLOBAL:
        return C.MAV_MISSION_UNSUPPORTED_FRAME
    if it.command not in _KEPT and it.command not in _LOCATED_ZERO:
        return C.MAV_MISSION_UNSUPPORTED
    rule = _KEPT.get(it.command)
    p = rule((it.param1, it.param2, it.param3, it.param4)) if rule is not None else (0.0, 0.0, 0.0, 0.0)
    frame = C.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT if it.frame in _RELATIVE else C.MAV_FRAME_GLOBAL_INT
    return replace(it, frame=frame, param1=p[0], param2=p[1], param3=p[2], param4=p[3], z=_f32(it.z))


def _set_mode(v: Parts, p: list[float], out: list[Out]) -> int:
    mode = pack(int(p[1]), int(p[2]))
    if mode == OFFBOARD and v.modes.armed:
        # armed, it needs offboard setpoints, which nobody streams to a stub: PX4's answer then (measured
        # on the rover; disarmed, the quad takes OFFBOARD)
        out.append(v.voice.text(C.MAV_SEVERITY_CRITICAL, "Switching to Offboard is currently not available\t"))
        return C.MAV_RESULT_TEMPORARILY_REJECTED
    return C.MAV_RESULT_ACCEPTED if v.modes.set_mode(mode, out) else C.MAV_RESULT_FAILED


def _mission_start(v: Parts, p: list[float], out: list[Out]) -> int:
    if v.store.count(MISSION) <= 1:
        return C.MAV_RESULT_DENIED
    result = v.modes.mission_start(int(p[0]) + 1, out)  # param1: the first item, PX4-numbered
    if result == C.MAV_RESULT_ACCEPTED and not v.modes.armed:
        result = v.modes.arm(True, False, out)  # measured: PX4 arms on MISSION_START
    return result


@dataclass(frozen=True)
class PX4:
    """PX4 Autopilot: no home in the mission, main/sub custom modes, whole-mission uploads."""

    name: str = "px4"
    autopilot: int = C.MAV_AUTOPILOT_PX4
    narrates: bool = False  # ArduPilot's mission texts are not PX4's (which the stub does not say)
    # PX4 arms in AUTO.MISSION and takes off on its own: ArduCopter's AUTO_OPTIONS bits 0 and 1
    auto_options: int = AUTO_OPTION_ARM | AUTO_OPTION_TAKEOFF
    mission: MissionRules = field(
        default_factory=lambda: MissionRules(
            seq_offset=1,
            partial_writes=False,
            staged=True,
            store=store,
            jump_checks=False,
            received_text=None,
            refused_text="IGN MISSION_ITEM: Invalid item\t",  # PX4 ends its texts with a tab
            clear_while_running=True,
        )
    )

    def modes(self, kind: Kind) -> Mapping[str, int]:
        return _ROLES[kind.name]

    def mode_names(self, kind: Kind) -> Mapping[int, str]:
        return NAMES

    def boot_mode(self, kind: Kind) -> int:
        return AUTO_LOITER

    def boot_streams(self, kind: Kind) -> tuple[str, ...]:
        return ("SYS_STATUS", "GLOBAL_POSITION_INT", "GPS_RAW_INT", "EXTENDED_SYS_STATE", "MISSION_CURRENT")

    def commands(self) -> Mapping[int, Handler]:
        return {
            C.MAV_CMD_DO_SET_MODE: _set_mode,
            C.MAV_CMD_MISSION_START: _mission_start,
            C.MAV_CMD_DO_SET_MISSION_CURRENT: unsupported,
            C.MAV_CMD_DO_SET_SERVO: unsupported,
            C.MAV_CMD_DO_SET_RELAY: unsupported,
        }

    def heartbeat(self, v: Parts) -> mavlink.MAVLink_message:
        mode = v.modes.mode
        base = C.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | (_AUTO_FLAGS if mode >> 16 & 0xFF == 4 else _OTHER_FLAGS)
        if v.modes.armed:
            base |= C.MAV_MODE_FLAG_SAFETY_ARMED
        status = C.MAV_STATE_UNINIT if v.clock.booting else v.system_status()
        return mavlink.MAVLink_heartbeat_message(v.kind.mav_type, self.autopilot, base, mode, status, 3)

    def mission_current(self, v: Parts, echo: int | None = None) -> mavlink.MAVLink_message:
        # MavlinkMissionManager keeps the index it was set to (a DO item's too) until the navigator moves on
        total = v.store.wire_count(MISSION)
        seq = max(0, (self.current_index(v) or 0) - self.mission.seq_offset)
        mission_mode = 1 if v.modes.mode == AUTO_MISSION else 2
        return mavlink.MAVLink_mission_current_message(seq, total, self.mission_state(v), mission_mode)

    def picture_report(self, v: Parts, index: int) -> mavlink.MAVLink_message:
        # PX4's camera_trigger: CAMERA_TRIGGER with its sequence, which counts from 0 (not compared with SITL)
        return mavlink.MAVLink_camera_trigger_message(round((v.clock.sim_t - v.clock.boot_t) * 1e6), index - 1)

    def current_index(self, v: Parts) -> int | None:
        m = v.mission
        return m.set_seq if m.set_seq is not None and not m.running else m.nav_idx

    def mission_state(self, v: Parts) -> int:
        # measured: a mission moved to item 2 (MISSION_SET_CURRENT) but not run reads NOT_STARTED
        m = v.mission
        if v.store.count(MISSION) <= 1:
            return C.MISSION_STATE_NO_MISSION
        if m.complete:
            return C.MISSION_STATE_COMPLETE
        in_mission = m.running and v.modes.mode == AUTO_MISSION
        if in_mission and not m.paused:
            return C.MISSION_STATE_ACTIVE
        paused = m.paused if in_mission else m.nav_idx is not None
        return C.MISSION_STATE_PAUSED if paused and m.reached else C.MISSION_STATE_NOT_STARTED


PX4_FIRMWARE = PX4()
