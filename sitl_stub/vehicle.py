"""One simulated ArduPilot 4.7 vehicle (copter or rover) and its payload components.

`SimVehicle` is free of I/O: `handle(msg, wall_now)` takes a decoded message addressed
to this system and `advance(sim_dt, wall_now)` moves simulated time on; both return the
`(compid, message)` pairs to send. Simulated time drives kinematics, delays and stream
rates; wall time drives only the mission-protocol timers (see mission_protocol).

Mission execution follows AP_Mission: one nav command and one DO command are loaded at a time;
when a nav command completes, the DO commands after it start (the first at once, the next when
it is done) while the following nav command runs, so a camera shot listed after a waypoint is
taken on reaching it. Every behaviour marked "measured" was checked on ArduPilot 4.7 SITL.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field, replace

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from sitl_stub import faults as F
from sitl_stub import storage
from sitl_stub.kinematics import Position, horizontal_distance, step_towards
from sitl_stub.mission_protocol import MISSION, Item, ListChanged, MissionServer
from sitl_stub.params import ParamTable

COPTER_MODES = {
    "STABILIZE": 0,
    "ALT_HOLD": 2,
    "AUTO": 3,
    "GUIDED": 4,
    "LOITER": 5,
    "RTL": 6,
    "LAND": 9,
    "POSHOLD": 16,
    "BRAKE": 17,
}
ROVER_MODES = {
    "MANUAL": 0,
    "ACRO": 1,
    "STEERING": 3,
    "HOLD": 4,
    "LOITER": 5,
    "AUTO": 10,
    "RTL": 11,
    "SMART_RTL": 12,
    "GUIDED": 15,
}
ROVER_INITIALISING = 16  # the mode a rover's heartbeat shows while it boots
KINDS = {"copter": mavlink.MAV_TYPE_QUADROTOR, "rover": mavlink.MAV_TYPE_GROUND_ROVER}
DEFAULT_SPEED = {"copter": 10.0, "rover": 4.0}

# Services that are the vehicle itself, not payloads with their own component.
NON_PAYLOAD_SERVICES = frozenset({"fly", "drive", "radio", "nav", "move"})

MAX_SPEED = 50.0  # m/s; a hostile DO_CHANGE_SPEED cannot send a vehicle to orbit
SUB_STEP_S = 0.2  # largest simulated step, so fast time does not jump over waypoints
MIN_WALL_PERIOD_S = 0.05  # stream rates scale with speedup up to 20 Hz wall per stream
BOOT_TIME_S = 0.5  # simulated seconds of MAV_STATE_BOOT (4.7 SITL: about 2, 0.4 s wall at speedup 5)
PREARM_PERIOD_S = 30.0  # ArduPilot repeats failing pre-arm checks every 30 s
UPDATES_PER_STEP = 16  # mission updates per physics step: chains of instant commands finish at once
RTL_ALT_M = 15.0
CLIMB_RATE, SINK_RATE, LAND_RATE = 2.5, 1.5, 1.0
FLIGHT_DRAIN = {"copter": 100.0 / 1200.0, "rover": 100.0 / 3600.0}  # % per second moving
AUTO_OPTION_ARM, AUTO_OPTION_TAKEOFF = 1, 2  # copter AUTO_OPTIONS bits 0 and 1

ACK = mavlink.MAVLink_command_ack_message
C = mavlink  # short alias for MAV_CMD_* constants below

# modes that need a position estimate (Mode::requires_position / requires_GPS)
NEEDS_POSITION = {
    "copter": frozenset({"AUTO", "GUIDED", "LOITER", "RTL", "POSHOLD", "BRAKE"}),
    "rover": frozenset({"AUTO", "GUIDED", "RTL", "SMART_RTL", "LOITER"}),
}
COPTER_NOT_ARMABLE = frozenset({"RTL", "LAND"})  # and AUTO, unless AUTO_OPTIONS bit 0

# nav commands each vehicle's mode_auto starts; any other is skipped at once
NAV_SUPPORTED = {
    "copter": frozenset(
        {
            C.MAV_CMD_NAV_TAKEOFF,
            C.MAV_CMD_NAV_WAYPOINT,
            C.MAV_CMD_NAV_SPLINE_WAYPOINT,
            C.MAV_CMD_NAV_LOITER_UNLIM,
            C.MAV_CMD_NAV_LOITER_TIME,
            C.MAV_CMD_NAV_LOITER_TURNS,
            C.MAV_CMD_NAV_LAND,
            C.MAV_CMD_NAV_RETURN_TO_LAUNCH,
            C.MAV_CMD_NAV_DELAY,
        }
    ),
    "rover": frozenset(
        {
            C.MAV_CMD_NAV_WAYPOINT,
            C.MAV_CMD_NAV_LOITER_UNLIM,
            C.MAV_CMD_NAV_LOITER_TIME,
            C.MAV_CMD_NAV_LOITER_TURNS,
            C.MAV_CMD_NAV_RETURN_TO_LAUNCH,
            C.MAV_CMD_NAV_DELAY,
        }
    ),
}
# DO commands the vehicle's own verify_command knows; others report "Skipping invalid cmd #<id>"
DO_KNOWN = {
    "copter": frozenset(
        {
            C.MAV_CMD_CONDITION_DELAY,
            C.MAV_CMD_CONDITION_DISTANCE,
            C.MAV_CMD_CONDITION_YAW,
            C.MAV_CMD_DO_CHANGE_SPEED,
            C.MAV_CMD_DO_SET_HOME,
            C.MAV_CMD_DO_SET_ROI,
            C.MAV_CMD_DO_SET_ROI_LOCATION,
            C.MAV_CMD_DO_SET_ROI_NONE,
            C.MAV_CMD_DO_MOUNT_CONTROL,
            C.MAV_CMD_DO_GUIDED_LIMITS,
            C.MAV_CMD_DO_FENCE_ENABLE,
            C.MAV_CMD_DO_WINCH,
            C.MAV_CMD_DO_SPRAYER,
            C.MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW,
            C.MAV_CMD_DO_LAND_START,
            C.MAV_CMD_DO_RETURN_PATH_START,
            C.MAV_CMD_DO_AUX_FUNCTION,
        }
    ),
    "rover": frozenset(
        {
            C.MAV_CMD_CONDITION_DELAY,
            C.MAV_CMD_CONDITION_DISTANCE,
            C.MAV_CMD_DO_CHANGE_SPEED,
            C.MAV_CMD_DO_SET_HOME,
            C.MAV_CMD_DO_SET_ROI,
            C.MAV_CMD_DO_SET_REVERSE,
            C.MAV_CMD_DO_FENCE_ENABLE,
            C.MAV_CMD_DO_GUIDED_LIMITS,
            C.MAV_CMD_DO_AUX_FUNCTION,
        }
    ),
}
# nav commands flown as a waypoint: a mission change under them restarts them (mode_auto)
WP_LIKE = frozenset(
    {C.MAV_CMD_NAV_WAYPOINT, C.MAV_CMD_NAV_SPLINE_WAYPOINT, C.MAV_CMD_NAV_LOITER_UNLIM, C.MAV_CMD_NAV_LOITER_TIME}
)
CHANGE_WINDOW = 3  # AP_Mission_ChangeDetector compares the next three nav commands


def _finite(x: float) -> float:
    return x if math.isfinite(x) else 0.0


def _clamp_int(x: float, bits: int = 32) -> int:
    """Round and clamp to a signed field, so odd input can never break packing."""
    hi = (1 << (bits - 1)) - 1
    return max(-hi - 1, min(hi, round(_finite(x))))


def _valid_latlon(lat: float, lon: float) -> bool:
    return -90.0 <= lat <= 90.0 and -180.0 <= lon <= 180.0 and (lat, lon) != (0.0, 0.0)


def _executable(it: Item) -> Item:
    """The item with non-finite numbers read as 0 (a Float16 argument may read back inf)."""
    if all(math.isfinite(v) for v in (it.param1, it.param2, it.param3, it.param4, it.z)):
        return it
    return replace(
        it,
        param1=_finite(it.param1),
        param2=_finite(it.param2),
        param3=_finite(it.param3),
        param4=_finite(it.param4),
        z=_finite(it.z),
    )


def is_nav(command: int) -> bool:
    """AP_Mission::is_nav_cmd: ids up to MAV_CMD_NAV_LAST, and the few nav commands past it."""
    return command <= C.MAV_CMD_NAV_LAST or command in (
        C.MAV_CMD_NAV_SET_YAW_SPEED,
        C.MAV_CMD_NAV_SCRIPT_TIME,
        C.MAV_CMD_NAV_ATTITUDE_TIME,
    )


def _hold_seconds(kind: str, p1: float) -> float:
    """A waypoint's or loiter's delay: Rover reads p1 as int16 (so 65535 is no delay), Copter as uint16."""
    if kind == "rover" and p1 >= 32768:
        return 0.0
    return p1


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
    `link` overrides the fleet's default link URL for this vehicle; `boot_time` (simulated
    seconds of MAV_STATE_BOOT) the fleet's.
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
    boot_time: float | None = None

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise F.StubConfigError(f"vehicle kind must be copter or rover, got {self.kind!r}")
        if not 1 <= self.sysid <= 255:
            raise F.StubConfigError(f"sysid must be 1..255, got {self.sysid!r}")
        if self.speed is not None and not self.speed > 0:
            raise F.StubConfigError(f"speed must be > 0, got {self.speed!r}")
        if self.boot_time is not None and not self.boot_time >= 0:
            raise F.StubConfigError(f"boot_time must be >= 0, got {self.boot_time!r}")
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
    booting: bool = False
    system_status: int = mavlink.MAV_STATE_STANDBY


@dataclass(kw_only=True)
class FaultState:
    """The faults currently acting on one vehicle (mutated by `apply`)."""

    link_down_until: float = -1.0
    loss: float = 0.0
    duplication: float = 0.0
    speed_factor: float = 1.0
    drain: float = 0.0
    blocked: dict[int, float] = field(default_factory=dict)
    deny_uploads: bool = False
    arm_refused: str = ""  # why arming is refused ("" when it is not)


@dataclass(kw_only=True)
class _Payload:
    service: str
    compid: int
    mav_type: int
    mode: str = "ok"  # ok | critical | silent


Out = tuple[int, mavlink.MAVLink_message]


class SimVehicle:
    """A simulated vehicle: state, command handling, mission execution, telemetry."""

    def __init__(
        self,
        spec: VehicleSpec,
        *,
        speedup: float = 1.0,
        ready_after: float = 3.0,
        legacy_requests: bool = False,
        boot_time: float = BOOT_TIME_S,
    ) -> None:
        self.spec = spec
        self.sysid = spec.sysid
        self.kind = spec.kind
        self.speedup = speedup
        self.ready_after = ready_after
        self.boot_time = spec.boot_time if spec.boot_time is not None else boot_time
        self.modes = COPTER_MODES if spec.kind == "copter" else ROVER_MODES
        self.mode_names = {v: k for k, v in self.modes.items()}
        self.home = Position(lat=spec.lat, lon=spec.lon, alt=0.0)
        self.home_amsl = spec.alt
        self.faults = FaultState()
        self.payloads = [
            _Payload(
                service=s,
                compid=c,
                mav_type=C.MAV_TYPE_CAMERA
                if s.startswith("cam")
                else C.MAV_TYPE_GIMBAL
                if s == "gimbal"
                else C.MAV_TYPE_ONBOARD_CONTROLLER,
            )
            for s, c in spec.component_map().items()
        ]
        self.protocol = MissionServer(sysid=spec.sysid, compid=1, legacy_requests=legacy_requests)
        self.sim_t = 0.0
        self.boot_count = 0
        self.statustexts: list[str] = []
        self.pos = self.home
        self.battery = 100.0
        self.cruise = spec.speed or DEFAULT_SPEED[self.kind]  # WPNAV_SPEED / WP_SPEED
        self.auto_options = 0  # copter AUTO_OPTIONS
        self.disarm_delay = 10.0  # copter DISARM_DELAY, seconds armed on the ground before disarming
        self.params = ParamTable(self.kind, self._param, self._set_param)
        self.reboot_pending = False
        self._boot(0.0)

    # -- lifecycle ----------------------------------------------------------------------

    def _boot(self, now: float) -> None:
        self.boot_t = now
        self.boot_count += 1
        self.mode = 0
        self.armed = False
        self.auto_armed = False
        self.pos = replace(self.pos, alt=0.0)  # a reboot in the air ends on the ground
        self.vel = (0.0, 0.0, 0.0)
        self.heading = 0.0
        self.battery_warned = 100.0
        self.speed = self.cruise
        self.guided_target: Position | None = None
        self.protocol.clear_all()
        self.protocol.booting = self.boot_time > 0
        self.home_is_set = False
        self._items_cache: tuple[int, tuple[Item, ...]] | None = None
        self._reset_mission()
        self.relays: dict[int, bool] = {}
        self.images = 0
        self.ground_since: float | None = None
        self.prearm_said = now
        # Copter streams nothing but its heartbeat until a GCS asks (SITL's SR0_* are 0); Rover's
        # SR0_* default to 1 Hz: it streams its groups once booted (both measured on 4.7 SITL)
        self.streams: dict[str, float] = {"HEARTBEAT": 1.0}  # msg name -> period in simulated seconds
        if self.kind == "rover":
            self.streams.update({name: 1.0 for group in _DATA_STREAMS.values() for name in group})
        self._due: dict[str, float] = {}
        self._payload_due = now

    def _reset_mission(self) -> None:
        """Everything AP_Mission knows of a run, as at boot."""
        self.mstate = "stopped"  # AP_Mission's state: stopped | running | complete
        self.paused = False
        self.waiting_to_start = False
        self.reached: list[int] = []
        self.blocked_said: set[int] = set()
        self._window: tuple | None = None
        self._mission_reset()

    def _mission_reset(self) -> None:
        """AP_Mission::reset: back to the first command, jump counts cleared; the state stays."""
        self.nav_idx: int | None = None
        self.nav_item: Item | None = None
        self.nav_loaded = False
        self.do_idx: int | None = None
        self.do_item: Item | None = None
        self.do_loaded = False
        self.do_all_done = False
        self.jumps: dict[int, int] = {}
        self._nav_start()
        self.do_timer: float | None = None
        self._reached_slot: int | None = None

    def _nav_start(self) -> None:
        self.nav_phase = "go"
        self.nav_timer: float | None = None
        self.nav_said = False
        self.nav_target: Position | None = None

    # -- queries ------------------------------------------------------------------------

    @property
    def current_seq(self) -> int:
        """The current mission item (what MISSION_CURRENT reports; 0 when none is loaded)."""
        return self.nav_idx if self.nav_idx is not None else 0

    @property
    def started(self) -> bool:
        """Whether the mission has been started (and not reset to its beginning since)."""
        return self.mstate != "stopped" or self.nav_idx is not None

    @property
    def complete(self) -> bool:
        """AP_Mission has run its last command."""
        return self.mstate == "complete"

    @property
    def booting(self) -> bool:
        """Still in MAV_STATE_BOOT: the mission store is not up, the heartbeat says so."""
        return self.sim_t - self.boot_t < self.boot_time

    @property
    def ready(self) -> bool:
        """Whether the position estimate is ready (arming and position modes need it)."""
        return not self.booting and self.sim_t - self.boot_t >= self.ready_after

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
        if self.mstate == "complete":
            return C.MISSION_STATE_COMPLETE
        if self.mstate == "running" and self.mode == self.modes["AUTO"]:
            return C.MISSION_STATE_PAUSED if self.paused else C.MISSION_STATE_ACTIVE
        return C.MISSION_STATE_PAUSED if self.nav_idx is not None else C.MISSION_STATE_NOT_STARTED

    def system_status(self) -> int:
        """Heartbeat system_status, as each vehicle's GCS_MAVLINK fills it."""
        if self.booting:
            return C.MAV_STATE_BOOT if self.kind == "copter" else C.MAV_STATE_CALIBRATING
        if self.battery <= 10.0:
            return C.MAV_STATE_CRITICAL
        if self.kind == "copter":
            return C.MAV_STATE_ACTIVE if self.armed else C.MAV_STATE_STANDBY
        # Rover: an armed rover with no position is in EKF failsafe; HOLD is standby; any other mode active
        if self.armed and not self.ready:
            return C.MAV_STATE_CRITICAL
        return C.MAV_STATE_STANDBY if self.mode == self.modes["HOLD"] else C.MAV_STATE_ACTIVE

    def snapshot(self) -> VehicleState:
        """A frozen copy of the state for tests and the demo."""
        return VehicleState(
            sysid=self.sysid,
            name=self.spec.name,
            kind=self.kind,
            mode=self.mode,
            mode_name=self.mode_names.get(self.mode, str(self.mode)),
            armed=self.armed,
            landed=self.landed,
            ready=self.ready,
            position=self.pos,
            battery=self.battery,
            speed=self.speed,
            mission=self.protocol.items(MISSION),
            fence=self.protocol.items(C.MAV_MISSION_TYPE_FENCE),
            rally=self.protocol.items(C.MAV_MISSION_TYPE_RALLY),
            current_seq=self.current_seq,
            mission_state=self.mission_state(),
            reached=tuple(self.reached),
            relays=dict(self.relays),
            images=self.images,
            boot_count=self.boot_count,
            payload_modes={p.service: p.mode for p in self.payloads},
            statustexts=tuple(self.statustexts),
            booting=self.booting,
            system_status=self.system_status(),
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
            case F.ArmRefused(reason=why):
                fs.arm_refused = why
            case F.MissionDenied(on=on):
                fs.deny_uploads = on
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
        self.protocol.booting = self.booting
        step = self.protocol.tick(wall_now)
        out += [(1, m) for m in step.send]
        out += [self._text(sev, t) for sev, t in step.texts]
        self._streams(out)
        return out

    def _physics(self, h: float, out: list[Out]) -> None:
        if not self.home_is_set and self.ready:
            self._set_home(out)
        moving = False
        modes = self.modes
        if not self.armed:
            self.auto_armed = False  # Copter::update_auto_armed: a MISSION_START while disarmed does not last
        if self.mode == modes["AUTO"]:
            if self.waiting_to_start and self.ready:
                self.waiting_to_start = False
                self._resume(out)
            if self.mstate == "running":
                self._check_mission_change(out)
        if self.armed:
            if self.mode == modes["AUTO"]:
                if self.kind == "copter" and not self.landed:
                    self.auto_armed = True
                if (
                    self.mstate == "running"
                    and not self.paused
                    and not self.waiting_to_start
                    and (self.kind == "rover" or self.auto_armed)
                ):
                    moving = self._auto_motion(h, out)
                    self._run_updates(out)
            elif self.mode == modes.get("GUIDED") and self.guided_target is not None:
                moving = not self._goto(self.guided_target, h)
            elif self.mode == modes["RTL"]:
                moving = self._rtl(h, out)
            elif self.kind == "copter" and self.mode == modes["LAND"]:
                moving = self._land(h, out)
        if not moving:
            self.vel = (0.0, 0.0, 0.0)
        self._auto_disarm(out)
        self._prearm(out)
        self._battery(h, moving, out)

    def _set_home(self, out: list[Out]) -> None:
        """The position estimate is ready: home is set, item 0 reads it, HOME_POSITION goes out once."""
        self.home_is_set = True
        self.protocol.home_set(
            Item(
                seq=0,
                frame=C.MAV_FRAME_GLOBAL,
                command=C.MAV_CMD_NAV_WAYPOINT,
                x=round(self.home.lat * 1e7),
                y=round(self.home.lon * 1e7),
                z=self.home_amsl,
            )
        )
        self._items_cache = None
        out.append((1, self._home_position()))
        out.append(
            (
                1,
                mavlink.MAVLink_gps_global_origin_message(
                    round(self.home.lat * 1e7),
                    round(self.home.lon * 1e7),
                    round(self.home_amsl * 1000),
                    round(self.sim_t * 1e6),
                ),
            )
        )

    def _auto_disarm(self, out: list[Out]) -> None:
        # Copter disarms itself after DISARM_DELAY seconds armed on the ground (measured: also
        # armed in AUTO waiting for MISSION_START, or in STABILIZE with the throttle down)
        if self.kind != "copter" or not self.armed or not self.landed or self.disarm_delay <= 0:
            self.ground_since = None
            return
        climbing = self.vel[2] < -0.01
        if climbing:
            self.ground_since = None
            return
        if self.ground_since is None:
            self.ground_since = self.sim_t
        elif self.sim_t - self.ground_since >= self.disarm_delay - 1e-9:
            self._disarm(out)

    def _prearm(self, out: list[Out]) -> None:
        if (
            self.kind == "copter"
            and not self.armed
            and not self.booting
            and not self.ready
            and self.sim_t - self.prearm_said >= PREARM_PERIOD_S
        ):
            self.prearm_said = self.sim_t
            out.append(self._text(C.MAV_SEVERITY_CRITICAL, "PreArm: Need Position Estimate"))

    def _battery(self, h: float, moving: bool, out: list[Out]) -> None:
        flying = self.armed and (moving or not self.landed)
        rate = (FLIGHT_DRAIN[self.kind] if flying else 0.0) + self.faults.drain
        self.battery = max(0.0, self.battery - rate * h)
        for level, text in ((20.0, "Battery 1 is low"), (10.0, "Battery 1 is critical")):
            if self.battery <= level < self.battery_warned:
                self.battery_warned = level
                out.append(self._text(C.MAV_SEVERITY_CRITICAL if level < 20 else C.MAV_SEVERITY_WARNING, text))
                if level < 20 and self.armed:
                    # ArduPilot's default battery failsafe: land a copter, hold a rover.
                    self._change_mode(self.modes["LAND"] if self.kind == "copter" else self.modes["HOLD"], out)

    def _move(self, target: Position, h: float, stop_short_m: float = 0.0):
        if self.kind == "rover":
            target = replace(target, alt=0.0)
        m = step_towards(
            self.pos,
            target,
            dt=h,
            speed=self.speed * self.faults.speed_factor,
            climb_rate=CLIMB_RATE,
            sink_rate=SINK_RATE,
            stop_short_m=stop_short_m,
        )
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
            m = step_towards(
                self.pos, replace(self.pos, alt=0.0), dt=h, speed=0.0, climb_rate=CLIMB_RATE, sink_rate=LAND_RATE
            )
            self.pos, self.vel = m.position, (0.0, 0.0, m.vd)
        if self.landed and self.armed:
            # ArduPilot disarms on its own once a landing completes.
            self.pos = replace(self.pos, alt=0.0)
            self._disarm(out)
        return moved

    def _disarm(self, out: list[Out]) -> None:
        self.armed = False
        self.auto_armed = False
        self.ground_since = None
        out.append(
            self._text(C.MAV_SEVERITY_INFO, "Disarming motors" if self.kind == "copter" else "Throttle disarmed")
        )
        if self.kind == "copter":
            # Copter resets its mission on disarming: in AUTO it starts again from the first
            # command (measured after a final NAV_LAND: MISSION_CURRENT seq 1, ACTIVE, no
            # MISSION_ITEM_REACHED for the landing)
            self._mission_reset()
            running = self.mode == self.modes["AUTO"] and self.mstate == "running"
            if running and not self._advance_nav(1, out):
                self._complete(out)

    # -- mission execution (AP_Mission) ---------------------------------------------------

    def _items(self) -> tuple[Item, ...]:
        version = self.protocol.version
        if self._items_cache is None or self._items_cache[0] != version:
            self._items_cache = (version, tuple(_executable(it) for it in self.protocol.items(MISSION)))
        return self._items_cache[1]

    def _next_cmd(self, idx: int, *, increment: bool = True) -> tuple[int, Item] | None:
        """AP_Mission::get_next_cmd: the command at or after `idx`, DO_JUMPs followed."""
        items = self._items()
        jumps = self.jumps if increment else dict(self.jumps)
        for _ in range(256):
            if not 1 <= idx < len(items):
                return None
            it = items[idx]
            if it.command != C.MAV_CMD_DO_JUMP:
                return idx, it
            target, times = int(it.param1), int(it.param2)
            run = jumps.get(idx, 0)
            if (times < 0 or run < times) and 1 <= target < len(items):
                jumps[idx] = run + 1
                idx = target
            else:
                idx += 1
        return None

    def _start(self, out: list[Out]) -> None:
        """AP_Mission::start: from the first command."""
        self.mstate = "running"
        self._mission_reset()
        if not self._advance_nav(1, out):
            self._complete(out)

    def _resume(self, out: list[Out]) -> None:
        """AP_Mission::resume (MIS_RESTART 0): go on from the loaded command, restarting it."""
        if self.mstate == "complete" or (self.mstate == "stopped" and self.nav_idx is None):
            self._start(out)
            return
        self.mstate = "running"
        idx = self.do_idx if self.do_loaded and self.do_idx is not None else self.nav_idx
        if idx is not None and not self._advance_nav(idx, out):
            self._complete(out)

    def _advance_nav(self, start: int, out: list[Out]) -> bool:
        """AP_Mission::advance_current_nav_cmd: start the first DO passed, then the next nav command."""
        self.do_idx, self.do_item, self.do_loaded, self.do_all_done = None, None, False, False
        idx = max(1, start)
        for _ in range(255):
            nxt = self._next_cmd(idx)
            if nxt is None:
                return False
            i, it = nxt
            if is_nav(it.command):
                self.nav_idx, self.nav_item = i, it
                if self._start_nav(i, it, out):
                    self.nav_loaded = True
                    break
            elif not self.do_loaded:
                self.do_idx, self.do_item, self.do_loaded = i, it, True
                self._start_do(i, it, out)
            idx = i + 1
        else:
            return False
        if not self.do_loaded:
            self.do_all_done = True
        self._window = self._nav_window()
        return True

    def _advance_do(self, out: list[Out]) -> None:
        """AP_Mission::advance_current_do_cmd: the next DO command before the next nav command."""
        if self.do_all_done:
            return
        nxt = self._next_cmd(1 if self.do_idx is None else self.do_idx + 1)
        if nxt is None or is_nav(nxt[1].command):
            self.do_all_done = True
            return
        self.do_idx, self.do_item = nxt
        self.do_loaded = True
        self._start_do(nxt[0], nxt[1], out)

    def _update(self, out: list[Out]) -> None:
        """AP_Mission::update, once: verify the nav command (then advance), then the DO command."""
        if self.mstate != "running" or self.protocol.count(MISSION) == 0:
            return
        if not self.nav_loaded or self.nav_idx is None:
            if not self._advance_nav(1 if self.nav_idx is None else self.nav_idx + 1, out):
                self._complete(out)
                return
        elif self._verify_nav(out):
            self.nav_loaded = False
            if not self._advance_nav(self.nav_idx + 1, out):
                self._complete(out)
                return
        if not self.do_loaded:
            self._advance_do(out)
        elif self._verify_do(out):
            self.do_loaded = False

    def _run_updates(self, out: list[Out]) -> None:
        # ArduPilot runs its mission at 50-400 Hz: a chain of instant commands ends within one
        # physics step here. MISSION_ITEM_REACHED is a single deferred slot on ArduPilot, so of
        # the commands completing in one update only the last is reported (measured: a NAV_DELAY
        # followed by DO_CHANGE_SPEED reports only the latter).
        for _ in range(UPDATES_PER_STEP):
            before = (self.nav_idx, self.nav_loaded, self.do_idx, self.do_loaded, self.mstate)
            self._update(out)
            if self._reached_slot is not None:
                seq, self._reached_slot = self._reached_slot, None
                self.reached.append(seq)
                out.append((1, mavlink.MAVLink_mission_item_reached_message(seq)))
            if before == (self.nav_idx, self.nav_loaded, self.do_idx, self.do_loaded, self.mstate):
                return

    def _complete(self, out: list[Out]) -> None:
        """AP_Mission::complete and the vehicle's exit_mission."""
        self.mstate = "complete"
        self.nav_loaded = False
        if self.kind == "rover":
            out.append(self._text(C.MAV_SEVERITY_NOTICE, "Mission Complete"))  # and stays in AUTO, stopped
        elif self.armed and self.landed:
            self._disarm(out)  # landed at the end: safe to disarm (no text on Copter otherwise; it hovers)

    def _say_start(self, i: int, it: Item, out: list[Out]) -> None:
        name = storage.mission_text(it.command)
        if name is not None:
            out.append(self._text(C.MAV_SEVERITY_INFO, f"Mission: {i} {name}"))

    def _start_nav(self, i: int, it: Item, out: list[Out]) -> bool:
        self._say_start(i, it, out)
        self._nav_start()
        if it.command not in NAV_SUPPORTED[self.kind]:
            return False  # mode_auto cannot run it: the mission moves on (rover: takeoff, land)
        cmd = it.command
        if cmd == C.MAV_CMD_NAV_TAKEOFF:
            alt = self._target_of(it).alt
            self.nav_target = replace(self.pos, alt=max(alt, self.pos.alt + (1.0 if self.landed else 0.0)))
        elif cmd == C.MAV_CMD_NAV_DELAY:
            seconds = it.param1 if it.param1 > 0 else 0.0  # an absolute UTC time is not simulated
            self.nav_timer = self.sim_t
            out.append(self._text(C.MAV_SEVERITY_INFO, f"Delaying {int(seconds)} sec"))
        elif cmd == C.MAV_CMD_NAV_RETURN_TO_LAUNCH:
            self.nav_phase = "rtl"
        elif cmd == C.MAV_CMD_NAV_LAND and it.x == 0 and it.y == 0:
            self.nav_phase = "descend"
        else:
            self.nav_target = self._target_of(it)
        return True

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

    def _auto_motion(self, h: float, out: list[Out]) -> bool:
        """Fly or drive towards what the loaded nav command asks; True while moving."""
        it = self.nav_item
        if it is None or not self.nav_loaded:
            return False
        cmd, seq = it.command, self.nav_idx
        if self.nav_phase == "rtl":
            return self._rtl(h, out)
        if cmd == C.MAV_CMD_NAV_DELAY:
            return False
        if cmd == C.MAV_CMD_NAV_TAKEOFF:
            return not self._goto(self.nav_target, h)
        if cmd == C.MAV_CMD_NAV_LAND:
            if self.nav_phase == "go":
                if self._goto(replace(self.nav_target, alt=self.pos.alt), h):
                    self.nav_phase = "descend"
                return True
            return self._land(h, out)
        if self.nav_phase != "go":
            return False
        target = self.nav_target
        short = self.faults.blocked.get(seq, 0.0)
        arrived = self._goto(target, h, short)
        if short:
            remaining = horizontal_distance(self.pos, target)
            if remaining <= short + 0.01 and seq not in self.blocked_said:
                self.blocked_said.add(seq)
                out.append(self._text(C.MAV_SEVERITY_WARNING, f"Way blocked: stopped {remaining:.0f}m short of #{seq}"))
        elif arrived:
            self.nav_phase = "hold"
            self.nav_timer = self.sim_t
            self._arrived(out)
            return False
        return True

    def _arrived(self, out: list[Out]) -> None:
        it, seq = self.nav_item, self.nav_idx
        if self.kind == "rover" and it.command in WP_LIKE:
            hold = 0.0 if it.command == C.MAV_CMD_NAV_LOITER_UNLIM else _hold_seconds("rover", it.param1)
            text = f"Reached waypoint #{seq}" + (f". Loiter for {int(hold)} seconds" if hold > 0 else "")
            out.append(self._text(C.MAV_SEVERITY_INFO, text))

    def _verify_nav(self, out: list[Out]) -> bool:
        it, seq = self.nav_item, self.nav_idx
        cmd = it.command
        done = False
        if cmd == C.MAV_CMD_NAV_TAKEOFF:
            done = self.pos.alt >= self.nav_target.alt - 0.01
        elif cmd == C.MAV_CMD_NAV_DELAY:
            done = self.sim_t - self.nav_timer > max(0.0, it.param1) - 1e-9
        elif cmd in (C.MAV_CMD_NAV_LAND, C.MAV_CMD_NAV_LOITER_UNLIM):
            return False  # a copter's landing ends in disarming; an unlimited loiter never ends
        elif cmd == C.MAV_CMD_NAV_RETURN_TO_LAUNCH:
            if self.kind == "copter":
                return False  # lands and disarms, like a landing
            done = horizontal_distance(self.pos, self.home) <= 0.01
        elif self.nav_phase == "hold":
            if cmd == C.MAV_CMD_NAV_LOITER_TURNS:
                radius = max(abs(it.param3), 1.0)
                hold = max(0.0, it.param1) * 2 * math.pi * radius / max(self.speed, 0.1)
            else:
                hold = _hold_seconds(self.kind, it.param1)
            done = self.sim_t - self.nav_timer >= hold - 1e-9
            if done and self.kind == "copter" and cmd in WP_LIKE:
                out.append(self._text(C.MAV_SEVERITY_INFO, f"Reached command #{seq}"))
            if done and self.kind == "rover" and cmd == C.MAV_CMD_NAV_LOITER_TIME:
                out.append(self._text(C.MAV_SEVERITY_WARNING, "Finished active loiter"))
        if done:
            self._reached_slot = seq
        return done

    def _start_do(self, i: int, it: Item, out: list[Out]) -> None:
        self._say_start(i, it, out)
        self.do_timer = self.sim_t
        cmd = it.command
        if cmd == C.MAV_CMD_DO_CHANGE_SPEED:
            if it.param2 > 0:
                self.speed = min(it.param2, MAX_SPEED)
                if self.kind == "rover":
                    out.append(self._text(C.MAV_SEVERITY_INFO, f"speed: {it.param2:.1f} m/s"))
        elif cmd == C.MAV_CMD_DO_SET_RELAY:
            n, v = int(it.param1), it.param2
            self.relays[n] = (not self.relays.get(n, False)) if v == 2 else bool(v)
        elif cmd == C.MAV_CMD_DO_DIGICAM_CONTROL:
            if it.x == 1:  # shooting_cmd: AP_Camera takes a picture only for 1
                out += self._capture(None)
        elif cmd == C.MAV_CMD_IMAGE_START_CAPTURE:
            out += self._capture(None)  # one picture per command (an interval series is not simulated)
        # Other DO commands are accepted and have no simulated effect.

    def _verify_do(self, out: list[Out]) -> bool:
        it, seq = self.do_item, self.do_idx
        cmd = it.command
        if cmd in storage.SELF_VERIFIED:
            return True  # AP_Mission's own: done, and no MISSION_ITEM_REACHED
        if cmd == C.MAV_CMD_CONDITION_DELAY:
            done = self.sim_t - self.do_timer > max(0.0, it.param1) - 1e-9
        elif cmd == C.MAV_CMD_CONDITION_DISTANCE:
            target = self.nav_target
            done = target is None or horizontal_distance(self.pos, target) < it.param1
        elif cmd == C.MAV_CMD_CONDITION_YAW:
            done = self.sim_t - self.do_timer >= 1.0  # the turn itself is not simulated
        elif cmd in DO_KNOWN[self.kind]:
            done = True
        else:
            out.append(self._text(C.MAV_SEVERITY_WARNING, f"Skipping invalid cmd #{cmd}"))
            done = True
        if done:
            self._reached_slot = seq
        return done

    def _nav_window(self) -> tuple:
        """The nav commands from the current one on, as AP_Mission_ChangeDetector watches them."""
        if self.nav_idx is None:
            return ()
        out, idx = [], self.nav_idx
        while len(out) < CHANGE_WINDOW:
            nxt = self._next_cmd(idx, increment=False)
            while nxt is not None and not is_nav(nxt[1].command):
                nxt = self._next_cmd(nxt[0] + 1, increment=False)
            if nxt is None:
                break
            out.append(replace(nxt[1], current=0))
            idx = nxt[0] + 1
        return (self.nav_idx, tuple(out))

    def _check_mission_change(self, out: list[Out]) -> None:
        # Items are written as they arrive: when the commands ahead change under a waypoint,
        # mode_auto restarts the current index from the new list (measured texts).
        if self._items_cache is not None and self._items_cache[0] == self.protocol.version:
            return
        window = self._nav_window()
        if window == self._window:
            return
        old, self._window = self._window, window
        if old is None or not old or old[0] != self.nav_idx or self.nav_item is None:
            return
        if self.nav_item.command not in WP_LIKE:
            return
        idx = self.nav_idx
        if idx == 0 or idx >= self.protocol.count(MISSION):
            out.append(self._text(C.MAV_SEVERITY_CRITICAL, "Auto mission changed but failed to restart command"))
            return
        out.append(self._text(C.MAV_SEVERITY_CRITICAL, "Auto mission changed, restarted command"))
        self.nav_loaded = False
        if not self._advance_nav(idx, out):
            self._complete(out)

    def _capture(self, compid: int | None) -> list[Out]:
        cams = [p for p in self.payloads if p.mav_type == C.MAV_TYPE_CAMERA and (compid is None or p.compid == compid)]
        cam = cams[0] if cams else None
        if cam is not None and cam.mode == "silent":
            return []  # a dead camera says nothing
        ok = cam is None or cam.mode == "ok"
        if ok:
            self.images += 1
        src = cam.compid if cam is not None else 1
        msg = mavlink.MAVLink_camera_image_captured_message(
            self._boot_ms(),
            0,
            1 if cam is None else cam.compid - C.MAV_COMP_ID_CAMERA + 1,
            _clamp_int(self.pos.lat * 1e7),
            _clamp_int(self.pos.lon * 1e7),
            _clamp_int((self.pos.alt + self.home_amsl) * 1000),
            _clamp_int(self.pos.alt * 1000),
            [1.0, 0.0, 0.0, 0.0],
            self.images,
            1 if ok else 0,
            b"",
        )
        return [(src, msg)]

    # -- incoming messages ------------------------------------------------------------

    def handle(self, msg: mavlink.MAVLink_message, wall_now: float) -> list[Out]:
        """Handle one decoded message whose target system is this vehicle (or broadcast)."""
        kind = msg.get_type()
        tcomp = getattr(msg, "target_component", 0)
        out: list[Out] = []
        if kind.startswith("MISSION_") and kind != "MISSION_SET_CURRENT":
            writes = kind in ("MISSION_COUNT", "MISSION_WRITE_PARTIAL_LIST")
            if writes and self.faults.deny_uploads and tcomp in (0, 1):
                out.append(
                    (
                        1,
                        mavlink.MAVLink_mission_ack_message(
                            msg.get_srcSystem(),
                            msg.get_srcComponent(),
                            mavlink.MAV_MISSION_DENIED,
                            getattr(msg, "mission_type", MISSION),
                        ),
                    )
                )
                return out
            if tcomp in (0, 1):
                self.protocol.booting = self.booting
                self.protocol.running = self.mstate == "running" and self.mode == self.modes["AUTO"]
                self.protocol.nav_index = self.nav_idx
                step = self.protocol.handle(msg, wall_now)
                out += [(1, m) for m in step.send]
                out += [self._text(sev, t) for sev, t in step.texts]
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
        elif kind == "REQUEST_DATA_STREAM" and tcomp in (0, 1):
            self._request_data_stream(msg.req_stream_id, msg.req_message_rate, msg.start_stop)
        elif kind == "TIMESYNC" and msg.tc1 == 0 and tcomp in (0, 1):
            out.append(
                (
                    1,
                    mavlink.MAVLink_timesync_message(
                        round(self.sim_t * 1e9), msg.ts1, msg.get_srcSystem(), msg.get_srcComponent()
                    ),
                )
            )
        elif (
            kind == "SET_POSITION_TARGET_GLOBAL_INT"
            and tcomp in (0, 1)
            and self.mode == self.modes["GUIDED"]
            and self.armed
            and _valid_latlon(msg.lat_int / 1e7, msg.lon_int / 1e7)
        ):
            self.guided_target = Position(lat=msg.lat_int / 1e7, lon=msg.lon_int / 1e7, alt=_finite(msg.alt))
        return out

    def _on_list_changed(self, ev: ListChanged, out: list[Out]) -> None:
        if ev.mission_type != MISSION:
            return
        self._items_cache = None
        # A block the vehicle has met is on the route it was driving: a new list is the way round.
        for seq in self.blocked_said:
            self.faults.blocked.pop(seq, None)
        self.blocked_said.clear()
        # AP_Mission keeps its place (nav index, state) through uploads: a stopped mission
        # resumes at the same index of the new list; a running one is handled by the change check.

    def _param(self, name: str) -> float:
        return {
            "MAV_SYSID": self.sysid,
            "FRAME_CLASS": 1,
            "WPNAV_SPEED": self.cruise * 100,
            "WPNAV_SPEED_UP": CLIMB_RATE * 100,
            "WPNAV_SPEED_DN": SINK_RATE * 100,
            "WPNAV_RADIUS": 200,
            "RTL_ALT": RTL_ALT_M * 100,
            "BATT_CAPACITY": 5000,
            "MIS_TOTAL": self.protocol.count(MISSION),
            "WP_SPEED": self.cruise,
            "WP_RADIUS": 2,
            "AUTO_OPTIONS": self.auto_options,
            "DISARM_DELAY": self.disarm_delay,
            "FENCE_TOTAL": fence_total(self.protocol.count(C.MAV_MISSION_TYPE_FENCE)),
            "RALLY_TOTAL": self.protocol.count(C.MAV_MISSION_TYPE_RALLY),
        }[name]

    def _set_param(self, name: str, value: float) -> None:
        if name == "AUTO_OPTIONS":
            self.auto_options = int(value)
            return
        if name == "DISARM_DELAY":
            self.disarm_delay = float(max(0, min(127, int(value))))
            return
        cruise = value / 100 if name == "WPNAV_SPEED" else value
        if cruise > 0:
            self.cruise = self.speed = min(cruise, MAX_SPEED)

    def _set_current(self, seq: int, out: list[Out]) -> bool:
        """AP_Mission::set_current_cmd."""
        n = self.protocol.count(MISSION)
        if not 0 <= seq < n or n == 1:
            return False
        self.do_idx, self.do_item, self.do_loaded, self.do_all_done = None, None, False, False
        self.nav_loaded = False
        if seq == 0 or self.mstate == "complete":
            self.jumps = {}
            seq = max(seq, 1)
        if self.mstate != "running" or self.mode != self.modes["AUTO"]:
            # stopped or complete: move there, to be resumed from there
            idx = seq
            while True:
                nxt = self._next_cmd(idx)
                if nxt is None:
                    self.nav_idx = None
                    return False
                if is_nav(nxt[1].command):
                    self.nav_idx, self.nav_item = nxt
                    break
                if not self.do_loaded:
                    self.do_idx, self.do_item = nxt
                    self.do_loaded = True
                idx = nxt[0] + 1
            if not self.do_loaded:
                self.do_all_done = True
            self.mstate = "stopped"
            return True
        if not self._advance_nav(seq, out):
            self._complete(out)
            return False
        return True

    def _change_mode(self, custom_mode: int, out: list[Out]) -> None:
        """Leave the current mode for another (no checks): AUTO's exit stops the mission."""
        auto = self.modes["AUTO"]
        if self.mode == auto and custom_mode != auto and self.mstate == "running":
            self.mstate = "stopped"
        self.mode = custom_mode

    def _set_mode(self, custom_mode: int, out: list[Out]) -> bool:
        name = self.mode_names.get(custom_mode)
        if name is None:
            return False
        if name == self.mode_names[self.mode]:
            return True
        if self.armed and not self.ready and name in NEEDS_POSITION[self.kind]:
            # measured: Copter "Mode change to GUIDED failed: requires position"; Rover a bare
            # "Flight mode change failed" (arming before a position is possible in both)
            out.append(
                self._text(
                    C.MAV_SEVERITY_WARNING,
                    f"Mode change to {name} failed: requires position"
                    if self.kind == "copter"
                    else "Flight mode change failed",
                )
            )
            return False
        auto = self.modes["AUTO"]
        if custom_mode == auto:
            return self._enter_auto(out)
        if name == "GUIDED":
            self.guided_target = None
        self._change_mode(custom_mode, out)
        return True

    def _enter_auto(self, out: list[Out]) -> bool:
        if self.kind == "rover" and self.protocol.count(MISSION) <= 1:
            out.append(self._text(C.MAV_SEVERITY_NOTICE, "No Mission. Can't set AUTO."))
            out.append(self._text(C.MAV_SEVERITY_WARNING, "Flight mode change failed"))
            return False
        if self.kind == "copter" and self.armed and self.landed and not self._starts_with_takeoff():
            out.append(self._text(C.MAV_SEVERITY_CRITICAL, "Auto: Missing Takeoff Cmd"))
            return False
        self._change_mode(self.modes["AUTO"], out)
        if self.protocol.count(MISSION) <= 1:
            return True  # Copter accepts AUTO with no mission (measured); nothing runs
        # the mission starts (or resumes) on entering AUTO, armed or not, once there is an origin
        if self.ready:
            self._resume(out)
        else:
            self.waiting_to_start = True
        return True

    def _starts_with_takeoff(self) -> bool:
        """AP_Mission::starts_with_takeoff_cmd: the next nav command (NAV_DELAYs skipped) takes off."""
        idx = self.nav_idx if self.nav_idx is not None and self.mstate != "complete" else 1
        for _ in range(16):
            nxt = self._next_cmd(idx, increment=False)
            while nxt is not None and not is_nav(nxt[1].command):
                nxt = self._next_cmd(nxt[0] + 1, increment=False)
            if nxt is None:
                return False
            if nxt[1].command == C.MAV_CMD_NAV_TAKEOFF:
                return True
            if nxt[1].command != C.MAV_CMD_NAV_DELAY:
                return False
            idx = nxt[0] + 1
        return False

    def _arm(self, arm: bool, force: bool, out: list[Out]) -> int:
        if not arm:
            if not self.armed:
                return C.MAV_RESULT_ACCEPTED
            if not self.landed and not force:
                return C.MAV_RESULT_FAILED
            self._disarm(out)
            return C.MAV_RESULT_ACCEPTED
        if self.armed:
            return C.MAV_RESULT_ACCEPTED
        name = self.mode_names[self.mode]
        why = None
        if self.booting:
            why = "Gyros inconsistent"  # what 4.7 SITL says when armed too early
        elif self.kind == "copter" and not self.ready and name in NEEDS_POSITION["copter"]:
            why = "Need Position Estimate"
        elif self.kind == "rover" and not self.ready and name in NEEDS_POSITION["rover"]:
            why = "AHRS: not using configured AHRS type"  # Rover's words for it (measured, in AUTO)
        elif self.kind == "copter" and name == "AUTO" and self.protocol.count(MISSION) <= 1:
            why = "Mode requires mission"
        elif self.kind == "copter" and (
            name in COPTER_NOT_ARMABLE or (name == "AUTO" and not self.auto_options & AUTO_OPTION_ARM)
        ):
            why = f"{name} mode not armable"
        if why is None and self.faults.arm_refused:
            why = self.faults.arm_refused
        if why is not None and not force:
            out.append(self._text(C.MAV_SEVERITY_CRITICAL, f"Arm: {why}"))
            return C.MAV_RESULT_FAILED
        self.armed = True
        self.ground_since = None
        out.append(self._text(C.MAV_SEVERITY_INFO, "Arming motors" if self.kind == "copter" else "Throttle armed"))
        if self.kind == "copter" and name == "AUTO" and self.auto_options & AUTO_OPTION_TAKEOFF:
            self.auto_armed = True  # AUTO_OPTIONS bit 1: take off without raising the throttle
        return C.MAV_RESULT_ACCEPTED

    def _mission_start(self, first: int, out: list[Out]) -> int:
        if self.protocol.count(MISSION) <= 1:
            return C.MAV_RESULT_FAILED
        if 1 <= first < self.protocol.count(MISSION) and self.mode != self.modes["AUTO"]:
            self._set_current(first, out)
        if not self._set_mode(self.modes["AUTO"], out):
            return C.MAV_RESULT_FAILED
        if self.kind == "copter":
            self.auto_armed = True  # the copter takes off without the pilot's throttle
        if self.mstate != "running" and not self.waiting_to_start:
            self._resume(out)
        self.paused = False
        return C.MAV_RESULT_ACCEPTED

    def _request_data_stream(self, stream_id: int, rate_hz: int, start_stop: int) -> None:
        names = (
            _DATA_STREAMS.get(stream_id, ())
            if stream_id != C.MAV_DATA_STREAM_ALL
            else tuple(n for group in _DATA_STREAMS.values() for n in group)
        )
        for name in names:
            if start_stop == 0 or rate_hz <= 0:
                self.streams.pop(name, None)
            else:
                self.streams[name] = 1.0 / rate_hz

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
            p += [float(msg.x), float(msg.y), msg.z]  # x, y raw: a position divides them itself
        else:
            p += [msg.param5, msg.param6, msg.param7]
        p = [_finite(x) for x in p]  # NaN means "unset" in MAVLink; never let it reach int()
        if msg.get_type() == "COMMAND_INT" and cmd != C.MAV_CMD_DO_DIGICAM_CONTROL:
            p[4], p[5] = p[4] / 1e7, p[5] / 1e7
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
            return self._mission_start(int(p[0]), out)
        if cmd == C.MAV_CMD_DO_PAUSE_CONTINUE:
            if self.mode != self.modes["AUTO"] or self.mstate != "running":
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
        if cmd in (C.MAV_CMD_REQUEST_MESSAGE, C.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES, C.MAV_CMD_GET_HOME_POSITION):
            msg_id = {
                C.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES: C.MAVLINK_MSG_ID_AUTOPILOT_VERSION,
                C.MAV_CMD_GET_HOME_POSITION: C.MAVLINK_MSG_ID_HOME_POSITION,
            }.get(cmd, int(p[0]))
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
                self.streams[name] = interval / 1e6  # in the vehicle's own (simulated) time
            return r.MAV_RESULT_ACCEPTED
        if cmd == C.MAV_CMD_NAV_TAKEOFF:
            if self.kind != "copter" or not self.armed or self.mode != self.modes["GUIDED"]:
                return r.MAV_RESULT_FAILED
            self.guided_target = replace(self.pos, alt=max(1.0, p[6]))
            self.auto_armed = True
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
            n = int(p[0])
            self.relays[n] = (not self.relays.get(n, False)) if p[1] == 2 else bool(p[1])
            return r.MAV_RESULT_ACCEPTED
        if cmd == C.MAV_CMD_DO_DIGICAM_CONTROL:
            if p[4] == 1:  # param5 (x of COMMAND_INT): shoot only for 1
                out += self._capture(None)
            return r.MAV_RESULT_ACCEPTED
        if cmd == C.MAV_CMD_IMAGE_START_CAPTURE:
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
        return mavlink.MAVLink_mission_current_message(self.current_seq, total, self.mission_state(), mission_mode)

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
        mode = ROVER_INITIALISING if self.kind == "rover" and self.booting else self.mode
        return mavlink.MAVLink_heartbeat_message(
            KINDS[self.kind], C.MAV_AUTOPILOT_ARDUPILOTMEGA, base, mode, self.system_status(), 3
        )

    def _payload_heartbeat(self, p: _Payload) -> mavlink.MAVLink_message:
        status = C.MAV_STATE_ACTIVE if p.mode == "ok" else C.MAV_STATE_CRITICAL
        return mavlink.MAVLink_heartbeat_message(p.mav_type, C.MAV_AUTOPILOT_INVALID, 0, 0, status, 3)

    def _sys_status(self) -> mavlink.MAVLink_message:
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
        )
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
            present,
            present,
            health,
            200,
            round(volts * 1000),
            round(amps * 100),
            round(self.battery),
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

    def _global_position(self) -> mavlink.MAVLink_message:
        vn, ve, vd = self.vel
        return mavlink.MAVLink_global_position_int_message(
            self._boot_ms(),
            _clamp_int(self.pos.lat * 1e7),
            _clamp_int(self.pos.lon * 1e7),
            _clamp_int((self.pos.alt + self.home_amsl) * 1000),
            _clamp_int(self.pos.alt * 1000),
            _clamp_int(vn * 100, 16),
            _clamp_int(ve * 100, 16),
            _clamp_int(vd * 100, 16),
            round(_finite(self.heading) * 100) % 36000,
        )

    def _gps_raw(self) -> mavlink.MAVLink_message:
        fix = C.GPS_FIX_TYPE_3D_FIX if self.ready else C.GPS_FIX_TYPE_NO_FIX
        speed = math.hypot(self.vel[0], self.vel[1])
        return mavlink.MAVLink_gps_raw_int_message(
            round(self.sim_t * 1e6),
            fix,
            _clamp_int(self.pos.lat * 1e7),
            _clamp_int(self.pos.lon * 1e7),
            _clamp_int((self.pos.alt + self.home_amsl) * 1000),
            121,
            200,
            min(65534, round(speed * 100)),
            round(_finite(self.heading) * 100) % 36000,
            10 if self.ready else 0,
        )

    def _home_position(self) -> mavlink.MAVLink_message:
        return mavlink.MAVLink_home_position_message(
            round(self.home.lat * 1e7),
            round(self.home.lon * 1e7),
            round(self.home_amsl * 1000),
            0.0,
            0.0,
            0.0,
            [1.0, 0.0, 0.0, 0.0],
            0.0,
            0.0,
            0.0,
            0,
        )

    def _extended_sys_state(self) -> mavlink.MAVLink_message:
        landed = C.MAV_LANDED_STATE_ON_GROUND if self.landed else C.MAV_LANDED_STATE_IN_AIR
        return mavlink.MAVLink_extended_sys_state_message(C.MAV_VTOL_STATE_UNDEFINED, landed)

    def _autopilot_version(self) -> mavlink.MAVLink_message:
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
            caps, version, 0, 0, 0, [0] * 8, [0] * 8, [0] * 8, 0, 0, 0x5354554200000000 | self.sysid, [0] * 18
        )

    def _message_by_id(self, msg_id: int) -> mavlink.MAVLink_message | None:
        builders = {
            C.MAVLINK_MSG_ID_HEARTBEAT: self._heartbeat,
            C.MAVLINK_MSG_ID_SYS_STATUS: self._sys_status,
            C.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: self._global_position,
            C.MAVLINK_MSG_ID_MISSION_CURRENT: self._mission_current,
            C.MAVLINK_MSG_ID_HOME_POSITION: self._home_position,
            C.MAVLINK_MSG_ID_EXTENDED_SYS_STATE: self._extended_sys_state,
            C.MAVLINK_MSG_ID_AUTOPILOT_VERSION: self._autopilot_version,
            C.MAVLINK_MSG_ID_GPS_RAW_INT: self._gps_raw,
        }
        b = builders.get(msg_id)
        return b() if b is not None else None

    def _streams(self, out: list[Out]) -> None:
        floor = MIN_WALL_PERIOD_S * self.speedup
        booting = self.booting
        for name, period in self.streams.items():
            if booting and name != "HEARTBEAT":
                continue
            due = self._due.get(name, self.boot_t)
            if self.sim_t + 1e-9 >= due:
                out.append((1, self._message_by_id(_STREAM_IDS[name])))
                self._due[name] = max(due + max(period, floor), self.sim_t)
        if self.sim_t + 1e-9 >= self._payload_due:
            self._payload_due = max(self._payload_due + max(1.0, floor), self.sim_t)
            out += [(p.compid, self._payload_heartbeat(p)) for p in self.payloads if p.mode != "silent"]


