"""ArduCopter: MAV_TYPE_QUADROTOR, takeoff first and landing last."""

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from vehicles.kinds.base import COMMON_COMMANDS, DEFAULT_SERVICES, ArduKind

COPTER = ArduKind(
    name="copter",
    mav_type=mavlink.MAV_TYPE_QUADROTOR,
    executes=COMMON_COMMANDS | {mavlink.MAV_CMD_NAV_TAKEOFF, mavlink.MAV_CMD_NAV_LAND},
    flies=True,
    cruise_altitude=30.0,
    services=DEFAULT_SERVICES,
)
