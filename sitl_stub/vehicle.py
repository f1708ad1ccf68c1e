"""One simulated vehicle (copter or rover, ArduPilot 4.7 or PX4 on the wire) with its payloads.

`SimVehicle` is free of I/O: `handle(msg, wall_now)` takes a decoded message addressed
to this system and `advance(sim_dt, wall_now)` moves simulated time on; both return the
`(compid, message)` pairs to send. Simulated time drives kinematics, delays and stream
rates; wall time drives only the mission-protocol timers (see mission_protocol).

Where things are: the mission executor in `executor`, motion in `motion`, modes and arming in
`modes`, commands in `dispatch` (a table), telemetry encoders and streams in `telemetry`, payloads in
`payloads`; what differs by kind in `kinds/`, by firmware in `firmware/`. Every behaviour marked
"measured" was checked on ArduPilot 4.7 SITL (or PX4 SITL, where the firmware is PX4's).
"""

from __future__ import annotations

from dataclasses import replace

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from sitl_stub import dispatch, telemetry
from sitl_stub import faults as F
from sitl_stub.executor import MissionExecutor, is_nav
from sitl_stub.firmware import FIRMWARES
from sitl_stub.gcs_filter import GCS_SYSID, GcsFilter
from sitl_stub.kinds import COPTER_MODES, KINDS, ROVER_INITIALISING, ROVER_MODES
from sitl_stub.kinds.copter import RTL_ALT_M
from sitl_stub.kinematics import Position
from sitl_stub.mission_protocol import FENCE, MISSION, RALLY, Item, ListChanged, MissionServer
from sitl_stub.modes import ModesAndArming
from sitl_stub.motion import CLIMB_RATE, SINK_RATE, Motion
from sitl_stub.params import ParamTable, fence_total
from sitl_stub.payloads import NON_PAYLOAD_SERVICES, payload_map, payloads_of
from sitl_stub.spec import FaultState, VehicleSpec, VehicleState
from sitl_stub.wire import finite, valid_latlon

__all__ = [
    "BOOT_TIME_S",
    "COPTER_MODES",
    "KINDS",
    "NON_PAYLOAD_SERVICES",
    "ROVER_INITIALISING",
    "ROVER_MODES",
    "FaultState",
    "Out",
    "SimVehicle",
    "VehicleSpec",
    "VehicleState",
    "is_nav",
    "payload_map",
]

C = mavlink
Out = tuple[int, mavlink.MAVLink_message]

MAX_SPEED = dispatch.MAX_SPEED
SUB_STEP_S = 0.2  # largest simulated step, so fast time does not jump over waypoints
BOOT_TIME_S = 0.5  # simulated seconds of MAV_STATE_BOOT (4.7 SITL: about 2, 0.4 s wall at speedup 5)


