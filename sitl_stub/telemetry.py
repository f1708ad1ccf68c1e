"""The autopilot's telemetry: message encoders (what a vehicle's state reads as on the wire) and the
stream scheduler (which messages go out, how often, in the vehicle's simulated time).

HEARTBEAT and MISSION_CURRENT are the firmware's (`sitl_stub.firmware`); the rest read the same on both.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from sitl_stub import payloads
from sitl_stub.wire import clamp_int, finite

if TYPE_CHECKING:
    from sitl_stub.vehicle import Out, SimVehicle

C = mavlink

MIN_WALL_PERIOD_S = 0.05  # stream rates scale with speedup up to 20 Hz wall per stream

STREAM_IDS = {
    "HEARTBEAT": C.MAVLINK_MSG_ID_HEARTBEAT,
    "SYS_STATUS": C.MAVLINK_MSG_ID_SYS_STATUS,
    "GLOBAL_POSITION_INT": C.MAVLINK_MSG_ID_GLOBAL_POSITION_INT,
    "MISSION_CURRENT": C.MAVLINK_MSG_ID_MISSION_CURRENT,
    "EXTENDED_SYS_STATE": C.MAVLINK_MSG_ID_EXTENDED_SYS_STATE,
    "HOME_POSITION": C.MAVLINK_MSG_ID_HOME_POSITION,
    "GPS_RAW_INT": C.MAVLINK_MSG_ID_GPS_RAW_INT,
}
STREAMABLE = {v: k for k, v in STREAM_IDS.items() if k != "HEARTBEAT"}
# SET_MESSAGE_INTERVAL 0 asks for the default rate
DEFAULT_PERIODS = {
    "SYS_STATUS": 1.0,
    "GLOBAL_POSITION_INT": 0.25,
    "MISSION_CURRENT": 1.0,
    "EXTENDED_SYS_STATE": 1.0,
    "HOME_POSITION": 5.0,
    "GPS_RAW_INT": 1.0,
}
# REQUEST_DATA_STREAM groups, of the messages the stub has (measured on 4.7 SITL)
DATA_STREAMS = {
    C.MAV_DATA_STREAM_EXTENDED_STATUS: ("SYS_STATUS", "MISSION_CURRENT", "GPS_RAW_INT"),
    C.MAV_DATA_STREAM_POSITION: ("GLOBAL_POSITION_INT",),
}
ALL_GROUPS = tuple(n for group in DATA_STREAMS.values() for n in group)


def statustext(severity: int, text: str) -> mavlink.MAVLink_message:
    """A STATUSTEXT, cut to the field's 50 bytes."""
    return mavlink.MAVLink_statustext_message(severity, text.encode()[:50], 0, 0)


