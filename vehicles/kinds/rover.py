"""ArduRover: MAV_TYPE_GROUND_ROVER, its mode numbers; no takeoff or landing, HOLD as the generic reaction."""

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from vehicles.kinds.base import COMMON_COMMANDS, DEFAULT_SERVICES, ArduKind

ROVER = ArduKind(
    name="rover",
    mav_type=mavlink.MAV_TYPE_GROUND_ROVER,
    modes={"MANUAL": 0, "HOLD": 4, "AUTO": 10, "RTL": 11, "GUIDED": 15},
    executes=COMMON_COMMANDS,
    flies=False,
    cruise_altitude=0.0,
    reaction="HOLD",
    services=DEFAULT_SERVICES,
)
