"""ArduCopter 4.7 as the stub plays it: modes, arming rules, take-off without a throttle, landing, RTL."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from sitl_stub.kinds.base import WP_LIKE, Kind
from sitl_stub.kinematics import horizontal_distance
from sitl_stub.params import COPTER as COPTER_PARAMS
from sitl_stub.params import Param

if TYPE_CHECKING:
    from sitl_stub.body import Body
    from sitl_stub.item import Item
    from sitl_stub.wire import Out

C = mavlink

COPTER_MODES = {
    "STABILIZE": 0,
    "ALT_HOLD": 2,
    "AUTO": 3,
    "GUIDED": 4,
    "LOITER": 5,
    "RTL": 6,
    "LAND": 9,
    "POSHOLD": 16,
    "BRAKE": 17,
}
NOT_ARMABLE = frozenset({"RTL", "LAND"})  # and AUTO, unless AUTO_OPTIONS bit 0
AUTO_OPTION_ARM, AUTO_OPTION_TAKEOFF = 1, 2  # AUTO_OPTIONS bits 0 and 1
RTL_ALT_M = 15.0


@dataclass(frozen=True)
class Copter(Kind):  # subclassed: a frozen dataclass does not match the plain protocol attributes structurally
    """A multicopter (MAV_TYPE_QUADROTOR) on ArduCopter's rules."""

    name: str = "copter"
    mav_type: int = C.MAV_TYPE_QUADROTOR
    flies: bool = True
    default_speed: float = 10.0
    drain: float = 100.0 / 1200.0
    modes: dict[str, int] = field(default_factory=lambda: dict(COPTER_MODES))
    needs_position: frozenset[str] = frozenset({"AUTO", "GUIDED", "LOITER", "RTL", "POSHOLD", "BRAKE"})
    nav_supported: frozenset[int] = frozenset(
        {
            C.MAV_CMD_NAV_TAKEOFF,
            C.MAV_CMD_NAV_WAYPOINT,
            C.MAV_CMD_NAV_SPLINE_WAYPOINT,
            C.MAV_CMD_NAV_LOITER_UNLIM,
            C.MAV_CMD_NAV_LOITER_TIME,
            C.MAV_CMD_NAV_LOITER_TURNS,
            C.MAV_CMD_NAV_LAND,
            C.MAV_CMD_NAV_RETURN_TO_LAUNCH,
            C.MAV_CMD_NAV_DELAY,
        }
    )
    do_known: frozenset[int] = frozenset(
        {
            C.MAV_CMD_CONDITION_DELAY,
            C.MAV_CMD_CONDITION_DISTANCE,
            C.MAV_CMD_CONDITION_YAW,
            C.MAV_CMD_DO_CHANGE_SPEED,
            C.MAV_CMD_DO_SET_HOME,
            C.MAV_CMD_DO_SET_ROI,
            C.MAV_CMD_DO_SET_ROI_LOCATION,
            C.MAV_CMD_DO_SET_ROI_NONE,
            C.MAV_CMD_DO_MOUNT_CONTROL,
            C.MAV_CMD_DO_GUIDED_LIMITS,
            C.MAV_CMD_DO_FENCE_ENABLE,
            C.MAV_CMD_DO_WINCH,
            C.MAV_CMD_DO_SPRAYER,
            C.MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW,
            C.MAV_CMD_DO_LAND_START,
            C.MAV_CMD_DO_RETURN_PATH_START,
            C.MAV_CMD_DO_AUX_FUNCTION,
        }
    )
    failsafe_mode: str = "LAND"
    boot_streams: bool = False  # SITL's SR0_* are 0: nothing but the heartbeat until a GCS asks
    booting_mode: int | None = None
    booting_status: int = C.MAV_STATE_BOOT
    arm_text: str = "Arming motors"
    disarm_text: str = "Disarming motors"
    prearm_text: str | None = "PreArm: Need Position Estimate"
    auto_disarms: bool = True
    start_arms_auto: bool = True  # it takes off without the pilot's throttle
    disarms_at_end: bool = True  # landed at the end: safe to disarm (no text otherwise; it hovers)
    end_text: str | None = None
    # measured after a final NAV_LAND: MISSION_CURRENT seq 1, ACTIVE, no MISSION_ITEM_REACHED for the landing
    rewinds_on_disarm: bool = True
    params: tuple[Param, ...] = COPTER_PARAMS

    def hold_seconds(self, p1: float) -> float:
        return p1  # read as uint16

    def system_status(self, *, armed: bool, ready: bool, mode: str) -> int:
        return C.MAV_STATE_ACTIVE if armed else C.MAV_STATE_STANDBY

    def mode_refused(self, name: str) -> str:
        return f"Mode change to {name} failed: requires position"

    def auto_refused(
        self, *, armed: bool, landed: bool, has_mission: bool, starts_with_takeoff: bool
    ) -> list[tuple[int, str]] | None:
        if armed and landed and not starts_with_takeoff:
            return [(C.MAV_SEVERITY_CRITICAL, "Auto: Missing Takeoff Cmd")]
        return None  # AUTO with no mission is taken (measured); nothing runs

    def arm_refused(self, mode: str, *, ready: bool, has_mission: bool, auto_options: int) -> str | None:
        if not ready and mode in self.needs_position:
            return "Need Position Estimate"
        if mode == "AUTO" and not has_mission:
            return "Mode requires mission"
        if mode in NOT_ARMABLE or (mode == "AUTO" and not auto_options & AUTO_OPTION_ARM):
            return f"{mode} mode not armable"
        return None

    def auto_armed_on_arming(self, mode: str, auto_options: int) -> bool:
        return mode == "AUTO" and bool(auto_options & AUTO_OPTION_TAKEOFF)  # no throttle to raise

    def auto_armed_in_auto(self, landed: bool) -> bool:
        return not landed

    def rtl(self, body: Body, h: float, out: list[Out], land: Callable[[float, list[Out]], bool]) -> bool:
        alt = max(body.pos.alt, RTL_ALT_M)
        if horizontal_distance(body.pos, body.home) > 0.01:
            if body.pos.alt < alt - 0.01:
                body.goto(replace(body.pos, alt=alt), h)
            else:
                body.goto(replace(body.home, alt=alt), h)
            return True
        return land(h, out)

    def arrived_text(self, it: Item, seq: int) -> str | None:
        return None

    def done_texts(self, command: int, seq: int) -> list[tuple[int, str]]:
        return [(C.MAV_SEVERITY_INFO, f"Reached command #{seq}")] if command in WP_LIKE else []

    def speed_text(self, speed: float) -> str | None:
        return None

    def sensors(self) -> int:
        return C.MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE

    def heartbeat_flags(self) -> int:
        return C.MAV_MODE_FLAG_STABILIZE_ENABLED


COPTER = Copter()
