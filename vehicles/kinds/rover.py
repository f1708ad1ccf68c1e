"""ArduRover: MAV_TYPE_GROUND_ROVER, no takeoff or landing."""

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from vehicles.kinds.base import COMMON_COMMANDS, DEFAULT_SERVICES, ArduKind

ROVER = ArduKind(
    name="rover",
    mav_type=mavlink.MAV_TYPE_GROUND_ROVER,
    executes=COMMON_COMMANDS,
    flies=False,
    cruise_altitude=0.0,
    services=DEFAULT_SERVICES,
)
