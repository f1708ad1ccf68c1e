"""COMMAND_LONG and COMMAND_INT: one table {command id: handler}, the firmware's own entries over the
common ones. A handler takes the vehicle, param1..7 (finite; COMMAND_INT's x, y in degrees) and the list
of what to send after the ACK, and returns the MAV_RESULT."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import replace
from typing import TYPE_CHECKING

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from sitl_stub import payloads, telemetry
from sitl_stub.kinematics import Position
from sitl_stub.wire import finite, valid_latlon

if TYPE_CHECKING:
    from sitl_stub.firmware.base import Handler
    from sitl_stub.vehicle import Out, SimVehicle

C = mavlink
ACK = mavlink.MAVLink_command_ack_message
MAX_SPEED = 50.0  # m/s; a hostile DO_CHANGE_SPEED cannot send a vehicle to orbit
ACCEPTED, FAILED, DENIED, UNSUPPORTED = (
    C.MAV_RESULT_ACCEPTED,
    C.MAV_RESULT_FAILED,
    C.MAV_RESULT_DENIED,
    C.MAV_RESULT_UNSUPPORTED,
)


def _ok(done: bool) -> int:
    return ACCEPTED if done else FAILED


def _arm(v: SimVehicle, p: list[float], out: list[Out]) -> int:
    return v.arm(p[0] == 1.0, p[1] == 21196.0, out)


def _set_mode(v: SimVehicle, p: list[float], out: list[Out]) -> int:
    return _ok(v.set_mode(v.firmware.mode_from_command(p), out))


def _mission_start(v: SimVehicle, p: list[float], out: list[Out]) -> int:
    return v.mission_start(int(p[0]), out)


def _pause_continue(v: SimVehicle, p: list[float], out: list[Out]) -> int:
    return pause_continue(v, p, out) if v.platform.pauses else UNSUPPORTED


def pause_continue(v: SimVehicle, p: list[float], out: list[Out]) -> int:
    """MAV_CMD_DO_PAUSE_CONTINUE whatever the kind (PX4 mode: not measured on a rover, kept as it was)."""
    if v.mode != v.modes["AUTO"] or v.mstate != "running":
        return FAILED
    v.paused = p[0] == 0
    return ACCEPTED


def _set_mission_current(v: SimVehicle, p: list[float], out: list[Out]) -> int:
    if not v.set_current(int(p[0]), out):
        return DENIED
    if p[1] == 1:
        v.jumps = {}
    out.append((1, v.firmware.mission_current(v)))
    return ACCEPTED


def _request_message(v: SimVehicle, p: list[float], out: list[Out], msg_id: int | None = None) -> int:
    reply = telemetry.message_by_id(v, int(p[0]) if msg_id is None else msg_id)
    if reply is None:
        return UNSUPPORTED
    out.append((1, reply))
    return ACCEPTED


def _message_interval(v: SimVehicle, p: list[float], out: list[Out]) -> int:
    return ACCEPTED if v.streams.set_interval(int(p[0]), p[1]) else UNSUPPORTED


def _takeoff(v: SimVehicle, p: list[float], out: list[Out]) -> int:
    if not v.platform.flies or not v.armed or v.mode != v.modes.get("GUIDED"):
        return FAILED
    v.guided_target = replace(v.pos, alt=max(1.0, p[6]))
    v.auto_armed = True
    return ACCEPTED


def _mode_role(role: str) -> Handler:
    def handler(v: SimVehicle, p: list[float], out: list[Out]) -> int:
        if role not in v.modes:
            return UNSUPPORTED  # a rover has no LAND
        return _ok(v.set_mode(v.modes[role], out))

    return handler


def _change_speed(v: SimVehicle, p: list[float], out: list[Out]) -> int:
    if p[1] > 0:
        v.speed = min(p[1], MAX_SPEED)
    return ACCEPTED


def _reposition(v: SimVehicle, p: list[float], out: list[Out]) -> int:
    if v.mode != v.modes.get("GUIDED") or not v.armed or not valid_latlon(p[4], p[5]):
        return FAILED
    v.guided_target = Position(lat=p[4], lon=p[5], alt=p[6])
    return ACCEPTED


def _relay(v: SimVehicle, p: list[float], out: list[Out]) -> int:
    n = int(p[0])
    v.relays[n] = (not v.relays.get(n, False)) if p[1] == 2 else bool(p[1])
    return ACCEPTED


def _digicam(v: SimVehicle, p: list[float], out: list[Out]) -> int:
    if p[4] == 1:  # param5 (x of COMMAND_INT): shoot only for 1
        out += payloads.capture(v, None)
    return ACCEPTED


def _capture(v: SimVehicle, p: list[float], out: list[Out]) -> int:
    out += payloads.capture(v, None)
    return ACCEPTED


def _reboot(v: SimVehicle, p: list[float], out: list[Out]) -> int:
    if p[0] != 1:
        return UNSUPPORTED
    if v.armed:
        return FAILED
    v.reboot_pending = True  # after the ACK has gone out, on the next advance
    return ACCEPTED


COMMANDS: Mapping[int, Handler] = {
    C.MAV_CMD_COMPONENT_ARM_DISARM: _arm,
    C.MAV_CMD_DO_SET_MODE: _set_mode,
    C.MAV_CMD_MISSION_START: _mission_start,
    C.MAV_CMD_DO_PAUSE_CONTINUE: _pause_continue,
    C.MAV_CMD_DO_SET_MISSION_CURRENT: _set_mission_current,
    C.MAV_CMD_REQUEST_MESSAGE: _request_message,
    C.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES: lambda v, p, out: _request_message(
        v, p, out, C.MAVLINK_MSG_ID_AUTOPILOT_VERSION
    ),
    C.MAV_CMD_GET_HOME_POSITION: lambda v, p, out: _request_message(v, p, out, C.MAVLINK_MSG_ID_HOME_POSITION),
    C.MAV_CMD_SET_MESSAGE_INTERVAL: _message_interval,
    C.MAV_CMD_NAV_TAKEOFF: _takeoff,
    C.MAV_CMD_NAV_RETURN_TO_LAUNCH: _mode_role("RTL"),
    C.MAV_CMD_NAV_LAND: _mode_role("LAND"),
    C.MAV_CMD_DO_CHANGE_SPEED: _change_speed,
    C.MAV_CMD_DO_REPOSITION: _reposition,
    C.MAV_CMD_DO_SET_RELAY: _relay,
    C.MAV_CMD_DO_DIGICAM_CONTROL: _digicam,
    C.MAV_CMD_IMAGE_START_CAPTURE: _capture,
    C.MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN: _reboot,
}


def unsupported(v: SimVehicle, p: list[float], out: list[Out]) -> int:
    """A command the firmware does not have."""
    return UNSUPPORTED


def params_of(msg) -> list[float]:
    """param1..7 of a COMMAND_LONG or COMMAND_INT, NaN read as 0 (MAVLink's "unset" must never reach int())."""
    p = [msg.param1, msg.param2, msg.param3, msg.param4]
    if msg.get_type() == "COMMAND_INT":
        p += [float(msg.x), float(msg.y), msg.z]  # x, y raw: a position divides them itself
    else:
        p += [msg.param5, msg.param6, msg.param7]
    p = [finite(x) for x in p]
    if msg.get_type() == "COMMAND_INT" and msg.command != C.MAV_CMD_DO_DIGICAM_CONTROL:
        p[4], p[5] = p[4] / 1e7, p[5] / 1e7
    return p


def handle_command(v: SimVehicle, msg, tcomp: int, out: list[Out]) -> None:
    """Answer one COMMAND_LONG/INT to the autopilot or to a payload component: the ACK, then its effects."""
    cmd = msg.command
    src = (msg.get_srcSystem(), msg.get_srcComponent())
    payload = next((p for p in v.payloads if p.compid == tcomp), None)
    if payload is not None:
        if payload.mode == "silent":
            return
        result = payloads.command(v, payload, msg, out)
        out.insert(0, (payload.compid, ACK(cmd, result, 0, 0, src[0], src[1])))
        return
    if tcomp not in (0, 1):
        return  # no such component here
    handler = v.commands.get(cmd, unsupported)
    after: list[Out] = []
    result = handler(v, params_of(msg), after)
    out.append((1, ACK(cmd, result, 0, 0, src[0], src[1])))
    out += after
