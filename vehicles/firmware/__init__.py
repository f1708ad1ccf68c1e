"""Autopilot firmwares behind one small protocol, picked per vehicle from its HEARTBEAT."""

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from vehicles.firmware.ardupilot import ARDUPILOT, ArduPilot
from vehicles.firmware.base import GENERIC, Firmware, Generic, StartStep, differences, holds

_BY_AUTOPILOT: dict[int, Firmware] = {mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA: ARDUPILOT}


def firmware_of(autopilot: int) -> Firmware:
    """The firmware a HEARTBEAT's `autopilot` field names (the MAVLink spec's generic one if unknown)."""
    return _BY_AUTOPILOT.get(autopilot, GENERIC)


__all__ = [
    "ARDUPILOT",
    "GENERIC",
    "ArduPilot",
    "Firmware",
    "Generic",
    "StartStep",
    "differences",
    "firmware_of",
    "holds",
]
