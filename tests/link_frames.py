"""What the link tests send as a vehicle would: an ArduPilot autopilot's heartbeat."""

from __future__ import annotations

from pymavlink.dialects.v20 import ardupilotmega as mavlink


def heartbeat(mode: int = 0, mav_type: int = mavlink.MAV_TYPE_QUADROTOR) -> mavlink.MAVLink_heartbeat_message:
    """A standby ArduPilot vehicle's heartbeat in custom mode `mode` (a copter unless `mav_type` says)."""
    return mavlink.MAVLink_heartbeat_message(
        mav_type,
        mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA,
        mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
        mode,
        mavlink.MAV_STATE_STANDBY,
        3,
    )
