"""Checks of a mission file that need what the vehicles layer knows: the firmware's flight modes and
the MAVLink commands each kind executes. The loader runs them (`load_mission(..., checks=CHECKS)`),
so a `FLYAWAY` reaction or an unknown command is an invalid file at `gcs plan` (exit 2, with its
line), not a failed dry run or a refused mode in flight.
"""

from __future__ import annotations

from collections.abc import Iterator

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from missions.model import Mission
from vehicles.firmware.ardupilot import MODES
from vehicles.firmware.px4 import PX4_FIRMWARE
from vehicles.items import MissionItem
from vehicles.kinds import kind_of

# The generic reaction to an unidentified event stops the vehicle, or brings it back, with nobody on
# the sticks: ArduPilot modes that hold position or return on their own (ACRO, STABILIZE, MANUAL
# need a pilot; AUTO and GUIDED carry on with what they were doing).
REACTION_MODES: dict[str, frozenset[str]] = {
    "copter": frozenset({"BRAKE", "LOITER", "POSHOLD", "RTL", "SMART_RTL", "LAND"}),
    "rover": frozenset({"HOLD", "LOITER", "RTL", "SMART_RTL"}),
}


def reaction_problems(mission: Mission) -> Iterator[tuple[str, str]]:
    """A reaction mode per kind that the kind's firmware does not have, or that needs a pilot."""
    for kind, mode in mission.reactions.items():
        allowed = REACTION_MODES.get(kind)
        if allowed is None or mode in allowed:
            continue
        known = set(MODES.get(kind, {}).values())
        why = (
            f"{mode} is an ArduPilot {kind} mode, but not one that stops or brings the vehicle back on its own"
            if mode in known
            else f"ArduPilot {kind} has no mode {mode}"
        )
        yield f"reactions.{kind}", f"{why}; expected one of {', '.join(sorted(allowed))}"


def command_problems(mission: Mission) -> Iterator[tuple[str, str]]:
    """A `commands:` entry naming no MAVLink command, or one a vehicle offering the service cannot execute."""
    for service, c in mission.commands.items():
        name = c.command if c.command.startswith("MAV_CMD_") else f"MAV_CMD_{c.command}"
        number = getattr(mavlink, name, None)
        path = f"commands.{service}.command"
        if not isinstance(number, int) or name.startswith("MAV_CMD_ENUM_END"):
            yield path, f"unknown MAVLink command {c.command!r} (a MAV_CMD name, e.g. DO_SET_RELAY)"
            continue
        px4 = sorted(n for n, v in mission.vehicles.items() if service in v.services and v.firmware == "px4")
        why = PX4_FIRMWARE.refusal(MissionItem(seq=1, command=number, frame=mavlink.MAV_FRAME_MISSION))
        if px4 and why is not None:
            yield path, f"{why}, and {', '.join(px4)} (firmware: px4) offer '{service}'"
            continue
        kinds = sorted({v.kind for v in mission.vehicles.values() if service in v.services})
        refused = [k for k in kinds if not kind_of(k).can_execute(number)]
        if refused:
            yield (
                path,
                (
                    f"{name} is not among the commands a {' or '.join(refused)} executes in a mission "
                    f"(vehicles.kinds), and a vehicle offering '{service}' is one"
                ),
            )


def px4_service_problems(mission: Mission) -> Iterator[tuple[str, str]]:
    """A service of a `firmware: px4` vehicle whose default command PX4 has not (a relay), with no `commands:`."""
    for name, v in mission.vehicles.items():
        if v.firmware != "px4":
            continue
        defaults = kind_of(v.kind).services
        for s in v.services:
            action = defaults.get(s)
            if action is None or s in mission.commands:
                continue
            why = PX4_FIRMWARE.refusal(MissionItem(seq=1, command=action.command, frame=mavlink.MAV_FRAME_MISSION))
            if why is not None:
                yield (
                    f"vehicles.{name}.services.{s}",
                    (
                        f"{why}, and '{s}' would use it by default: give '{s}' a "
                        "PX4 command in `commands:` (e.g. DO_SET_ACTUATOR)"
                    ),
                )


CHECKS = (reaction_problems, command_problems, px4_service_problems)