def sys_status(v: SimVehicle) -> mavlink.MAVLink_message:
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
        | v.platform.sensors()
    )
    health = present
    if not v.ready:
        health &= ~(s.MAV_SYS_STATUS_SENSOR_GPS | s.MAV_SYS_STATUS_PREARM_CHECK | s.MAV_SYS_STATUS_AHRS)
    if v.battery <= 10.0:
        health &= ~s.MAV_SYS_STATUS_SENSOR_BATTERY
    volts = 14.0 + 2.8 * v.battery / 100.0
    amps = 15.0 if v.armed and not v.landed else 1.0 if v.armed else 0.3
    return mavlink.MAVLink_sys_status_message(
        present,
        present,
        health,
        200,
        round(volts * 1000),
        round(amps * 100),
        round(v.battery),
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


def global_position(v: SimVehicle) -> mavlink.MAVLink_message:
    vn, ve, vd = v.vel
    return mavlink.MAVLink_global_position_int_message(
        v.boot_ms(),
        clamp_int(v.pos.lat * 1e7),
        clamp_int(v.pos.lon * 1e7),
        clamp_int((v.pos.alt + v.home_amsl) * 1000),
        clamp_int(v.pos.alt * 1000),
        clamp_int(vn * 100, 16),
        clamp_int(ve * 100, 16),
        clamp_int(vd * 100, 16),
        round(finite(v.heading) * 100) % 36000,
    )


def gps_raw(v: SimVehicle) -> mavlink.MAVLink_message:
    fix = C.GPS_FIX_TYPE_3D_FIX if v.ready else C.GPS_FIX_TYPE_NO_FIX
    speed = math.hypot(v.vel[0], v.vel[1])
    return mavlink.MAVLink_gps_raw_int_message(
        round(v.sim_t * 1e6),
        fix,
        clamp_int(v.pos.lat * 1e7),
        clamp_int(v.pos.lon * 1e7),
        clamp_int((v.pos.alt + v.home_amsl) * 1000),
        121,
        200,
        min(65534, round(speed * 100)),
        round(finite(v.heading) * 100) % 36000,
        10 if v.ready else 0,
    )


def home_position(v: SimVehicle) -> mavlink.MAVLink_message:
    return mavlink.MAVLink_home_position_message(
        round(v.home.lat * 1e7),
        round(v.home.lon * 1e7),
        round(v.home_amsl * 1000),
        0.0,
        0.0,
        0.0,
        [1.0, 0.0, 0.0, 0.0],
        0.0,
        0.0,
        0.0,
        0,
    )


def gps_global_origin(v: SimVehicle) -> mavlink.MAVLink_message:
    return mavlink.MAVLink_gps_global_origin_message(
        round(v.home.lat * 1e7), round(v.home.lon * 1e7), round(v.home_amsl * 1000), round(v.sim_t * 1e6)
    )


def extended_sys_state(v: SimVehicle) -> mavlink.MAVLink_message:
    landed = C.MAV_LANDED_STATE_ON_GROUND if v.landed else C.MAV_LANDED_STATE_IN_AIR
    return mavlink.MAVLink_extended_sys_state_message(C.MAV_VTOL_STATE_UNDEFINED, landed)


def autopilot_version(v: SimVehicle) -> mavlink.MAVLink_message:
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
    C.MAVLINK_MSG_ID_HEARTBEAT: lambda v: v.firmware.heartbeat(v),
    C.MAVLINK_MSG_ID_SYS_STATUS: sys_status,
    C.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: global_position,
    C.MAVLINK_MSG_ID_MISSION_CURRENT: lambda v: v.firmware.mission_current(v),
    C.MAVLINK_MSG_ID_HOME_POSITION: home_position,
    C.MAVLINK_MSG_ID_EXTENDED_SYS_STATE: extended_sys_state,
    C.MAVLINK_MSG_ID_AUTOPILOT_VERSION: autopilot_version,
    C.MAVLINK_MSG_ID_GPS_RAW_INT: gps_raw,
}


def message_by_id(v: SimVehicle, msg_id: int) -> mavlink.MAVLink_message | None:
    """The message `msg_id` as the vehicle would send it now, None if it has no such message."""
    b = _BUILDERS.get(msg_id)
    return b(v) if b is not None else None


class Streams:
    """Which messages a vehicle streams and when each is next due, in simulated seconds."""

    def __init__(self, boot_t: float, unasked: tuple[str, ...]) -> None:
        self.periods: dict[str, float] = {"HEARTBEAT": 1.0} | {name: 1.0 for name in unasked}
        self._due: dict[str, float] = {}
        self._boot_t = boot_t
        self._payload_due = boot_t

    def request_data_stream(self, stream_id: int, rate_hz: int, start_stop: int) -> None:
        """REQUEST_DATA_STREAM: start or stop a group at `rate_hz`."""
        names = DATA_STREAMS.get(stream_id, ()) if stream_id != C.MAV_DATA_STREAM_ALL else ALL_GROUPS
        for name in names:
            if start_stop == 0 or rate_hz <= 0:
                self.periods.pop(name, None)
            else:
                self.periods[name] = 1.0 / rate_hz

    def set_interval(self, msg_id: int, interval_us: float) -> bool:
        """MAV_CMD_SET_MESSAGE_INTERVAL: -1 stops, 0 is the default rate; False for a message it has not."""
        name = STREAMABLE.get(msg_id)
        if name is None:
            return False
        if interval_us < 0:
            self.periods.pop(name, None)
        elif interval_us == 0:
            self.periods[name] = DEFAULT_PERIODS[name]
        else:
            self.periods[name] = interval_us / 1e6  # in the vehicle's own (simulated) time
        return True

    def due(self, v: SimVehicle, out: list[Out]) -> None:
        """Append what is due now: while booting only heartbeats; payload heartbeats at 1 Hz."""
        floor = MIN_WALL_PERIOD_S * v.speedup
        booting = v.booting
        for name, period in self.periods.items():
            if booting and name != "HEARTBEAT":
                continue
            due = self._due.get(name, self._boot_t)
            if v.sim_t + 1e-9 >= due:
                out.append((1, message_by_id(v, STREAM_IDS[name])))
                self._due[name] = max(due + max(period, floor), v.sim_t)
        if v.sim_t + 1e-9 >= self._payload_due:
            self._payload_due = max(self._payload_due + max(1.0, floor), v.sim_t)
            out += [(p.compid, payloads.heartbeat(p)) for p in v.payloads if p.mode != "silent"]
