"""The firmwares a stub vehicle can speak, behind one protocol (`Firmware`)."""

from sitl_stub.firmware.ardupilot import ARDUPILOT
from sitl_stub.firmware.base import Firmware, Handler
from sitl_stub.firmware.px4 import PX4_FIRMWARE

FIRMWARES: dict[str, Firmware] = {"ardupilot": ARDUPILOT, "px4": PX4_FIRMWARE}

__all__ = ["ARDUPILOT", "FIRMWARES", "PX4_FIRMWARE", "Firmware", "Handler"]