_STREAM_IDS = {
    "HEARTBEAT": C.MAVLINK_MSG_ID_HEARTBEAT,
    "SYS_STATUS": C.MAVLINK_MSG_ID_SYS_STATUS,
    "GLOBAL_POSITION_INT": C.MAVLINK_MSG_ID_GLOBAL_POSITION_INT,
    "MISSION_CURRENT": C.MAVLINK_MSG_ID_MISSION_CURRENT,
    "EXTENDED_SYS_STATE": C.MAVLINK_MSG_ID_EXTENDED_SYS_STATE,
    "HOME_POSITION": C.MAVLINK_MSG_ID_HOME_POSITION,
    "GPS_RAW_INT": C.MAVLINK_MSG_ID_GPS_RAW_INT,
}
_STREAMABLE = {v: k for k, v in _STREAM_IDS.items() if k != "HEARTBEAT"}
# SET_MESSAGE_INTERVAL 0 asks for the default rate
_DEFAULT_PERIODS = {
    "SYS_STATUS": 1.0,
    "GLOBAL_POSITION_INT": 0.25,
    "MISSION_CURRENT": 1.0,
    "EXTENDED_SYS_STATE": 1.0,
    "HOME_POSITION": 5.0,
    "GPS_RAW_INT": 1.0,
}
# REQUEST_DATA_STREAM groups, of the messages the stub has (measured on 4.7 SITL)
_DATA_STREAMS = {
    C.MAV_DATA_STREAM_EXTENDED_STATUS: ("SYS_STATUS", "MISSION_CURRENT", "GPS_RAW_INT"),
    C.MAV_DATA_STREAM_POSITION: ("GLOBAL_POSITION_INT",),
}


def fence_total(items: int) -> int:
    """FENCE_TOTAL as AC_PolyFence_loader sets it for the old fence protocol: 0 for none, 5 under 3 points,
    else their number + 2 (a circle counts: 4 vertices and a circle read 7 on ArduCopter 4.7 SITL)."""
    return 0 if items == 0 else 5 if items < 3 else items + 2
