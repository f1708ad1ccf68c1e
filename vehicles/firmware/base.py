"""What a GCS must know of an autopilot's firmware, behind one small protocol, one file per firmware.

The link picks a vehicle's firmware from its HEARTBEAT (`autopilot`) and asks it how to put an item
on the wire, what the vehicle keeps of it (for verify), which modes it has and how it starts a mission.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Protocol

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from vehicles.items import MissionItem, wire_differences


@dataclass(frozen=True, kw_only=True)
class StartStep:
    """One step of starting a mission: a mode change, arming, or MAV_CMD_MISSION_START."""

    action: str  # "mode" | "arm" | "mission_start"
    mode: str | None = None

    def __str__(self) -> str:
        return f"mode {self.mode}" if self.action == "mode" else self.action.replace("_", " ")


def mode(name: str) -> StartStep:
    return StartStep(action="mode", mode=name)


ARM = StartStep(action="arm")
MISSION_START = StartStep(action="mission_start")


# UNINIT is not among them: it means "unknown", and MAVSDK's vehicle side never says more
BOOTING = frozenset({mavlink.MAV_STATE_BOOT, mavlink.MAV_STATE_CALIBRATING})


def custom_mode_params(custom_mode: int) -> tuple[float, float, float]:
    """MAV_CMD_DO_SET_MODE's params for a firmware whose custom_mode is one number (param2)."""
    return (float(mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED), float(custom_mode), 0.0)


# What the monitor needs, in Hz of the vehicle's own time: ArduPilot streams nothing but its heartbeat
# to a GCS that asks for nothing (SITL's SR0_* are 0), and a stub or PX4 honours the same request.
STREAMS: Mapping[int, float] = {
    mavlink.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: 4.0,
    mavlink.MAVLINK_MSG_ID_SYS_STATUS: 1.0,
    mavlink.MAVLINK_MSG_ID_MISSION_CURRENT: 1.0,
    mavlink.MAVLINK_MSG_ID_GPS_RAW_INT: 1.0,
    mavlink.MAVLINK_MSG_ID_HOME_POSITION: 0.2,
}


class Firmware(Protocol):
    """An autopilot firmware as the GCS sees it (read-only attributes: firmwares are frozen values)."""

    @property
    def name(self) -> str: ...
    # the vehicle keeps its home in mission item 0, whatever was uploaded there
    @property
    def home_at_item0(self) -> bool: ...
    # the plan's first items the vehicle is not sent (PX4: 1, its item 0 is the plan's home): the vehicle's
    # item k is the plan's k + seq_offset; the link translates both ways, so the GCS speaks plan numbers
    @property
    def seq_offset(self) -> int: ...
    # takes MISSION_WRITE_PARTIAL_LIST (else a changed mission goes up whole)
    @property
    def partial_writes(self) -> bool: ...
    # answers MAV_CMD_DO_SET_MISSION_CURRENT (else the current item is set with MISSION_SET_CURRENT at once)
    @property
    def set_current_command(self) -> bool: ...
    # HEARTBEAT system_status values that mean "not ready for a mission yet"
    @property
    def booting_states(self) -> frozenset[int]: ...
    # seconds a refusing MISSION_ACK waits for the STATUSTEXT saying why
    @property
    def reason_wait(self) -> float: ...
    # how its mission protocol's STATUSTEXTs begin (empty: any warning)
    @property
    def mission_reasons(self) -> tuple[str, ...]: ...
    # message id -> Hz to ask for with MAV_CMD_SET_MESSAGE_INTERVAL
    @property
    def streams(self) -> Mapping[int, float]: ...

    def refusal(self, item: MissionItem) -> str | None:
        """Why the firmware would refuse the item whatever its values (a command it has not), else None."""
        ...

    def on_wire(self, item: MissionItem) -> MissionItem:
        """The item as this firmware accepts it (e.g. no NaN where it refuses them)."""
        ...

    def stored(self, item: MissionItem) -> MissionItem:
        """What a download returns once the vehicle holds `on_wire(item)`."""
        ...

    def mode_name(self, kind: str, custom_mode: int) -> str: ...

    def mode_number(self, kind: str, name: str) -> int | None:
        """The custom_mode of a mode by the firmware's name, or by the GCS's (ArduPilot's) name for its role."""
        ...

    def mode_role(self, kind: str, name: str) -> str:
        """What a mode does in the GCS's words (AUTO, LOITER, HOLD, RTL, LAND…): ArduPilot's names."""
        ...

    def set_mode_params(self, custom_mode: int) -> tuple[float, float, float]:
        """param1..3 of MAV_CMD_DO_SET_MODE for a custom_mode."""
        ...

    def start_steps(self, kind: str) -> tuple[StartStep, ...]:
        """How a disarmed vehicle of this kind, holding a verified mission, is made to fly it."""
        ...


def differences(fw: Firmware, want: MissionItem, got: MissionItem) -> list[str]:
    """The fields where `got` (read back) is not what the vehicle keeps of `want`; [] when it holds it."""
    return wire_differences(fw.stored(fw.on_wire(want)), got)


def holds(fw: Firmware, want: Sequence[MissionItem], got: Sequence[MissionItem]) -> bool:
    """Whether a read-back mission `got` holds every item of `want` (item 0 aside where it is home)."""
    return all(
        w.seq < len(got) and not differences(fw, w, got[w.seq]) for w in want if not (fw.home_at_item0 and w.seq == 0)
    )


@dataclass(frozen=True, kw_only=True)
class Generic:
    """A MAVLink autopilot that follows the spec: NaN for "not set", items kept as sent, modes by number."""

    name: str = "generic"
    home_at_item0: bool = False
    seq_offset: int = 0
    partial_writes: bool = True
    set_current_command: bool = True
    booting_states: frozenset[int] = BOOTING
    reason_wait: float = 0.0
    mission_reasons: tuple[str, ...] = ()
    streams: Mapping[int, float] = field(default_factory=lambda: STREAMS)

    def refusal(self, item: MissionItem) -> str | None:
        return None

    def on_wire(self, item: MissionItem) -> MissionItem:
        return item

    def stored(self, item: MissionItem) -> MissionItem:
        return item

    def mode_name(self, kind: str, custom_mode: int) -> str:
        return f"MODE({custom_mode})"

    def mode_number(self, kind: str, name: str) -> int | None:
        return None

    def mode_role(self, kind: str, name: str) -> str:
        return name

    def set_mode_params(self, custom_mode: int) -> tuple[float, float, float]:
        return custom_mode_params(custom_mode)

    def start_steps(self, kind: str) -> tuple[StartStep, ...]:
        return (ARM, MISSION_START)


GENERIC = Generic()
