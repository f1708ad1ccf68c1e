"""ArduRover 4.7 as the stub plays it: modes, arming before a position, HOLD failsafe, the end of a mission."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from sitl_stub.kinds.base import WP_LIKE, Kind
from sitl_stub.kinematics import horizontal_distance
from sitl_stub.params import ROVER as ROVER_PARAMS
from sitl_stub.params import Param

if TYPE_CHECKING:
    from sitl_stub.body import Body
    from sitl_stub.item import Item
    from sitl_stub.wire import Out

C = mavlink

ROVER_MODES = {
    "MANUAL": 0,
    "ACRO": 1,
    "STEERING": 3,
    "HOLD": 4,
    "LOITER": 5,
    "AUTO": 10,
    "RTL": 11,
    "SMART_RTL": 12,
    "GUIDED": 15,
}
ROVER_INITIALISING = 16  # the mode a rover's heartbeat shows while it boots


@dataclass(frozen=True)
class Rover(Kind):  # subclassed: a frozen dataclass does not match the plain protocol attributes structurally
    """A ground rover (MAV_TYPE_GROUND_ROVER) on ArduRover's rules."""

    name: str = "rover"
    mav_type: int = C.MAV_TYPE_GROUND_ROVER
    flies: bool = False
    default_speed: float = 4.0
    drain: float = 100.0 / 3600.0
    modes: dict[str, int] = field(default_factory=lambda: dict(ROVER_MODES))
    needs_position: frozenset[str] = frozenset({"AUTO", "GUIDED", "RTL", "SMART_RTL", "LOITER"})
    nav_supported: frozenset[int] = frozenset(
        {
            C.MAV_CMD_NAV_WAYPOINT,
            C.MAV_CMD_NAV_LOITER_UNLIM,
            C.MAV_CMD_NAV_LOITER_TIME,
            C.MAV_CMD_NAV_LOITER_TURNS,
            C.MAV_CMD_NAV_RETURN_TO_LAUNCH,
            C.MAV_CMD_NAV_DELAY,
        }
    )
    do_known: frozenset[int] = frozenset(
        {
            C.MAV_CMD_CONDITION_DELAY,
            C.MAV_CMD_CONDITION_DISTANCE,
            C.MAV_CMD_DO_CHANGE_SPEED,
            C.MAV_CMD_DO_SET_HOME,
            C.MAV_CMD_DO_SET_ROI,
            C.MAV_CMD_DO_SET_REVERSE,
            C.MAV_CMD_DO_FENCE_ENABLE,
            C.MAV_CMD_DO_GUIDED_LIMITS,
            C.MAV_CMD_DO_AUX_FUNCTION,
        }
    )
    failsafe_mode: str = "HOLD"
    boot_streams: bool = True  # Rover's SR0_* default to 1 Hz (measured)
    booting_mode: int | None = ROVER_INITIALISING
    booting_status: int = C.MAV_STATE_CALIBRATING
    arm_text: str = "Throttle armed"
    disarm_text: str = "Throttle disarmed"
    prearm_text: str | None = None
    auto_disarms: bool = False
    start_arms_auto: bool = False
    disarms_at_end: bool = False
    end_text: str | None = "Mission Complete"  # and it stays in AUTO, stopped
    rewinds_on_disarm: bool = False
    params: tuple[Param, ...] = ROVER_PARAMS

    def hold_seconds(self, p1: float) -> float:
        return 0.0 if p1 >= 32768 else p1  # read as int16: 65535 is no delay

    def system_status(self, *, armed: bool, ready: bool, mode: str) -> int:
        # an armed rover with no position is in EKF failsafe; HOLD is standby; any other mode active
        if armed and not ready:
            return C.MAV_STATE_CRITICAL
        return C.MAV_STATE_STANDBY if mode == "HOLD" else C.MAV_STATE_ACTIVE

    def mode_refused(self, name: str) -> str:
        return "Flight mode change failed"  # measured: no reason given

    def auto_refused(
        self, *, armed: bool, landed: bool, has_mission: bool, starts_with_takeoff: bool
    ) -> list[tuple[int, str]] | None:
        if not has_mission:
            return [
                (C.MAV_SEVERITY_NOTICE, "No Mission. Can't set AUTO."),
                (C.MAV_SEVERITY_WARNING, self.mode_refused("AUTO")),
            ]
        return None

    def arm_refused(self, mode: str, *, ready: bool, has_mission: bool, auto_options: int) -> str | None:
        if not ready and mode in self.needs_position:
            return "AHRS: not using configured AHRS type"  # Rover's words for it (measured, in AUTO)
        return None

    def auto_armed_on_arming(self, mode: str, auto_options: int) -> bool:
        return False

    def auto_armed_in_auto(self, landed: bool) -> bool:
        return True  # no throttle to raise: armed in AUTO, it drives

    def rtl(self, body: Body, h: float, out: list[Out], land: Callable[[float, list[Out]], bool]) -> bool:
        if horizontal_distance(body.pos, body.home) > 0.01:
            body.goto(replace(body.home, alt=0.0), h)
            return True
        return False

    def arrived_text(self, it: Item, seq: int) -> str | None:
        if it.command not in WP_LIKE:
            return None
        hold = 0.0 if it.command == C.MAV_CMD_NAV_LOITER_UNLIM else self.hold_seconds(it.param1)
        return f"Reached waypoint #{seq}" + (f". Loiter for {int(hold)} seconds" if hold > 0 else "")

    def done_texts(self, command: int, seq: int) -> list[tuple[int, str]]:
        return [(C.MAV_SEVERITY_WARNING, "Finished active loiter")] if command == C.MAV_CMD_NAV_LOITER_TIME else []

    def speed_text(self, speed: float) -> str | None:
        return f"speed: {speed:.1f} m/s"

    def sensors(self) -> int:
        return 0

    def heartbeat_flags(self) -> int:
        return 0


ROVER = Rover()
