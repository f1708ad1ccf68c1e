"""Autopilot firmwares behind one small protocol, picked per vehicle from its HEARTBEAT."""

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from vehicles.firmware.ardupilot import ARDUPILOT, ArduPilot
from vehicles.firmware.base import GENERIC, Firmware, Generic, StartStep, differences, holds
from vehicles.firmware.px4 import PX4, PX4_FIRMWARE

_BY_AUTOPILOT: dict[int, Firmware] = {
    mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA: ARDUPILOT,
    mavlink.MAV_AUTOPILOT_PX4: PX4_FIRMWARE,
}
# the names a mission file's `firmware:` key takes, and the HEARTBEAT autopilot each means
BY_NAME: dict[str, int] = {"ardupilot": mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA, "px4": mavlink.MAV_AUTOPILOT_PX4}


def stated_mismatch(stated: str | None, autopilot: int) -> str | None:
    """Why a vehicle's HEARTBEAT `autopilot` is not the firmware its mission file states; None if it agrees."""
    if stated is None or BY_NAME.get(stated) == autopilot:
        return None
    heard = firmware_of(autopilot).name if autopilot in _BY_AUTOPILOT else f"autopilot {autopilot}"
    return (
        f"the mission file says firmware {stated}, its HEARTBEAT says {heard} (MAV_AUTOPILOT {autopilot}): "
        "fix the file's `firmware:` or the link"
    )


def firmware_of(autopilot: int) -> Firmware:
    """The firmware a HEARTBEAT's `autopilot` field names (the MAVLink spec's generic one if unknown)."""
    return _BY_AUTOPILOT.get(autopilot, GENERIC)


__all__ = [
    "ARDUPILOT",
    "BY_NAME",
    "GENERIC",
    "PX4",
    "PX4_FIRMWARE",
    "ArduPilot",
    "Firmware",
    "Generic",
    "StartStep",
    "differences",
    "firmware_of",
    "holds",
    "stated_mismatch",
]
