"""The autopilot's telemetry encoders: what a vehicle's parts read as on the wire.

HEARTBEAT and MISSION_CURRENT are the firmware's (`sitl_stub.firmware`); the rest read the same on both.
Which messages go out and when is `streams`.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from sitl_stub.parts import Parts
from sitl_stub.wire import clamp_int, finite

if TYPE_CHECKING:
    from sitl_stub.firmware.base import Firmware

C = mavlink


def sys_status(v: Parts) -> mavlink.MAVLink_message:
    s = C
    present = (
        s.MAV_SYS_STATUS_SENSOR_3D_GYRO
        | s.MAV_SYS_STATUS_SENSOR_3D_ACCEL
        | s.MAV_SYS_STATUS_SENSOR_3D_MAG
        | s.MAV_SYS_STATUS_SENSOR_GPS
        | s.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS
        | s.MAV_SYS_STATUS_SENSOR_BATTERY
        | s.MAV_SYS_STATUS_AHRS
        | s.MAV_SYS_STATUS_PREARM_CHECK
        | v.kind.sensors()
    )
    health = present
    if not v.clock.ready:
        health &= ~(s.MAV_SYS_STATUS_SENSOR_GPS | s.MAV_SYS_STATUS_PREARM_CHECK | s.MAV_SYS_STATUS_AHRS)
    if v.battery.level <= 10.0:
        health &= ~s.MAV_SYS_STATUS_SENSOR_BATTERY
    volts = 14.0 + 2.8 * v.battery.level / 100.0
    amps = 15.0 if v.modes.armed and not v.body.landed else 1.0 if v.modes.armed else 0.3
    return mavlink.MAVLink_sys_status_message(
        present,
        present,
        health,
        200,
        round(volts * 1000),
        round(amps * 100),
        -1 if v.faults.battery_unreported else round(v.battery.level),
        0,
        0,
        0,
        0,
        0,
        0,
        0,
        0,
        0,
    )


def global_position(v: Parts) -> mavlink.MAVLink_message:
    vn, ve, vd = v.body.vel
    return mavlink.MAVLink_global_position_int_message(
        v.clock.boot_ms(),
        clamp_int(v.body.pos.lat * 1e7),
        clamp_int(v.body.pos.lon * 1e7),
        clamp_int((v.body.pos.alt + v.body.home_amsl) * 1000),
        clamp_int(v.body.pos.alt * 1000),
        clamp_int(vn * 100, 16),
        clamp_int(ve * 100, 16),
        clamp_int(vd * 100, 16),
        round(finite(v.body.heading) * 100) % 36000,
    )


def gps_raw(v: Parts) -> mavlink.MAVLink_message:
    fix = C.GPS_FIX_TYPE_3D_FIX if v.clock.ready else C.GPS_FIX_TYPE_NO_FIX
    speed = math.hypot(v.body.vel[0], v.body.vel[1])
    return mavlink.MAVLink_gps_raw_int_message(
        round(v.clock.sim_t * 1e6),
        fix,
        clamp_int(v.body.pos.lat * 1e7),
        clamp_int(v.body.pos.lon * 1e7),
        clamp_int((v.body.pos.alt + v.body.home_amsl) * 1000),
        121,
        200,
        min(65534, round(speed * 100)),
        round(finite(v.body.heading) * 100) % 36000,
        10 if v.clock.ready else 0,
    )


def home_position(v: Parts) -> mavlink.MAVLink_message:
    return mavlink.MAVLink_home_position_message(
        round(v.body.home.lat * 1e7),
        round(v.body.home.lon * 1e7),
        round(v.body.home_amsl * 1000),
        0.0,
        0.0,
        0.0,
        [1.0, 0.0, 0.0, 0.0],
        0.0,
        0.0,
        0.0,
        0,
    )


def gps_global_origin(v: Parts) -> mavlink.MAVLink_message:
    return mavlink.MAVLink_gps_global_origin_message(
        round(v.body.home.lat * 1e7),
        round(v.body.home.lon * 1e7),
        round(v.body.home_amsl * 1000),
        round(v.clock.sim_t * 1e6),
    )


def extended_sys_state(v: Parts) -> mavlink.MAVLink_message:
    landed = C.MAV_LANDED_STATE_ON_GROUND if v.body.landed else C.MAV_LANDED_STATE_IN_AIR
    return mavlink.MAVLink_extended_sys_state_message(C.MAV_VTOL_STATE_UNDEFINED, landed)


def autopilot_version(v: Parts) -> mavlink.MAVLink_message:
    caps = (
        C.MAV_PROTOCOL_CAPABILITY_MISSION_INT
        | C.MAV_PROTOCOL_CAPABILITY_MISSION_FLOAT
        | C.MAV_PROTOCOL_CAPABILITY_COMMAND_INT
        | C.MAV_PROTOCOL_CAPABILITY_MAVLINK2
        | C.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_GLOBAL_INT
        | C.MAV_PROTOCOL_CAPABILITY_MISSION_FENCE
        | C.MAV_PROTOCOL_CAPABILITY_MISSION_RALLY
    )
    version = (4 << 24) | (5 << 16) | (0 << 8) | 255  # 4.5.0 official
    return mavlink.MAVLink_autopilot_version_message(
        caps, version, 0, 0, 0, [0] * 8, [0] * 8, [0] * 8, 0, 0, 0x5354554200000000 | v.sysid, [0] * 18
    )


_BUILDERS = {
    C.MAVLINK_MSG_ID_SYS_STATUS: sys_status,
    C.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: global_position,
    C.MAVLINK_MSG_ID_HOME_POSITION: home_position,
    C.MAVLINK_MSG_ID_EXTENDED_SYS_STATE: extended_sys_state,
    C.MAVLINK_MSG_ID_AUTOPILOT_VERSION: autopilot_version,
    C.MAVLINK_MSG_ID_GPS_RAW_INT: gps_raw,
}


def message_by_id(v: Parts, firmware: Firmware, msg_id: int) -> mavlink.MAVLink_message | None:
    """The message `msg_id` as the vehicle would send it now, None if it has no such message."""
    if msg_id == C.MAVLINK_MSG_ID_HEARTBEAT:
        return firmware.heartbeat(v)
    if msg_id == C.MAVLINK_MSG_ID_MISSION_CURRENT:
        return firmware.mission_current(v)
    b = _BUILDERS.get(msg_id)
    return b(v) if b is not None else None
