"""ArduCopter: MAV_TYPE_QUADROTOR, takeoff first and landing last."""

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from vehicles.kinds.base import COMMON_COMMANDS, DEFAULT_SERVICES, ArduKind

# the MAV_TYPEs a heartbeat gives a multirotor (ArduCopter flies them all)
MULTIROTOR_TYPES = frozenset(
    {
        mavlink.MAV_TYPE_QUADROTOR,
        mavlink.MAV_TYPE_COAXIAL,
        mavlink.MAV_TYPE_HELICOPTER,
        mavlink.MAV_TYPE_HEXAROTOR,
        mavlink.MAV_TYPE_OCTOROTOR,
        mavlink.MAV_TYPE_TRICOPTER,
        mavlink.MAV_TYPE_DODECAROTOR,
        mavlink.MAV_TYPE_DECAROTOR,
    }
)

COPTER = ArduKind(
    name="copter",
    mav_type=mavlink.MAV_TYPE_QUADROTOR,
    executes=COMMON_COMMANDS | {mavlink.MAV_CMD_NAV_TAKEOFF, mavlink.MAV_CMD_NAV_LAND},
    flies=True,
    cruise_altitude=30.0,
    services=DEFAULT_SERVICES,
)
