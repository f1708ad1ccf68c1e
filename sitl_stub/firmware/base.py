"""What a firmware changes on the wire, behind one small protocol: heartbeat, mode numbers, mission
numbering and storage, and the commands it answers otherwise. The vehicle's behaviour (a kind's
rules, the mission executor) is the same under both."""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import TYPE_CHECKING, Protocol

if TYPE_CHECKING:
    from pymavlink.dialects.v20 import ardupilotmega as mavlink

    from sitl_stub.kinds.base import Kind
    from sitl_stub.mission_protocol import MissionRules
    from sitl_stub.parts import Parts
    from sitl_stub.wire import Out

# a COMMAND_LONG/INT handler: (the vehicle's parts, param1..7, what to send after the ACK) -> MAV_RESULT
Handler = Callable[["Parts", list[float], list["Out"]], int]


class Firmware(Protocol):
    """One autopilot firmware as a GCS sees it (read-only attributes: firmwares are frozen values)."""

    # ardupilot | px4
    @property
    def name(self) -> str: ...
    # HEARTBEAT autopilot (MAV_AUTOPILOT_*)
    @property
    def autopilot(self) -> int: ...
    # how its mission protocol numbers, stores and refuses items
    @property
    def mission(self) -> MissionRules: ...
    # says how the mission goes in ArduPilot's words ("Mission: 3 WP", "Reached command #3")
    @property
    def narrates(self) -> bool: ...
    # ArduCopter's AUTO_OPTIONS its copters boot with (PX4: arm and take off in AUTO)
    @property
    def auto_options(self) -> int: ...

    def modes(self, kind: Kind) -> Mapping[str, int]:
        """custom_mode of each mode the vehicle's rules name (AUTO, LOITER, RTL, …), and its own names."""
        ...

    def mode_names(self, kind: Kind) -> Mapping[int, str]:
        """The firmware's own name of each custom_mode it has."""
        ...

    def boot_mode(self, kind: Kind) -> int:
        """The custom_mode it boots in."""
        ...

    def boot_streams(self, kind: Kind) -> tuple[str, ...]:
        """The messages it streams once booted, unasked."""
        ...

    def commands(self) -> Mapping[int, Handler]:
        """Commands it answers otherwise than the common table (`dispatch.COMMANDS`)."""
        ...

    def heartbeat(self, v: Parts) -> mavlink.MAVLink_message:
        """HEARTBEAT as it fills it."""
        ...

    def mission_current(self, v: Parts, echo: int | None = None) -> mavlink.MAVLink_message:
        """MISSION_CURRENT as it fills it (`echo`: the seq a MISSION_SET_CURRENT asked for)."""
        ...

    def picture_report(self, v: Parts, index: int) -> mavlink.MAVLink_message:
        """What the autopilot says of its camera's `index`-th picture (1-based), taken where `v` is now."""
        ...

    def current_index(self, v: Parts) -> int | None:
        """The item it calls current (internal numbering), None before any."""
        ...

    def mission_state(self, v: Parts) -> int:
        """MISSION_STATE_* as its MISSION_CURRENT says it."""
        ...
