"""A vehicle's payload components (cameras, gimbals, other services): ids, heartbeats, commands, pictures."""

from __future__ import annotations

from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from sitl_stub.body import Body
from sitl_stub.clock import BootClock
from sitl_stub.kinematics import Position, horizontal_distance
from sitl_stub.wire import Out, clamp_int

C = mavlink

# Services that are the vehicle itself, not payloads with their own component.
NON_PAYLOAD_SERVICES = frozenset({"fly", "drive", "radio", "nav", "move"})


def payload_map(services: Mapping[str, int] | tuple[str, ...] | list[str]) -> dict[str, int]:
    """Default service → component id mapping.

    Cameras (`cam*`) get MAV_COMP_ID_CAMERA (100), 101, …; a gimbal gets
    MAV_COMP_ID_GIMBAL; any other payload service gets MAV_COMP_ID_USER1 (25), 26, ….
    fly, drive, radio are the vehicle itself.
    """
    out: dict[str, int] = {}
    cam, user = C.MAV_COMP_ID_CAMERA, C.MAV_COMP_ID_USER1
    for name in services:
        if name in NON_PAYLOAD_SERVICES:
            continue
        if name.startswith("cam"):
            out[name], cam = cam, cam + 1
        elif name == "gimbal":
            out[name] = C.MAV_COMP_ID_GIMBAL
        else:
            out[name], user = user, user + 1
    return out


@dataclass(kw_only=True)
class Payload:
    """One payload component and its health (`PayloadFailure` sets `mode`)."""

    service: str
    compid: int
    mav_type: int
    mode: str = "ok"  # ok | critical | silent


def payloads_of(components: Mapping[str, int]) -> list[Payload]:
    """The payload components of service → component id."""
    return [
        Payload(
            service=s,
            compid=c,
            mav_type=C.MAV_TYPE_CAMERA
            if s.startswith("cam")
            else C.MAV_TYPE_GIMBAL
            if s == "gimbal"
            else C.MAV_TYPE_ONBOARD_CONTROLLER,
        )
        for s, c in components.items()
    ]


def heartbeat(p: Payload) -> mavlink.MAVLink_message:
    """The payload's own heartbeat: ACTIVE while healthy."""
    status = C.MAV_STATE_ACTIVE if p.mode == "ok" else C.MAV_STATE_CRITICAL
    return mavlink.MAVLink_heartbeat_message(p.mav_type, C.MAV_AUTOPILOT_INVALID, 0, 0, status, 3)


class Payloads:
    """The vehicle's payload components and the pictures taken since boot; a picture is stamped where
    the body is, at the clock's time since boot."""

    def __init__(
        self,
        components: Mapping[str, int],
        *,
        body: Body,
        clock: BootClock,
        report: Callable[[int], mavlink.MAVLink_message],
    ) -> None:
        self.all = payloads_of(components)
        self.body = body
        self.clock = clock
        self.report = report  # the firmware's report of the autopilot's n-th picture (CAMERA_FEEDBACK, …)
        self.reset()

    def reset(self) -> None:
        """As at boot: no picture taken, no distance trigger."""
        self.images = 0
        self.triggered = 0  # pictures the autopilot's camera took (AP_Camera's image_index)
        self.trigg_dist = 0.0
        self._last: Position | None = None  # where the last one was taken (AP_Camera's last_location)

    def set_trigger_distance(self, metres: float) -> None:
        """AP_Camera::set_trigger_distance (MAV_CMD_DO_SET_CAM_TRIGG_DIST): a picture every `metres` moved;
        0 (or less) stops it."""
        self.trigg_dist = max(0.0, metres)
        if self.trigg_dist == 0.0:
            self._last = None

    def update(self, ready: bool) -> list[Out]:
        """AP_Camera_Backend::update: a picture once the vehicle is `trigg_dist` away from the last one
        (horizontally); the first check only notes where it is. Nothing without a position."""
        if self.trigg_dist <= 0.0 or not ready:
            return []
        here = self.body.pos
        if self._last is None:
            self._last = here
            return []
        if horizontal_distance(here, self._last) < self.trigg_dist:
            return []
        return self.capture(None)

    def __iter__(self) -> Iterator[Payload]:
        return iter(self.all)

    def by_compid(self, compid: int) -> Payload | None:
        """The payload that is component `compid`, if any."""
        return next((p for p in self.all if p.compid == compid), None)

    def capture(self, compid: int | None) -> list[Out]:
        """One picture by the camera `compid` (None: the first, or the autopilot's own trigger)."""
        cams = [p for p in self.all if p.mav_type == C.MAV_TYPE_CAMERA and (compid is None or p.compid == compid)]
        cam = cams[0] if cams else None
        if cam is not None and cam.mode == "silent":
            return []  # a dead camera says nothing
        ok = cam is None or cam.mode == "ok"
        pos = self.body.pos
        out: list[Out] = []
        if ok:
            self.images += 1
            self._last = pos
            if compid is None and cam is not None:
                # the autopilot's camera (ArduPilot's AP_Camera with CAM1_TYPE): the autopilot reports it
                self.triggered += 1
                out.append((1, self.report(self.triggered)))
        src = cam.compid if cam is not None else 1
        msg = mavlink.MAVLink_camera_image_captured_message(
            self.clock.boot_ms(),
            0,
            1 if cam is None else cam.compid - C.MAV_COMP_ID_CAMERA + 1,
            clamp_int(pos.lat * 1e7),
            clamp_int(pos.lon * 1e7),
            clamp_int((pos.alt + self.body.home_amsl) * 1000),
            clamp_int(pos.alt * 1000),
            [1.0, 0.0, 0.0, 0.0],
            self.images,
            1 if ok else 0,
            b"",
        )
        return [(src, msg), *out]

    def command(self, payload: Payload, msg: mavlink.MAVLink_message, out: list[Out]) -> int:
        """A COMMAND_LONG/INT addressed to the payload's component; its MAV_RESULT."""
        cmd = msg.command
        if cmd == C.MAV_CMD_IMAGE_START_CAPTURE and payload.mav_type == C.MAV_TYPE_CAMERA:
            out += self.capture(payload.compid)
            return C.MAV_RESULT_ACCEPTED if payload.mode == "ok" else C.MAV_RESULT_FAILED
        if cmd == C.MAV_CMD_REQUEST_MESSAGE and int(msg.param1) == C.MAVLINK_MSG_ID_HEARTBEAT:
            out.append((payload.compid, heartbeat(payload)))
            return C.MAV_RESULT_ACCEPTED
        return C.MAV_RESULT_UNSUPPORTED

    def heartbeats(self) -> list[Out]:
        """The heartbeats of the payloads that still speak."""
        return [(p.compid, heartbeat(p)) for p in self.all if p.mode != "silent"]
