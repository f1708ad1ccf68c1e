"""COMMAND_LONG and COMMAND_INT: one table {command id: handler}, the firmware's own entries over the
common ones. A handler takes the vehicle's parts, param1..7 (finite; COMMAND_INT's x, y in degrees) and the
list of what to send after the ACK, and returns the MAV_RESULT."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import replace
from typing import TYPE_CHECKING

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from sitl_stub.body import MAX_SPEED
from sitl_stub.kinematics import Position
from sitl_stub.wire import Out, finite, valid_latlon

if TYPE_CHECKING:
    from sitl_stub.firmware.base import Handler
    from sitl_stub.parts import Parts

C = mavlink
ACK = mavlink.MAVLink_command_ack_message
ACCEPTED, FAILED, DENIED, UNSUPPORTED = (
    C.MAV_RESULT_ACCEPTED,
    C.MAV_RESULT_FAILED,
    C.MAV_RESULT_DENIED,
    C.MAV_RESULT_UNSUPPORTED,
)


def _ok(done: bool) -> int:
    return ACCEPTED if done else FAILED


def _arm(v: Parts, p: list[float], out: list[Out]) -> int:
    return v.modes.arm(p[0] == 1.0, p[1] == 21196.0, out)


def _set_mode(v: Parts, p: list[float], out: list[Out]) -> int:
    return _ok(v.modes.set_mode(int(p[1]), out))  # ArduPilot's custom_mode in param2


def _mission_start(v: Parts, p: list[float], out: list[Out]) -> int:
    return v.modes.mission_start(int(p[0]), out)


def _pause_continue(v: Parts, p: list[float], out: list[Out]) -> int:
    # ArduRover 4.7 answers UNSUPPORTED (tests/sitl/test_stub_matches_ardupilot.py); the stub's rover
    # pauses, as the link's pair tests expect of it: a known difference
    if not v.modes.in_auto or not v.mission.running:
        return FAILED
    v.mission.paused = p[0] == 0
    return ACCEPTED


def _set_mission_current(v: Parts, p: list[float], out: list[Out]) -> int:
    if not v.mission.set_current(int(p[0]), out):
        return DENIED
    if p[1] == 1:
        v.mission.jumps = {}
    out.append((1, v.message(C.MAVLINK_MSG_ID_MISSION_CURRENT)))
    return ACCEPTED


def _request_message(v: Parts, p: list[float], out: list[Out], msg_id: int | None = None) -> int:
    reply = v.message(int(p[0]) if msg_id is None else msg_id)
    if reply is None:
        return UNSUPPORTED
    out.append((1, reply))
    return ACCEPTED


def _message_interval(v: Parts, p: list[float], out: list[Out]) -> int:
    return ACCEPTED if v.streams.set_interval(int(p[0]), p[1]) else UNSUPPORTED


def _takeoff(v: Parts, p: list[float], out: list[Out]) -> int:
    m = v.modes
    if not v.kind.flies or not m.armed or m.role() != "GUIDED":
        return FAILED
    m.guided_target = replace(v.body.pos, alt=max(1.0, p[6]))
    m.auto_armed = True
    return ACCEPTED


def _mode_role(role: str) -> Handler:
    def handler(v: Parts, p: list[float], out: list[Out]) -> int:
        if role not in v.modes.modes:
            return UNSUPPORTED  # a rover has no LAND
        return _ok(v.modes.set_mode(v.modes.modes[role], out))

    return handler


def _change_speed(v: Parts, p: list[float], out: list[Out]) -> int:
    if p[1] > 0:
        v.body.speed = min(p[1], MAX_SPEED)
    return ACCEPTED


def _reposition(v: Parts, p: list[float], out: list[Out]) -> int:
    if v.modes.role() != "GUIDED" or not v.modes.armed or not valid_latlon(p[4], p[5]):
        return FAILED
    v.modes.guided_target = Position(lat=p[4], lon=p[5], alt=p[6])
    return ACCEPTED


def _relay(v: Parts, p: list[float], out: list[Out]) -> int:
    n = int(p[0])
    v.relays[n] = (not v.relays.get(n, False)) if p[1] == 2 else bool(p[1])
    return ACCEPTED


def _digicam(v: Parts, p: list[float], out: list[Out]) -> int:
    if p[4] == 1:  # param5 (x of COMMAND_INT): shoot only for 1
        out += v.payloads.capture(None)
    return ACCEPTED


def _trigger_distance(v: Parts, p: list[float], out: list[Out]) -> int:
    v.payloads.set_trigger_distance(p[0])  # AP_Camera::handle_command: param1 metres, param3 1 shoots once
    if p[2] == 1:
        out += v.payloads.capture(None)
    return ACCEPTED


def _capture(v: Parts, p: list[float], out: list[Out]) -> int:
    out += v.payloads.capture(None)
    return ACCEPTED


def _reboot(v: Parts, p: list[float], out: list[Out]) -> int:
    if p[0] != 1:
        return UNSUPPORTED
    if v.modes.armed:
        return FAILED
    v.clock.reboot_pending = True  # after the ACK has gone out, on the next advance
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
    C.MAV_CMD_DO_SET_CAM_TRIGG_DIST: _trigger_distance,
    C.MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN: _reboot,
}


def unsupported(v: Parts, p: list[float], out: list[Out]) -> int:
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


def handle_command(v: Parts, commands: Mapping[int, Handler], msg, tcomp: int, out: list[Out]) -> None:
    """Answer one COMMAND_LONG/INT to the autopilot or to a payload component: the ACK, then its effects."""
    cmd = msg.command
    src = (msg.get_srcSystem(), msg.get_srcComponent())
    payload = v.payloads.by_compid(tcomp)
    if payload is not None:
        if payload.mode == "silent":
            return
        result = v.payloads.command(payload, msg, out)
        out.insert(0, (payload.compid, ACK(cmd, result, 0, 0, src[0], src[1])))
        return
    if tcomp not in (0, 1):
        return  # no such component here
    handler = commands.get(cmd, unsupported)
    after: list[Out] = []
    result = handler(v, params_of(msg), after)
    out.append((1, ACK(cmd, result, 0, 0, src[0], src[1])))
    out += after
