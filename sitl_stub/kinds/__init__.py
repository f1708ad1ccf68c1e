"""The kinds of stub vehicle, behind one protocol (`Kind`)."""

from sitl_stub.kinds.base import Kind
from sitl_stub.kinds.copter import COPTER, COPTER_MODES
from sitl_stub.kinds.rover import ROVER, ROVER_INITIALISING, ROVER_MODES

KINDS: dict[str, Kind] = {"copter": COPTER, "rover": ROVER}

__all__ = ["COPTER", "COPTER_MODES", "KINDS", "ROVER", "ROVER_INITIALISING", "ROVER_MODES", "Kind"]
