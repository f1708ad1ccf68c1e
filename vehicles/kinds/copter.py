"""ArduCopter: MAV_TYPE_QUADROTOR, its mode numbers, takeoff first, BRAKE as the generic reaction."""

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from vehicles.kinds.base import COMMON_COMMANDS, DEFAULT_SERVICES, ArduKind

COPTER = ArduKind(
    name="copter",
    mav_type=mavlink.MAV_TYPE_QUADROTOR,
    modes={"STABILIZE": 0, "AUTO": 3, "GUIDED": 4, "LOITER": 5, "RTL": 6, "LAND": 9, "BRAKE": 17},
    executes=COMMON_COMMANDS | {mavlink.MAV_CMD_NAV_TAKEOFF, mavlink.MAV_CMD_NAV_LAND},
    flies=True,
    cruise_altitude=30.0,
    reaction="BRAKE",
    services=DEFAULT_SERVICES,
)
