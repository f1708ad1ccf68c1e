"""What a kind of vehicle is to the simulation: one small protocol, so no code outside `kinds/` asks
"is this a copter?". Every rule here is ArduCopter's or ArduRover's, as measured on 4.7 SITL; a
firmware (`sitl_stub.firmware`) changes only what goes on the wire."""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import TYPE_CHECKING, Protocol

from pymavlink.dialects.v20 import ardupilotmega as mavlink

if TYPE_CHECKING:
    from sitl_stub.body import Body
    from sitl_stub.item import Item
    from sitl_stub.params import Param
    from sitl_stub.wire import Out

# nav commands mode_auto flies as a waypoint: a mission change under one restarts it, and each kind says
# its own words on reaching one
WP_LIKE = frozenset(
    {
        mavlink.MAV_CMD_NAV_WAYPOINT,
        mavlink.MAV_CMD_NAV_SPLINE_WAYPOINT,
        mavlink.MAV_CMD_NAV_LOITER_UNLIM,
        mavlink.MAV_CMD_NAV_LOITER_TIME,
    }
)


class Kind(Protocol):
    """Modes, arming, take-off and landing, failsafe and end of mission of one kind of vehicle."""

    name: str
    mav_type: int
    flies: bool  # leaves the ground: altitude, take-off, landing
    default_speed: float  # WPNAV_SPEED / WP_SPEED, m/s
    drain: float  # battery % per second while moving
    modes: Mapping[str, int]  # ArduPilot's mode numbers, by name
    needs_position: frozenset[str]  # modes that need a position estimate
    nav_supported: frozenset[int]  # nav commands its mode_auto runs
    do_known: frozenset[int]  # DO commands its verify_command knows
    failsafe_mode: str  # where the battery failsafe sends it
    boot_streams: bool  # streams its data groups unasked once booted (Rover's SR0_* are 1 Hz)
    booting_mode: int | None  # the custom_mode its heartbeat shows while it boots (None: its mode)
    booting_status: int  # its heartbeat's system_status while it boots
    arm_text: str
    disarm_text: str
    prearm_text: str | None  # repeated while it cannot arm for want of a position
    auto_disarms: bool  # disarms itself after DISARM_DELAY armed on the ground
    start_arms_auto: bool  # MISSION_START lets it take off without the pilot's throttle (Copter's auto_armed)
    disarms_at_end: bool  # disarms when its mission ends on the ground
    end_text: str | None  # said when its mission ends
    rewinds_on_disarm: bool  # its mission starts again from the first command on disarming
    params: tuple[Param, ...]  # the parameters a GCS can read (params.ParamTable)

    def hold_seconds(self, p1: float) -> float:
        """A waypoint's or loiter's delay as its mode_auto reads param1."""
        ...

    def system_status(self, *, armed: bool, ready: bool, mode: str) -> int:
        """Heartbeat system_status once booted, as its GCS_MAVLINK fills it (`mode`: the rules' name)."""
        ...

    def mode_refused(self, name: str) -> str:
        """What it says when a mode needing a position is refused."""
        ...

    def auto_refused(
        self, *, armed: bool, landed: bool, has_mission: bool, starts_with_takeoff: bool
    ) -> list[tuple[int, str]] | None:
        """Why AUTO is refused now (the texts it says, with severities), None if it is taken."""
        ...

    def arm_refused(self, mode: str, *, ready: bool, has_mission: bool, auto_options: int) -> str | None:
        """Why arming in `mode` is refused (after "Arm: "), None if it may arm."""
        ...

    def auto_armed_on_arming(self, mode: str, auto_options: int) -> bool:
        """Whether arming in `mode` lets the mission move it at once."""
        ...

    def auto_armed_in_auto(self, landed: bool) -> bool:
        """Armed in AUTO: whether the mission may move it now (Copter::update_auto_armed)."""
        ...

    def rtl(self, body: Body, h: float, out: list[Out], land: Callable[[float, list[Out]], bool]) -> bool:
        """One step of RTL (`land`: one step of a landing that disarms on touchdown); True while moving."""
        ...

    def arrived_text(self, it: Item, seq: int) -> str | None:
        """Said on reaching a waypoint (before its hold)."""
        ...

    def done_texts(self, command: int, seq: int) -> list[tuple[int, str]]:
        """Said when a waypoint-like command is done holding."""
        ...

    def speed_text(self, speed: float) -> str | None:
        """Said when a mission's DO_CHANGE_SPEED is run."""
        ...

    def sensors(self) -> int:
        """SYS_STATUS sensors present beyond the common ones."""
        ...

    def heartbeat_flags(self) -> int:
        """base_mode flags beyond custom mode and manual input."""
        ...
