"""One simulated ArduPilot-like vehicle (copter or rover) and its payload components.

`SimVehicle` is free of I/O: `handle(msg, wall_now)` takes a decoded message addressed
to this system and `advance(sim_dt, wall_now)` moves simulated time on; both return the
`(compid, message)` pairs to send. Simulated time drives kinematics, delays and stream
rates; wall time drives only the mission-protocol timers (see mission_protocol).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field, replace

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from sitl_stub import faults as F
from sitl_stub.kinematics import Position, horizontal_distance, step_towards
from sitl_stub.mission_protocol import MISSION, Item, MissionServer
from sitl_stub.params import ParamTable

COPTER_MODES = {"STABILIZE": 0, "ALT_HOLD": 2, "AUTO": 3, "GUIDED": 4, "LOITER": 5,
                "RTL": 6, "LAND": 9, "POSHOLD": 16, "BRAKE": 17}
ROVER_MODES = {"MANUAL": 0, "ACRO": 1, "STEERING": 3, "HOLD": 4, "LOITER": 5,
               "AUTO": 10, "RTL": 11, "SMART_RTL": 12, "GUIDED": 15}
KINDS = {"copter": mavlink.MAV_TYPE_QUADROTOR, "rover": mavlink.MAV_TYPE_GROUND_ROVER}
DEFAULT_SPEED = {"copter": 10.0, "rover": 4.0}

# Services that are the vehicle itself, not payloads with their own component.
NON_PAYLOAD_SERVICES = frozenset({"fly", "drive", "radio", "nav", "move"})

MAX_SPEED = 50.0  # m/s; a hostile DO_CHANGE_SPEED cannot send a vehicle to orbit
SUB_STEP_S = 0.2  # largest simulated step, so fast time does not jump over waypoints
MIN_WALL_PERIOD_S = 0.05  # stream rates scale with speedup up to 20 Hz wall per stream
RTL_ALT_M = 15.0
CLIMB_RATE, SINK_RATE, LAND_RATE = 2.5, 1.5, 1.0
FLIGHT_DRAIN = {"copter": 100.0 / 1200.0, "rover": 100.0 / 3600.0}  # % per second moving

ACK = mavlink.MAVLink_command_ack_message
C = mavlink  # short alias for MAV_CMD_* constants below

NAV_WITH_POSITION = frozenset({
    C.MAV_CMD_NAV_WAYPOINT, C.MAV_CMD_NAV_SPLINE_WAYPOINT, C.MAV_CMD_NAV_LOITER_TIME,
    C.MAV_CMD_NAV_LOITER_UNLIM, C.MAV_CMD_NAV_LOITER_TURNS, C.MAV_CMD_NAV_LAND,
})
COPTER_ONLY = frozenset({C.MAV_CMD_NAV_TAKEOFF, C.MAV_CMD_NAV_LAND})
NAV_SUPPORTED = NAV_WITH_POSITION | {C.MAV_CMD_NAV_TAKEOFF, C.MAV_CMD_NAV_RETURN_TO_LAUNCH,
                                     C.MAV_CMD_NAV_DELAY}


def _finite(x: float) -> float:
    return x if math.isfinite(x) else 0.0


def _clamp_int(x: float, bits: int = 32) -> int:
    """Round and clamp to a signed field, so odd input can never break packing."""
    hi = (1 << (bits - 1)) - 1
    return max(-hi - 1, min(hi, round(_finite(x))))


def _valid_latlon(lat: float, lon: float) -> bool:
    return -90.0 <= lat <= 90.0 and -180.0 <= lon <= 180.0 and (lat, lon) != (0.0, 0.0)


def _executable(it: Item) -> Item:
    """The item with non-finite numbers read as 0, as the executor needs them."""
    return replace(it, param1=_finite(it.param1), param2=_finite(it.param2),
                   param3=_finite(it.param3), param4=_finite(it.param4), z=_finite(it.z))


def is_nav(command: int) -> bool:
    """True for NAV_* commands (ArduPilot's `is_nav_cmd`: ids below MAV_CMD_NAV_LAST)."""
    return command < C.MAV_CMD_NAV_LAST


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


@dataclass(frozen=True, kw_only=True)
class VehicleSpec:
    """What a stub vehicle is: kind, ids, start position, speed and payloads.

    `alt` is the home altitude above mean sea level. `payloads` maps payload service
    names to component ids; None derives them from `services` with `payload_map`.
    `link` overrides the fleet's default link URL for this vehicle.
    """

    kind: str
    sysid: int
    lat: float
    lon: float
    alt: float = 0.0
    speed: float | None = None
    name: str | None = None
    services: tuple[str, ...] = ()
    payloads: Mapping[str, int] | None = None
    link: str | None = None

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise F.StubConfigError(f"vehicle kind must be copter or rover, got {self.kind!r}")
        if not 1 <= self.sysid <= 255:
            raise F.StubConfigError(f"sysid must be 1..255, got {self.sysid!r}")
        if self.speed is not None and not self.speed > 0:
            raise F.StubConfigError(f"speed must be > 0, got {self.speed!r}")
        for svc, compid in self.component_map().items():
            if not 2 <= compid <= 255:
                raise F.StubConfigError(f"payload {svc}: component id must be 2..255, got {compid!r}")

    def component_map(self) -> dict[str, int]:
        """Payload service → component id."""
        return dict(self.payloads) if self.payloads is not None else payload_map(self.services)


@dataclass(frozen=True, kw_only=True)
class VehicleState:
    """A snapshot of a stub vehicle for assertions (`StubFleet.state(sysid)`)."""

    sysid: int
    name: str | None
    kind: str
    mode: int
    mode_name: str
    armed: bool
    landed: bool
    ready: bool
    position: Position
    battery: float
    speed: float
    mission: tuple[Item, ...]
    fence: tuple[Item, ...]
    rally: tuple[Item, ...]
    current_seq: int
    mission_state: int
    reached: tuple[int, ...]
    relays: Mapping[int, bool]
    images: int
    boot_count: int
    payload_modes: Mapping[str, str]
    statustexts: tuple[str, ...]


@dataclass(kw_only=True)
class FaultState:
    """The faults currently acting on one vehicle (mutated by `apply`)."""

    link_down_until: float = -1.0
    loss: float = 0.0
    duplication: float = 0.0
    speed_factor: float = 1.0
    drain: float = 0.0
    blocked: dict[int, float] = field(default_factory=dict)


@dataclass(kw_only=True)
class _Payload:
    service: str
    compid: int
    mav_type: int
    mode: str = "ok"  # ok | critical | silent


Out = tuple[int, mavlink.MAVLink_message]


class SimVehicle:
    """A simulated vehicle: state, command handling, mission execution, telemetry."""

    def __init__(self, spec: VehicleSpec, *, speedup: float = 1.0, ready_after: float = 3.0,
                 legacy_requests: bool = False) -> None:
        self.spec = spec
        self.sysid = spec.sysid
        self.kind = spec.kind
        self.speedup = speedup
        self.ready_after = ready_after
        self.modes = COPTER_MODES if spec.kind == "copter" else ROVER_MODES
        self.mode_names = {v: k for k, v in self.modes.items()}
        self.home = Position(lat=spec.lat, lon=spec.lon, alt=0.0)
        self.home_amsl = spec.alt
        self.faults = FaultState()
        self.payloads = [
            _Payload(service=s, compid=c,
                     mav_type=C.MAV_TYPE_CAMERA if s.startswith("cam") else
                     C.MAV_TYPE_GIMBAL if s == "gimbal" else C.MAV_TYPE_ONBOARD_CONTROLLER)
            for s, c in spec.component_map().items()
        ]
        self.protocol = MissionServer(sysid=spec.sysid, compid=1, legacy_requests=legacy_requests)
        # ArduPilot reports home as seq 0: a plain waypoint in the absolute frame.
        self.protocol.home = Item(seq=0, frame=C.MAV_FRAME_GLOBAL, command=C.MAV_CMD_NAV_WAYPOINT,
                                  x=round(spec.lat * 1e7), y=round(spec.lon * 1e7), z=spec.alt)
        self.sim_t = 0.0
        self.boot_count = 0
        self.statustexts: list[str] = []
        self.pos = self.home
        self.battery = 100.0
        self.cruise = spec.speed or DEFAULT_SPEED[self.kind]  # WPNAV_SPEED / WP_SPEED
        self.params = ParamTable(self.kind, self._param, self._set_param)
        self.reboot_pending = False
        self._boot(0.0)

    # -- lifecycle ----------------------------------------------------------------------

    def _boot(self, now: float) -> None:
        self.boot_t = now
        self.boot_count += 1
        self.mode = 0
        self.armed = False
        self.pos = replace(self.pos, alt=0.0)  # a reboot in the air ends on the ground
        self.vel = (0.0, 0.0, 0.0)
        self.heading = 0.0
        self.battery_warned = 100.0
        self.speed = self.cruise
        self.guided_target: Position | None = None
        self.protocol.clear_all()
        self._reset_mission()
        self.relays: dict[int, bool] = {}
        self.images = 0
        self.streams = {  # msg name -> period in simulated seconds
            "HEARTBEAT": 1.0, "SYS_STATUS": 1.0, "GLOBAL_POSITION_INT": 0.25,
            "MISSION_CURRENT": 1.0, "EXTENDED_SYS_STATE": 1.0,
        }
        self._due: dict[str, float] = {}
        self._payload_due = now

    def _reset_mission(self) -> None:
        self._exec_items: tuple[Item, ...] | None = None
        self.current_seq = 0
        self.nav_item: Item | None = None
        self.nav_phase = ""
        self.nav_timer: float | None = None
        self.do_idx: int | None = None
        self.do_wait_until: float | None = None
        self.started = False
        self.complete = False
        self.paused = False
        self.jumps: dict[int, int] = {}
        self.reached: list[int] = []
        self.blocked_said: set[int] = set()

    # -- queries ------------------------------------------------------------------------

    @property
    def current_seq(self) -> int:
        """The current mission item (what MISSION_CURRENT reports)."""
        return self.protocol.current

    @current_seq.setter
    def current_seq(self, seq: int) -> None:
        self.protocol.current = seq

    @property
    def ready(self) -> bool:
        """Whether arming checks pass (the EKF 'uses GPS')."""
        return self.sim_t - self.boot_t >= self.ready_after

    @property
    def landed(self) -> bool:
        """On the ground: a rover always; a copter at zero relative altitude."""
        return self.kind == "rover" or self.pos.alt <= 0.05

    def link_up(self) -> bool:
        """False while a link-loss fault (or a reboot's silence) is in force."""
        return self.sim_t >= self.faults.link_down_until

    def mission_state(self) -> int:
        """MISSION_STATE_* as in MISSION_CURRENT."""
        if self.protocol.count(MISSION) <= 1:
            return C.MISSION_STATE_NO_MISSION
        if self.complete:
            return C.MISSION_STATE_COMPLETE
        if not self.started:
            return C.MISSION_STATE_NOT_STARTED
        if self.paused or self.mode != self.modes["AUTO"]:
            return C.MISSION_STATE_PAUSED
        return C.MISSION_STATE_ACTIVE

    def snapshot(self) -> VehicleState:
        """A frozen copy of the state for tests and the demo."""
        return VehicleState(
            sysid=self.sysid, name=self.spec.name, kind=self.kind, mode=self.mode,
            mode_name=self.mode_names.get(self.mode, str(self.mode)), armed=self.armed,
            landed=self.landed, ready=self.ready, position=self.pos, battery=self.battery,
            speed=self.speed, mission=self.protocol.items(MISSION),
            fence=self.protocol.items(C.MAV_MISSION_TYPE_FENCE),
            rally=self.protocol.items(C.MAV_MISSION_TYPE_RALLY),
            current_seq=self.current_seq, mission_state=self.mission_state(),
            reached=tuple(self.reached), relays=dict(self.relays), images=self.images,
            boot_count=self.boot_count,
            payload_modes={p.service: p.mode for p in self.payloads},
            statustexts=tuple(self.statustexts),
        )

    # -- faults ---------------------------------------------------------------------------

    def apply(self, fault: F.Fault) -> list[Out]:
        """Apply a fault now; returns what it makes the vehicle say."""
        fs = self.faults
        match fault:
            case F.LinkLoss(duration=d):
                fs.link_down_until = self.sim_t + d
            case F.PacketLoss(rate=r):
                fs.loss = r
            case F.Duplication(rate=r):
                fs.duplication = r
            case F.Slow(factor=k):
                fs.speed_factor = k
            case F.BatteryDrain(rate=r):
                fs.drain = r
            case F.BlockedWay(seq=s, short_m=m):
                fs.blocked[s] = m
                self.blocked_said.discard(s)
            case F.PayloadFailure(service=svc, mode=mode):
                hit = [p for p in self.payloads if svc is None or p.service == svc]
                if not hit and svc is not None:
                    raise F.StubConfigError(f"vehicle {self.sysid} has no payload {svc!r}")
                for p in hit:
                    p.mode = mode
            case F.Reboot(silent_s=s):
                self._boot(self.sim_t)
                fs.link_down_until = self.sim_t + s
        return []

    # -- simulated time -----------------------------------------------------------------

    def advance(self, sim_dt: float, wall_now: float) -> list[Out]:
        """Move simulated time on by `sim_dt`; returns telemetry and events to send."""
        out: list[Out] = []
        if self.reboot_pending:
            self.reboot_pending = False
            self.apply(F.Reboot())
        remaining = max(0.0, sim_dt)
        while remaining > 1e-9:
            h = min(SUB_STEP_S, remaining)
            remaining -= h
            self.sim_t += h
            self._physics(h, out)
        out += [(1, m) for m in self.protocol.tick(wall_now).send]
        self._streams(out)
        return out

    def _physics(self, h: float, out: list[Out]) -> None:
        moving = False
        if self.armed:
            auto, modes = self.modes["AUTO"], self.modes
            if self.mode == auto:
                if self.started and not self.complete and not self.paused:
                    moving = self._run_mission(h, out)
            elif self.mode == modes.get("GUIDED") and self.guided_target is not None:
                moving = not self._goto(self.guided_target, h)
            elif self.mode == modes["RTL"]:
                moving = self._rtl(h, out)
            elif self.kind == "copter" and self.mode == modes["LAND"]:
                moving = self._land(h, out)
        if not moving:
            self.vel = (0.0, 0.0, 0.0)
        self._battery(h, moving, out)

    def _battery(self, h: float, moving: bool, out: list[Out]) -> None:
        flying = self.armed and (moving or not self.landed)
        rate = (FLIGHT_DRAIN[self.kind] if flying else 0.0) + self.faults.drain
        self.battery = max(0.0, self.battery - rate * h)
        for level, text in ((20.0, "Battery 1 is low"), (10.0, "Battery 1 is critical")):
            if self.battery <= level < self.battery_warned:
                self.battery_warned = level
                out.append(self._text(C.MAV_SEVERITY_CRITICAL if level < 20 else C.MAV_SEVERITY_WARNING,
                                      text))
                if level < 20 and self.armed:
                    # ArduPilot's default battery failsafe: land a copter, hold a rover.
                    self.mode = self.modes["LAND"] if self.kind == "copter" else self.modes["HOLD"]

    def _move(self, target: Position, h: float, stop_short_m: float = 0.0):
        if self.kind == "rover":
            target = replace(target, alt=0.0)
        m = step_towards(self.pos, target, dt=h, speed=self.speed * self.faults.speed_factor,
                         climb_rate=CLIMB_RATE, sink_rate=SINK_RATE, stop_short_m=stop_short_m)
        self.pos = m.position
        self.vel = (m.vn, m.ve, m.vd)
        if m.heading is not None:
            self.heading = m.heading
        return m

    def _goto(self, target: Position, h: float, stop_short_m: float = 0.0) -> bool:
        """Step towards target; True once exactly there (never when stopping short)."""
        m = self._move(target, h, stop_short_m)
        return m.arrived and not stop_short_m

    def _rtl(self, h: float, out: list[Out]) -> bool:
        alt = max(self.pos.alt, RTL_ALT_M) if self.kind == "copter" else 0.0
        if horizontal_distance(self.pos, self.home) > 0.01:
            if self.kind == "copter" and self.pos.alt < alt - 0.01:
                self._goto(replace(self.pos, alt=alt), h)
            else:
                self._goto(replace(self.home, alt=alt), h)
            return True
        if self.kind == "copter":
            return self._land(h, out)
        return False

    def _land(self, h: float, out: list[Out]) -> bool:
        moved = self.pos.alt > 0.0
        if moved:
            m = step_towards(self.pos, replace(self.pos, alt=0.0), dt=h, speed=0.0,
                             climb_rate=CLIMB_RATE, sink_rate=LAND_RATE)
            self.pos, self.vel = m.position, (0.0, 0.0, m.vd)
        if self.landed and self.armed:
            # ArduPilot disarms on its own once a landing completes.
            self.armed = False
            self.pos = replace(self.pos, alt=0.0)
            out.append(self._text(C.MAV_SEVERITY_INFO, "Disarming motors"))
        return moved

    # -- mission execution (ArduPilot's AP_Mission, simplified) -----------------------

    def _items(self) -> tuple[Item, ...]:
        if self._exec_items is None:
            self._exec_items = tuple(_executable(it) for it in self.protocol.items(MISSION))
        return self._exec_items

    def _start_mission(self, out: list[Out]) -> None:
        first = self.current_seq if self.current_seq >= 1 and not self.complete else 1
        self.started, self.complete, self.paused = True, False, False
        self.jumps = {}
        self._start_nav_from(first, out, run_dos=True)

    def _start_nav_from(self, idx: int, out: list[Out], *, run_dos: bool = False) -> None:
        items = self._items()
        for _ in range(1000):  # a do-only DO_JUMP loop must not hang the simulator
            if idx >= len(items):
                self._mission_complete(out)
                return
            it = items[idx]
            if it.command == C.MAV_CMD_DO_JUMP:
                left = self.jumps.get(idx, int(it.param2))
                target = int(it.param1)
                if left != 0 and 1 <= target < len(items):
                    if left > 0:
                        self.jumps[idx] = left - 1
                    idx = target
                else:
                    idx += 1
                continue
            if is_nav(it.command):
                if it.command not in NAV_SUPPORTED or (self.kind == "rover" and it.command in COPTER_ONLY):
                    out.append(self._text(C.MAV_SEVERITY_WARNING, f"Skipping invalid cmd #{idx}"))
                    idx += 1
                    continue
                self.current_seq = idx
                self.nav_item = it
                self.nav_phase = "go"
                self.nav_timer = None
                self.do_idx, self.do_wait_until = idx + 1, None
                out.append((1, self._mission_current()))
                return
            if run_dos:
                self._do_command(it, out)
            idx += 1
        out.append(self._text(C.MAV_SEVERITY_WARNING, "Mission: too many jumps"))
        self._mission_complete(out)

    def _mission_complete(self, out: list[Out]) -> None:
        self.complete = True
        self.nav_item = None
        self.do_idx = None
        out.append(self._text(C.MAV_SEVERITY_INFO, "Mission Complete"))
        out.append((1, self._mission_current()))
        if self.kind == "rover":
            self.mode = self.modes["HOLD"]

    def _run_dos(self, out: list[Out]) -> None:
        items = self._items()
        while self.do_idx is not None and self.do_idx < len(items):
            it = items[self.do_idx]
            if is_nav(it.command) or it.command == C.MAV_CMD_DO_JUMP:
                self.do_idx = None
                return
            if it.command == C.MAV_CMD_CONDITION_DELAY:
                if self.do_wait_until is None:
                    self.do_wait_until = self.sim_t + max(0.0, it.param1)
                if self.sim_t < self.do_wait_until:
                    return
                self.do_wait_until = None
            else:
                self._do_command(it, out)
            self.do_idx += 1

    def _target_of(self, it: Item) -> Position:
        if it.x == 0 and it.y == 0:
            lat, lon = self.pos.lat, self.pos.lon
        else:
            lat, lon = it.x / 1e7, it.y / 1e7
        alt = it.z
        if it.frame in (C.MAV_FRAME_GLOBAL, C.MAV_FRAME_GLOBAL_INT):
            alt = it.z - self.home_amsl
        if self.kind == "rover":
            alt = 0.0
        return Position(lat=lat, lon=lon, alt=alt)

    def _run_mission(self, h: float, out: list[Out]) -> bool:
        self._run_dos(out)
        it = self.nav_item
        if it is None:
            return False
        cmd, seq = it.command, self.current_seq
        done = False
        if cmd == C.MAV_CMD_NAV_TAKEOFF:
            if self.kind == "copter":
                done = self._goto(replace(self.pos, alt=max(it.z, 1.0)), h)
        elif cmd == C.MAV_CMD_NAV_DELAY:
            done = self._wait(max(0.0, it.param1))
        elif cmd == C.MAV_CMD_NAV_RETURN_TO_LAUNCH:
            self._rtl(h, out)
            done = horizontal_distance(self.pos, self.home) <= 0.01 and self.landed
        elif cmd == C.MAV_CMD_NAV_LAND:
            if self.nav_phase == "go":
                target = self._target_of(it)
                if self._goto(replace(target, alt=self.pos.alt), h):
                    self.nav_phase = "descend"
            else:
                self._land(h, out)
                done = self.landed
        else:
            target = self._target_of(it)
            if self.nav_phase == "go":
                short = self.faults.blocked.get(seq, 0.0)
                arrived = self._goto(target, h, short)
                if short:
                    remaining = horizontal_distance(self.pos, target)
                    if remaining <= short + 0.01 and seq not in self.blocked_said:
                        self.blocked_said.add(seq)
                        out.append(self._text(C.MAV_SEVERITY_WARNING,
                                              f"Way blocked: stopped {remaining:.0f}m short of #{seq}"))
                elif arrived:
                    self.nav_phase = "hold"
            if self.nav_phase == "hold":
                if cmd == C.MAV_CMD_NAV_LOITER_UNLIM:
                    return False  # holds until the GCS moves the mission on with set-current
                hold = it.param1 if cmd in (C.MAV_CMD_NAV_WAYPOINT, C.MAV_CMD_NAV_LOITER_TIME) else 0.0
                done = self._wait(max(0.0, hold))
        if done:
            self.reached.append(seq)
            out.append((1, mavlink.MAVLink_mission_item_reached_message(seq)))
            out.append(self._text(C.MAV_SEVERITY_INFO, f"Reached command #{seq}"))
            self._start_nav_from(seq + 1, out)
        return True

    def _wait(self, seconds: float) -> bool:
        if self.nav_timer is None:
            self.nav_timer = self.sim_t
        return self.sim_t - self.nav_timer >= seconds - 1e-9

    def _do_command(self, it: Item, out: list[Out]) -> None:
        cmd = it.command
        if cmd == C.MAV_CMD_DO_CHANGE_SPEED:
            if it.param2 > 0:
                self.speed = min(it.param2, MAX_SPEED)
        elif cmd == C.MAV_CMD_DO_SET_RELAY:
            n, v = int(it.param1), it.param2
            self.relays[n] = (not self.relays.get(n, False)) if v == 2 else bool(v)
        elif cmd in (C.MAV_CMD_DO_DIGICAM_CONTROL, C.MAV_CMD_IMAGE_START_CAPTURE):
            out += self._capture(None)
        # Other DO commands are accepted and have no simulated effect.

    def _capture(self, compid: int | None) -> list[Out]:
        cams = [p for p in self.payloads if p.mav_type == C.MAV_TYPE_CAMERA
                and (compid is None or p.compid == compid)]
        cam = cams[0] if cams else None
        if cam is not None and cam.mode == "silent":
            return []  # a dead camera says nothing
        ok = cam is None or cam.mode == "ok"
        if ok:
            self.images += 1
        src = cam.compid if cam is not None else 1
        msg = mavlink.MAVLink_camera_image_captured_message(
            self._boot_ms(), 0, 1 if cam is None else cam.compid - C.MAV_COMP_ID_CAMERA + 1,
            _clamp_int(self.pos.lat * 1e7), _clamp_int(self.pos.lon * 1e7),
            _clamp_int((self.pos.alt + self.home_amsl) * 1000), _clamp_int(self.pos.alt * 1000),
            [1.0, 0.0, 0.0, 0.0], self.images, 1 if ok else 0, b"")
        return [(src, msg)]

    # -- incoming messages ------------------------------------------------------------

    def handle(self, msg: mavlink.MAVLink_message, wall_now: float) -> list[Out]:
        """Handle one decoded message whose target system is this vehicle (or broadcast)."""
        kind = msg.get_type()
        tcomp = getattr(msg, "target_component", 0)
        out: list[Out] = []
        if kind.startswith("MISSION_") and kind != "MISSION_SET_CURRENT":
            if tcomp in (0, 1):
                self.protocol.running = (self.armed and self.mode == self.modes["AUTO"]
                                         and self.started and not self.complete)
                step = self.protocol.handle(msg, wall_now)
                out += [(1, m) for m in step.send]
                for ev in step.events:
                    self._on_list_changed(ev, out)
            return out
        if kind == "MISSION_SET_CURRENT" and tcomp in (0, 1):
            if self._set_current(msg.seq, out):
                out.append((1, self._mission_current()))
        elif kind.startswith("PARAM_") and tcomp in (0, 1):
            out += [(1, m) for m in self.params.handle(msg)]
        elif kind == "SET_MODE":
            self._set_mode(msg.custom_mode, out)  # no COMMAND_ACK, as on ArduPilot
        elif kind in ("COMMAND_LONG", "COMMAND_INT"):
            self._command(msg, tcomp, out)
        elif kind == "TIMESYNC" and msg.tc1 == 0 and tcomp in (0, 1):
            out.append((1, mavlink.MAVLink_timesync_message(round(self.sim_t * 1e9), msg.ts1,
                                                              msg.get_srcSystem(), msg.get_srcComponent())))
        elif (kind == "SET_POSITION_TARGET_GLOBAL_INT" and tcomp in (0, 1)
              and self.mode == self.modes["GUIDED"] and self.armed
              and _valid_latlon(msg.lat_int / 1e7, msg.lon_int / 1e7)):
            self.guided_target = Position(lat=msg.lat_int / 1e7, lon=msg.lon_int / 1e7, alt=_finite(msg.alt))
        return out

    def _on_list_changed(self, ev, out: list[Out]) -> None:
        if ev.mission_type != MISSION:
            return
        self._exec_items = None
        # A block the vehicle has met is on the route it was driving: a new list is the way round.
        for seq in self.blocked_said:
            self.faults.blocked.pop(seq, None)
        self.blocked_said.clear()
        if ev.how == "cleared":
            running = self.started and not self.complete
            self._reset_mission()
            if running:
                self._mission_complete(out)
        elif ev.how == "uploaded" and not (self.started and not self.complete):
            self._reset_mission()
        # While running, ArduPilot keeps flying its cached nav command and reads the
        # following items from the new list: nav_item is that cache.
        out.append((1, self._mission_current()))

    def _param(self, name: str) -> float:
        return {
            "SYSID_THISMAV": self.sysid, "FRAME_CLASS": 1, "WPNAV_SPEED": self.cruise * 100,
            "WPNAV_SPEED_UP": CLIMB_RATE * 100, "WPNAV_SPEED_DN": SINK_RATE * 100,
            "WPNAV_RADIUS": 200, "RTL_ALT": RTL_ALT_M * 100, "BATT_CAPACITY": 5000,
            "MIS_TOTAL": self.protocol.count(MISSION), "WP_SPEED": self.cruise, "WP_RADIUS": 2,
        }[name]

    def _set_param(self, name: str, value: float) -> None:
        cruise = value / 100 if name == "WPNAV_SPEED" else value
        if cruise > 0:
            self.cruise = self.speed = min(cruise, MAX_SPEED)

    def _set_current(self, seq: int, out: list[Out]) -> bool:
        n = len(self._items())
        if not 0 <= seq < n:
            return False
        seq = max(seq, 1)
        self.current_seq = seq
        if self.started and not self.complete:
            self._start_nav_from(seq, out, run_dos=True)
        else:
            self.complete = False
            self.started = False
            self.nav_item = None
        return True

    def _set_mode(self, custom_mode: int, out: list[Out]) -> bool:
        if custom_mode not in self.mode_names:
            return False
        auto = self.modes["AUTO"]
        if custom_mode == auto:
            fresh = not self.started or self.complete
            if self.kind == "copter" and self.armed and self.landed and fresh:
                first = self._first_nav()
                if first is None or first.command != C.MAV_CMD_NAV_TAKEOFF:
                    out.append(self._text(C.MAV_SEVERITY_CRITICAL, "Auto: Missing Takeoff Cmd"))
                    return False
            was_auto, self.mode = self.mode == auto, auto
            if self.armed and fresh:
                self._start_mission(out)
            elif not was_auto and self.nav_item is not None and self.nav_phase != "descend":
                # Resuming: fly to the cached nav command again, its timers restart.
                self.nav_phase, self.nav_timer = "go", None
            return True
        if custom_mode == self.modes["GUIDED"]:
            self.guided_target = None
        self.mode = custom_mode
        return True

    def _first_nav(self) -> Item | None:
        items = self._items()
        start = self.current_seq if self.current_seq >= 1 else 1
        return next((it for it in items[start:] if is_nav(it.command)), None)

    def _arm(self, arm: bool, force: bool, out: list[Out]) -> int:
        if arm:
            if self.armed:
                return C.MAV_RESULT_ACCEPTED
            if not self.ready and not force:
                out.append(self._text(C.MAV_SEVERITY_CRITICAL, "Arm: Need Position Estimate"))
                return C.MAV_RESULT_FAILED
            if self.kind == "copter" and self.mode in (self.modes["AUTO"], self.modes["RTL"],
                                                       self.modes["LAND"]) and not force:
                out.append(self._text(C.MAV_SEVERITY_CRITICAL, "Arm: Mode not armable"))
                return C.MAV_RESULT_FAILED
            self.armed = True
            if self.mode == self.modes["AUTO"]:
                self._start_mission(out)
            return C.MAV_RESULT_ACCEPTED
        if not self.armed:
            return C.MAV_RESULT_ACCEPTED
        if not self.landed and not force:
            return C.MAV_RESULT_FAILED
        self.armed = False
        return C.MAV_RESULT_ACCEPTED

    def _command(self, msg, tcomp: int, out: list[Out]) -> None:
        cmd = msg.command
        src = (msg.get_srcSystem(), msg.get_srcComponent())
        payload = next((p for p in self.payloads if p.compid == tcomp), None)
        if payload is not None:
            if payload.mode == "silent":
                return
            result = self._payload_command(payload, msg, out)
            out.insert(0, (payload.compid, ACK(cmd, result, 0, 0, src[0], src[1])))
            return
        if tcomp not in (0, 1):
            return  # no such component here
        p = [msg.param1, msg.param2, msg.param3, msg.param4]
        if msg.get_type() == "COMMAND_INT":
            p += [msg.x / 1e7, msg.y / 1e7, msg.z]
        else:
            p += [msg.param5, msg.param6, msg.param7]
        p = [_finite(x) for x in p]  # NaN means "unset" in MAVLink; never let it reach int()
        after: list[Out] = []
        result = self._autopilot_command(cmd, p, after)
        out.append((1, ACK(cmd, result, 0, 0, src[0], src[1])))
        out += after

    def _autopilot_command(self, cmd: int, p: list[float], out: list[Out]) -> int:
        r = C
        if cmd == C.MAV_CMD_COMPONENT_ARM_DISARM:
            return self._arm(p[0] == 1.0, p[1] == 21196.0, out)
        if cmd == C.MAV_CMD_DO_SET_MODE:
            return r.MAV_RESULT_ACCEPTED if self._set_mode(int(p[1]), out) else r.MAV_RESULT_FAILED
        if cmd == C.MAV_CMD_MISSION_START:
            if len(self._items()) <= 1:
                return r.MAV_RESULT_FAILED
            if 1 <= int(p[0]) < len(self._items()):
                self.current_seq, self.started, self.complete = int(p[0]), False, False
            if not self._set_mode(self.modes["AUTO"], out):
                return r.MAV_RESULT_FAILED
            self.paused = False
            return r.MAV_RESULT_ACCEPTED
        if cmd == C.MAV_CMD_DO_PAUSE_CONTINUE:
            if self.mode != self.modes["AUTO"] or not self.started:
                return r.MAV_RESULT_FAILED
            self.paused = p[0] == 0
            return r.MAV_RESULT_ACCEPTED
        if cmd == C.MAV_CMD_DO_SET_MISSION_CURRENT:
            if not self._set_current(int(p[0]), out):
                return r.MAV_RESULT_DENIED
            if p[1] == 1:
                self.jumps = {}
            out.append((1, self._mission_current()))
            return r.MAV_RESULT_ACCEPTED
        if cmd in (C.MAV_CMD_REQUEST_MESSAGE, C.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES,
                   C.MAV_CMD_GET_HOME_POSITION):
            msg_id = {C.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES: C.MAVLINK_MSG_ID_AUTOPILOT_VERSION,
                      C.MAV_CMD_GET_HOME_POSITION: C.MAVLINK_MSG_ID_HOME_POSITION}.get(cmd, int(p[0]))
            reply = self._message_by_id(msg_id)
            if reply is None:
                return r.MAV_RESULT_UNSUPPORTED
            out.append((1, reply))
            return r.MAV_RESULT_ACCEPTED
        if cmd == C.MAV_CMD_SET_MESSAGE_INTERVAL:
            name = _STREAMABLE.get(int(p[0]))
            if name is None:
                return r.MAV_RESULT_UNSUPPORTED
            interval = p[1]
            if interval < 0:
                self.streams.pop(name, None)
            elif interval == 0:
                self.streams[name] = _DEFAULT_PERIODS[name]
            else:
                self.streams[name] = interval / 1e6
            return r.MAV_RESULT_ACCEPTED
        if cmd == C.MAV_CMD_NAV_TAKEOFF:
            if self.kind != "copter" or not self.armed or self.mode != self.modes["GUIDED"]:
                return r.MAV_RESULT_FAILED
            self.guided_target = replace(self.pos, alt=max(1.0, p[6]))
            return r.MAV_RESULT_ACCEPTED
        if cmd == C.MAV_CMD_NAV_RETURN_TO_LAUNCH:
            return r.MAV_RESULT_ACCEPTED if self._set_mode(self.modes["RTL"], out) else r.MAV_RESULT_FAILED
        if cmd == C.MAV_CMD_NAV_LAND and self.kind == "copter":
            return r.MAV_RESULT_ACCEPTED if self._set_mode(self.modes["LAND"], out) else r.MAV_RESULT_FAILED
        if cmd == C.MAV_CMD_DO_CHANGE_SPEED:
            if p[1] > 0:
                self.speed = min(p[1], MAX_SPEED)
            return r.MAV_RESULT_ACCEPTED
        if cmd == C.MAV_CMD_DO_REPOSITION:
            if self.mode != self.modes["GUIDED"] or not self.armed or not _valid_latlon(p[4], p[5]):
                return r.MAV_RESULT_FAILED
            self.guided_target = Position(lat=p[4], lon=p[5], alt=p[6])
            return r.MAV_RESULT_ACCEPTED
        if cmd == C.MAV_CMD_DO_SET_RELAY:
            self._do_command(Item(seq=0, frame=0, command=cmd, param1=p[0], param2=p[1]), out)
            return r.MAV_RESULT_ACCEPTED
        if cmd in (C.MAV_CMD_DO_DIGICAM_CONTROL, C.MAV_CMD_IMAGE_START_CAPTURE):
            out += self._capture(None)
            return r.MAV_RESULT_ACCEPTED
        if cmd == C.MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN and p[0] == 1:
            if self.armed:
                return r.MAV_RESULT_FAILED
            self.reboot_pending = True  # after the ACK has gone out, on the next advance
            return r.MAV_RESULT_ACCEPTED
        return r.MAV_RESULT_UNSUPPORTED

    def _payload_command(self, payload: _Payload, msg, out: list[Out]) -> int:
        cmd = msg.command
        if cmd == C.MAV_CMD_IMAGE_START_CAPTURE and payload.mav_type == C.MAV_TYPE_CAMERA:
            out += self._capture(payload.compid)
            return C.MAV_RESULT_ACCEPTED if payload.mode == "ok" else C.MAV_RESULT_FAILED
        if cmd == C.MAV_CMD_REQUEST_MESSAGE and int(msg.param1) == C.MAVLINK_MSG_ID_HEARTBEAT:
            out.append((payload.compid, self._payload_heartbeat(payload)))
            return C.MAV_RESULT_ACCEPTED
        return C.MAV_RESULT_UNSUPPORTED

    # -- outgoing messages ------------------------------------------------------------

    def _boot_ms(self) -> int:
        return int((self.sim_t - self.boot_t) * 1000) & 0xFFFFFFFF

    def _text(self, severity: int, text: str) -> Out:
        self.statustexts.append(text)
        return (1, mavlink.MAVLink_statustext_message(severity, text.encode()[:50], 0, 0))

    def _mission_current(self) -> mavlink.MAVLink_message:
        total = max(0, len(self._items()) - 1)  # ArduPilot's total excludes home
        mission_mode = 1 if self.mode == self.modes["AUTO"] else 0
        return mavlink.MAVLink_mission_current_message(
            self.current_seq, total, self.mission_state(), mission_mode)

    def _heartbeat(self) -> mavlink.MAVLink_message:
        # As ArduPilot fills it: only custom_mode really matters; GUIDED_ENABLED while the
        # position controller flies, never AUTO_ENABLED, manual input always.
        base = C.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | C.MAV_MODE_FLAG_MANUAL_INPUT_ENABLED
        if self.kind == "copter":
            base |= C.MAV_MODE_FLAG_STABILIZE_ENABLED
        if self.armed:
            base |= C.MAV_MODE_FLAG_SAFETY_ARMED
        if self.mode in (self.modes["AUTO"], self.modes["GUIDED"], self.modes["RTL"]):
            base |= C.MAV_MODE_FLAG_GUIDED_ENABLED
        status = C.MAV_STATE_ACTIVE if self.armed else C.MAV_STATE_STANDBY
        if self.battery <= 10.0:
            status = C.MAV_STATE_CRITICAL
        return mavlink.MAVLink_heartbeat_message(KINDS[self.kind], C.MAV_AUTOPILOT_ARDUPILOTMEGA,
                                                 base, self.mode, status, 3)

    def _payload_heartbeat(self, p: _Payload) -> mavlink.MAVLink_message:
        status = C.MAV_STATE_ACTIVE if p.mode == "ok" else C.MAV_STATE_CRITICAL
        return mavlink.MAVLink_heartbeat_message(p.mav_type, C.MAV_AUTOPILOT_INVALID, 0, 0, status, 3)

    def _sys_status(self) -> mavlink.MAVLink_message:
        s = C
        present = (s.MAV_SYS_STATUS_SENSOR_3D_GYRO | s.MAV_SYS_STATUS_SENSOR_3D_ACCEL
                   | s.MAV_SYS_STATUS_SENSOR_3D_MAG | s.MAV_SYS_STATUS_SENSOR_GPS
                   | s.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS | s.MAV_SYS_STATUS_SENSOR_BATTERY
                   | s.MAV_SYS_STATUS_AHRS | s.MAV_SYS_STATUS_PREARM_CHECK)
        if self.kind == "copter":
            present |= s.MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE
        health = present
        if not self.ready:
            health &= ~(s.MAV_SYS_STATUS_SENSOR_GPS | s.MAV_SYS_STATUS_PREARM_CHECK | s.MAV_SYS_STATUS_AHRS)
        if self.battery <= 10.0:
            health &= ~s.MAV_SYS_STATUS_SENSOR_BATTERY
        volts = 14.0 + 2.8 * self.battery / 100.0
        amps = 15.0 if self.armed and not self.landed else 1.0 if self.armed else 0.3
        return mavlink.MAVLink_sys_status_message(
            present, present, health, 200, round(volts * 1000), round(amps * 100),
            round(self.battery), 0, 0, 0, 0, 0, 0, 0, 0, 0)

    def _global_position(self) -> mavlink.MAVLink_message:
        vn, ve, vd = self.vel
        return mavlink.MAVLink_global_position_int_message(
            self._boot_ms(), _clamp_int(self.pos.lat * 1e7), _clamp_int(self.pos.lon * 1e7),
            _clamp_int((self.pos.alt + self.home_amsl) * 1000), _clamp_int(self.pos.alt * 1000),
            _clamp_int(vn * 100, 16), _clamp_int(ve * 100, 16), _clamp_int(vd * 100, 16),
            round(_finite(self.heading) * 100) % 36000)

    def _home_position(self) -> mavlink.MAVLink_message:
        return mavlink.MAVLink_home_position_message(
            round(self.home.lat * 1e7), round(self.home.lon * 1e7), round(self.home_amsl * 1000),
            0.0, 0.0, 0.0, [1.0, 0.0, 0.0, 0.0], 0.0, 0.0, 0.0, 0)

    def _extended_sys_state(self) -> mavlink.MAVLink_message:
        landed = C.MAV_LANDED_STATE_ON_GROUND if self.landed else C.MAV_LANDED_STATE_IN_AIR
        return mavlink.MAVLink_extended_sys_state_message(C.MAV_VTOL_STATE_UNDEFINED, landed)

    def _autopilot_version(self) -> mavlink.MAVLink_message:
        caps = (C.MAV_PROTOCOL_CAPABILITY_MISSION_INT | C.MAV_PROTOCOL_CAPABILITY_MISSION_FLOAT
                | C.MAV_PROTOCOL_CAPABILITY_COMMAND_INT | C.MAV_PROTOCOL_CAPABILITY_MAVLINK2
                | C.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_GLOBAL_INT
                | C.MAV_PROTOCOL_CAPABILITY_MISSION_FENCE | C.MAV_PROTOCOL_CAPABILITY_MISSION_RALLY)
        version = (4 << 24) | (5 << 16) | (0 << 8) | 255  # 4.5.0 official
        return mavlink.MAVLink_autopilot_version_message(
            caps, version, 0, 0, 0, [0] * 8, [0] * 8, [0] * 8, 0, 0, 0x5354554200000000 | self.sysid,
            [0] * 18)

    def _message_by_id(self, msg_id: int) -> mavlink.MAVLink_message | None:
        builders = {
            C.MAVLINK_MSG_ID_HEARTBEAT: self._heartbeat,
            C.MAVLINK_MSG_ID_SYS_STATUS: self._sys_status,
            C.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: self._global_position,
            C.MAVLINK_MSG_ID_MISSION_CURRENT: self._mission_current,
            C.MAVLINK_MSG_ID_HOME_POSITION: self._home_position,
            C.MAVLINK_MSG_ID_EXTENDED_SYS_STATE: self._extended_sys_state,
            C.MAVLINK_MSG_ID_AUTOPILOT_VERSION: self._autopilot_version,
        }
        b = builders.get(msg_id)
        return b() if b is not None else None

    def _streams(self, out: list[Out]) -> None:
        floor = MIN_WALL_PERIOD_S * self.speedup
        for name, period in self.streams.items():
            due = self._due.get(name, self.boot_t)
            if self.sim_t + 1e-9 >= due:
                out.append((1, self._message_by_id(_STREAM_IDS[name])))
                self._due[name] = max(due + max(period, floor), self.sim_t)
        if self.sim_t + 1e-9 >= self._payload_due:
            self._payload_due = max(self._payload_due + max(1.0, floor), self.sim_t)
            out += [(p.compid, self._payload_heartbeat(p)) for p in self.payloads if p.mode != "silent"]


_STREAM_IDS = {
    "HEARTBEAT": C.MAVLINK_MSG_ID_HEARTBEAT, "SYS_STATUS": C.MAVLINK_MSG_ID_SYS_STATUS,
    "GLOBAL_POSITION_INT": C.MAVLINK_MSG_ID_GLOBAL_POSITION_INT,
    "MISSION_CURRENT": C.MAVLINK_MSG_ID_MISSION_CURRENT,
    "EXTENDED_SYS_STATE": C.MAVLINK_MSG_ID_EXTENDED_SYS_STATE,
    "HOME_POSITION": C.MAVLINK_MSG_ID_HOME_POSITION,
}
_STREAMABLE = {v: k for k, v in _STREAM_IDS.items() if k != "HEARTBEAT"}
_DEFAULT_PERIODS = {"SYS_STATUS": 1.0, "GLOBAL_POSITION_INT": 0.25, "MISSION_CURRENT": 1.0,
                    "EXTENDED_SYS_STATE": 1.0, "HOME_POSITION": 5.0}