class SimVehicle(MissionExecutor, Motion, ModesAndArming):
    """A simulated vehicle: state, message handling, the physics step.

    Why mixins: ArduPilot's mission, motion and mode code all read and move one vehicle's state, so
    the state lives here once and each concept's methods live in their own module (executor, motion,
    modes; each class under 25 methods); commands, telemetry and payloads are functions of the vehicle.
    """

    def __init__(
        self,
        spec: VehicleSpec,
        *,
        speedup: float = 1.0,
        ready_after: float = 3.0,
        legacy_requests: bool = False,
        boot_time: float = BOOT_TIME_S,
        gcs: frozenset[int] | None = frozenset({GCS_SYSID}),
    ) -> None:
        self.spec = spec
        self.sysid = spec.sysid
        self.kind = spec.kind
        self.platform = KINDS[spec.kind]
        self.firmware = FIRMWARES[spec.firmware]
        self.speedup = speedup
        self.ready_after = ready_after
        self.boot_time = spec.boot_time if spec.boot_time is not None else boot_time
        self.modes = self.firmware.modes(self.platform)  # by the names the vehicle's rules use
        self.mode_names = self.firmware.mode_names(self.platform)  # the firmware's own names
        # custom_mode -> the name the rules know it by
        self.roles = {n: r for r, n in reversed(list(self.modes.items()))}
        self.commands = {**dispatch.COMMANDS, **self.firmware.commands()}
        self.home = Position(lat=spec.lat, lon=spec.lon, alt=0.0)
        self.home_amsl = spec.alt
        self.faults = FaultState()
        self.gcs = GcsFilter(spec.sysid, gcs)
        self.payloads = payloads_of(spec.component_map())
        self.protocol = MissionServer(
            sysid=spec.sysid, compid=1, legacy_requests=legacy_requests, rules=self.firmware.mission
        )
        self.sim_t = 0.0
        self.boot_count = 0
        self.statustexts: list[str] = []
        self.pos = self.home
        self.battery = 100.0
        self.cruise = spec.speed or self.platform.default_speed  # WPNAV_SPEED / WP_SPEED
        self.auto_options = 0  # copter AUTO_OPTIONS
        self.disarm_delay = 10.0  # copter DISARM_DELAY, seconds armed on the ground before disarming
        self.params = ParamTable(self.platform.params, self._param, self._set_param)
        self.reboot_pending = False
        self.firmware.setup(self)
        self._boot(0.0)

    def _boot(self, now: float) -> None:
        self.boot_t = now
        self.boot_count += 1
        self.mode = self.firmware.boot_mode(self.platform)
        self.armed = False
        self.auto_armed = False
        self.pos = replace(self.pos, alt=0.0)  # a reboot in the air ends on the ground
        self.vel = (0.0, 0.0, 0.0)
        self.heading = 0.0
        self.battery_warned = 100.0
        self.speed = self.cruise
        self.guided_target = None
        self.protocol.clear_all()
        self.protocol.booting = self.boot_time > 0
        self.home_is_set = False
        self._items_cache: tuple[int, tuple[Item, ...]] | None = None
        self._reset_mission()
        self.relays: dict[int, bool] = {}
        self.images = 0
        self.ground_since: float | None = None
        self.prearm_said = now
        self.streams = telemetry.Streams(now, self.firmware.boot_streams(self.platform))

    # -- queries ------------------------------------------------------------------------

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
        return not self.platform.flies or self.pos.alt <= 0.05

    def link_up(self) -> bool:
        """False while a link-loss fault (or a reboot's silence) is in force."""
        return self.sim_t >= self.faults.link_down_until

    def mission_state(self) -> int:
        """MISSION_STATE_* as in MISSION_CURRENT (the firmware's rule)."""
        return self.firmware.mission_state(self)

    def system_status(self) -> int:
        """Heartbeat system_status."""
        if self.booting:
            return self.platform.booting_status
        if self.battery <= 10.0:
            return C.MAV_STATE_CRITICAL
        return self.platform.system_status(self)

    def snapshot(self) -> VehicleState:
        """A frozen copy of the state for tests and the demo."""
        offset = self.firmware.mission.seq_offset
        return VehicleState(
            sysid=self.sysid,
            name=self.spec.name,
            kind=self.kind,
            mode=self.mode,
            mode_name=self.mode_name(),
            armed=self.armed,
            landed=self.landed,
            ready=self.ready,
            position=self.pos,
            battery=self.battery,
            speed=self.speed,
            mission=self.protocol.items(MISSION),
            fence=self.protocol.items(FENCE),
            rally=self.protocol.items(RALLY),
            current_seq=max(0, self.current_seq - offset),
            mission_state=self.mission_state(),
            reached=tuple(s - offset for s in self.reached),
            relays=dict(self.relays),
            images=self.images,
            boot_count=self.boot_count,
            payload_modes={p.service: p.mode for p in self.payloads},
            statustexts=tuple(self.statustexts),
            booting=self.booting,
            system_status=self.firmware.heartbeat(self).system_status,
            firmware=self.firmware.name,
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
        out += [self.text(sev, t) for sev, t in step.texts]
        self.streams.due(self, out)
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
                self.platform.update_auto_armed(self)
                if self.mstate == "running" and not self.paused and not self.waiting_to_start and self.auto_armed:
                    moving = self._auto_motion(h, out)
                    self._run_updates(out)
            elif self.mode == modes.get("GUIDED") and self.guided_target is not None:
                moving = not self.goto(self.guided_target, h)
            elif self.mode == modes["RTL"]:
                moving = self.platform.rtl(self, h, out)
            elif self.mode == modes.get("LAND"):
                moving = self.land(h, out)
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
        out.append((1, telemetry.home_position(self)))
        out.append((1, telemetry.gps_global_origin(self)))

    # -- incoming messages ------------------------------------------------------------

    def handle(self, msg: mavlink.MAVLink_message, wall_now: float) -> list[Out]:
        """Handle one decoded message whose target system is this vehicle (or broadcast)."""
        if not self.gcs.obeys(msg.get_srcSystem()):
            return []  # ArduPilot's accept_packet: not its GCS, dropped without a word
        kind = msg.get_type()
        tcomp = getattr(msg, "target_component", 0)
        out: list[Out] = []
        if kind.startswith("MISSION_") and kind != "MISSION_SET_CURRENT":
            if tcomp in (0, 1):
                self._mission_message(msg, kind, wall_now, out)
        elif kind == "MISSION_SET_CURRENT" and tcomp in (0, 1):
            if self.set_current(msg.seq + self.firmware.mission.seq_offset, out):
                out.append((1, self.firmware.mission_current(self, echo=msg.seq)))
        elif kind.startswith("PARAM_") and tcomp in (0, 1):
            out += [(1, m) for m in self.params.handle(msg)]
        elif kind == "SET_MODE":
            self.set_mode(msg.custom_mode, out)  # no COMMAND_ACK, as on ArduPilot
        elif kind in ("COMMAND_LONG", "COMMAND_INT"):
            dispatch.handle_command(self, msg, tcomp, out)
        elif kind == "REQUEST_DATA_STREAM" and tcomp in (0, 1):
            self.streams.request_data_stream(msg.req_stream_id, msg.req_message_rate, msg.start_stop)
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
            and self.mode == self.modes.get("GUIDED")
            and self.armed
            and valid_latlon(msg.lat_int / 1e7, msg.lon_int / 1e7)
        ):
            self.guided_target = Position(lat=msg.lat_int / 1e7, lon=msg.lon_int / 1e7, alt=finite(msg.alt))
        return out

    def _mission_message(self, msg: mavlink.MAVLink_message, kind: str, wall_now: float, out: list[Out]) -> None:
        if kind in ("MISSION_COUNT", "MISSION_WRITE_PARTIAL_LIST") and self.faults.deny_uploads:
            ack = mavlink.MAVLink_mission_ack_message(
                msg.get_srcSystem(), msg.get_srcComponent(), C.MAV_MISSION_DENIED, getattr(msg, "mission_type", MISSION)
            )
            out.append((1, ack))
            return
        self.protocol.booting = self.booting
        self.protocol.running = self.mstate == "running" and self.mode == self.modes["AUTO"]
        self.protocol.nav_index = self.firmware.current_index(self)
        step = self.protocol.handle(msg, wall_now)
        out += [(1, m) for m in step.send]
        out += [self.text(sev, t) for sev, t in step.texts]
        for ev in step.events:
            self._on_list_changed(ev)

    def _on_list_changed(self, ev: ListChanged) -> None:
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
            "FENCE_TOTAL": fence_total(self.protocol.count(FENCE)),
            "RALLY_TOTAL": self.protocol.count(RALLY),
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

    # -- outgoing messages ------------------------------------------------------------

    def boot_ms(self) -> int:
        """Milliseconds since boot, as time_boot_ms fields carry it."""
        return int((self.sim_t - self.boot_t) * 1000) & 0xFFFFFFFF

    def narrate(self, out: list[Out], severity: int, text: str) -> None:
        """Say how the mission goes, in ArduPilot's words (texts no other firmware was measured saying)."""
        if self.firmware.narrates:
            out.append(self.text(severity, text))

    def text(self, severity: int, text: str) -> Out:
        """A STATUSTEXT from the autopilot, kept for `snapshot().statustexts`."""
        self.statustexts.append(text)
        return (1, telemetry.statustext(severity, text))
