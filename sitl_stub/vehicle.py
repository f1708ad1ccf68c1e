"""One simulated vehicle (copter or rover, ArduPilot 4.7 or PX4 on the wire) with its payloads.

`SimVehicle` is free of I/O: `handle(msg, wall_now)` takes a decoded message addressed
to this system and `advance(sim_dt, wall_now)` moves simulated time on; both return the
`(compid, message)` pairs to send. Simulated time drives kinematics, delays and stream
rates; wall time drives only the mission-protocol timers (see mission_protocol).

It composes parts that own their state (`parts.Parts`): the clock, the body (`body`), the mission
executor (`executor`), the modes and arming (`modes`), the battery, the payloads, the telemetry streams
(`streams`, encoders in `telemetry`), the parameters; commands are a table (`dispatch`). What differs by
kind is in `kinds/`, by firmware in `firmware/`. Every behaviour marked "measured" was checked on
ArduPilot 4.7 SITL (or PX4 SITL, where the firmware is PX4's).
"""

from __future__ import annotations

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from sitl_stub import dispatch, telemetry
from sitl_stub import faults as F
from sitl_stub.auto_commands import AutoCommands
from sitl_stub.battery import Battery
from sitl_stub.body import CLIMB_RATE, SINK_RATE, Body
from sitl_stub.clock import BootClock
from sitl_stub.executor import MissionExecutor
from sitl_stub.firmware import FIRMWARES
from sitl_stub.gcs_filter import GCS_SYSID, GcsFilter
from sitl_stub.item import Item, is_nav
from sitl_stub.kinds import COPTER_MODES, KINDS, ROVER_INITIALISING, ROVER_MODES
from sitl_stub.kinds.copter import RTL_ALT_M
from sitl_stub.kinematics import Position
from sitl_stub.mission_protocol import FENCE, MISSION, RALLY, MissionServer
from sitl_stub.modes import Modes
from sitl_stub.params import ParamTable, fence_total
from sitl_stub.parts import Parts
from sitl_stub.payloads import NON_PAYLOAD_SERVICES, Payloads, payload_map
from sitl_stub.spec import FaultState, VehicleSpec, VehicleState
from sitl_stub.streams import Streams
from sitl_stub.voice import Voice
from sitl_stub.wire import Out, finite, valid_latlon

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

SUB_STEP_S = 0.2  # largest simulated step, so fast time does not jump over waypoints
BOOT_TIME_S = 0.5  # simulated seconds of MAV_STATE_BOOT (4.7 SITL: about 2, 0.4 s wall at speedup 5)


class SimVehicle:
    """A simulated vehicle: its parts wired together, the message router and the physics step."""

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
        self.firmware = firmware = FIRMWARES[spec.firmware]
        kind = KINDS[spec.kind]
        self.commands = {**dispatch.COMMANDS, **firmware.commands()}
        self.gcs = GcsFilter(spec.sysid, gcs)
        self.faults = faults = FaultState()
        clock = BootClock(
            speedup=speedup,
            boot_time=spec.boot_time if spec.boot_time is not None else boot_time,
            ready_after=ready_after,
        )
        voice = Voice(narrates=firmware.narrates)
        body = Body(
            home=Position(lat=spec.lat, lon=spec.lon, alt=0.0),
            home_amsl=spec.alt,
            flies=kind.flies,
            cruise=spec.speed or kind.default_speed,
            faults=faults,
        )
        self.protocol = store = MissionServer(
            sysid=spec.sysid, compid=1, legacy_requests=legacy_requests, rules=firmware.mission
        )
        self.payloads = payloads = Payloads(
            spec.component_map(), body=body, clock=clock, report=lambda n: firmware.picture_report(self.parts, n)
        )
        relays: dict[int, bool] = {}
        auto = AutoCommands(
            kind=kind,
            body=body,
            clock=clock,
            voice=voice,
            faults=faults,
            payloads=payloads,
            relays=relays,
            armed=lambda: self.parts.modes.armed,
            land=lambda h, out: self.parts.modes.land(h, out),
            disarm=lambda out: self.parts.modes.disarm(out),
        )
        mission = MissionExecutor(
            store=store,
            auto=auto,
            voice=voice,
            seq_offset=firmware.mission.seq_offset,
            in_auto=lambda: self.parts.modes.in_auto,
        )
        self.parts = Parts(
            sysid=spec.sysid,
            kind=kind,
            clock=clock,
            body=body,
            voice=voice,
            faults=faults,
            battery=Battery(drain=kind.drain, faults=faults, voice=voice),
            store=store,
            mission=mission,
            modes=Modes(
                kind=kind,
                modes=firmware.modes(kind),
                names=firmware.mode_names(kind),
                boot_mode=firmware.boot_mode(kind),
                mission=mission,
                body=body,
                clock=clock,
                voice=voice,
                faults=faults,
                auto_options=firmware.auto_options,
            ),
            payloads=payloads,
            streams=Streams(clock, (), build=self.message, payload_beats=payloads.heartbeats),
            relays=relays,
            message=self.message,
        )
        self.params = ParamTable(
            kind.params, lambda name: param_value(self.parts, name), lambda name, v: set_param(self.parts, name, v)
        )
        self._boot()

    def _boot(self) -> None:
        p = self.parts
        p.clock.boot()
        p.modes.reset()
        p.body.reset()
        p.battery.warned = 100.0
        p.store.clear_all()
        p.store.booting = p.clock.boot_time > 0
        self.home_is_set = False
        p.mission.reset_run()
        p.relays.clear()
        p.payloads.reset()
        p.streams.reset(self.firmware.boot_streams(p.kind))

    # -- queries (the ones tests and the GCS's pair tests read) ----------------------------

    @property
    def mode(self) -> int:
        return self.parts.modes.mode

    @property
    def armed(self) -> bool:
        return self.parts.modes.armed

    @property
    def pos(self) -> Position:
        return self.parts.body.pos

    @property
    def current_seq(self) -> int:
        """The current mission item (internal numbering: 0 is home; 0 when none is loaded)."""
        return self.parts.mission.current_seq

    @property
    def mstate(self) -> str:
        """AP_Mission's state: stopped | running | complete."""
        return self.parts.mission.mstate

    @property
    def complete(self) -> bool:
        return self.parts.mission.complete

    def link_up(self) -> bool:
        """False while a link-loss fault (or a reboot's silence) is in force."""
        return self.parts.clock.sim_t >= self.faults.link_down_until

    def message(self, msg_id: int) -> mavlink.MAVLink_message | None:
        """The telemetry message `msg_id` as the vehicle would send it now (None: it has none)."""
        return telemetry.message_by_id(self.parts, self.firmware, msg_id)

    def snapshot(self) -> VehicleState:
        """A frozen copy of the state for tests and the demo."""
        p, fw = self.parts, self.firmware
        offset = fw.mission.seq_offset
        return VehicleState(
            sysid=self.sysid,
            name=self.spec.name,
            kind=self.kind,
            mode=p.modes.mode,
            mode_name=p.modes.name(),
            armed=p.modes.armed,
            landed=p.body.landed,
            ready=p.clock.ready,
            position=p.body.pos,
            battery=p.battery.level,
            speed=p.body.speed,
            mission=p.store.items(MISSION),
            fence=p.store.items(FENCE),
            rally=p.store.items(RALLY),
            current_seq=max(0, p.mission.current_seq - offset),
            mission_state=fw.mission_state(p),
            reached=tuple(s - offset for s in p.mission.reached),
            relays=dict(p.relays),
            images=p.payloads.images,
            boot_count=p.clock.boot_count,
            payload_modes={pl.service: pl.mode for pl in p.payloads},
            statustexts=tuple(p.voice.said),
            booting=p.clock.booting,
            system_status=fw.heartbeat(p).system_status,
            firmware=fw.name,
        )

    # -- faults ---------------------------------------------------------------------------

    def apply(self, fault: F.Fault) -> list[Out]:
        """Apply a fault now; returns what it makes the vehicle say."""
        fs, now = self.faults, self.parts.clock.sim_t
        match fault:
            case F.LinkLoss(duration=d):
                fs.link_down_until = now + d
            case F.PacketLoss(rate=r):
                fs.loss = r
            case F.Duplication(rate=r):
                fs.duplication = r
            case F.Slow(factor=k):
                fs.speed_factor = k
            case F.BatteryDrain(rate=r):
                fs.drain = r
            case F.BatteryCharge(level=level):
                self.parts.battery.level = float(level)
            case F.BatteryUnreported(on=on):
                fs.battery_unreported = on
            case F.BlockedWay(seq=s, short_m=m):
                fs.blocked[s] = m
                self.parts.mission.auto.blocked_said.discard(s)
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
                self._boot()
                fs.link_down_until = now + s
        return []

    # -- simulated time -----------------------------------------------------------------

    def advance(self, sim_dt: float, wall_now: float) -> list[Out]:
        """Move simulated time on by `sim_dt`; returns telemetry and events to send."""
        p = self.parts
        out: list[Out] = []
        if p.clock.reboot_pending:
            p.clock.reboot_pending = False
            self.apply(F.Reboot())
        remaining = max(0.0, sim_dt)
        while remaining > 1e-9:
            h = min(SUB_STEP_S, remaining)
            remaining -= h
            p.clock.sim_t += h
            self._physics(h, out)
        p.store.booting = p.clock.booting
        step = p.store.tick(wall_now)
        out += [(1, m) for m in step.send]
        out += [p.voice.text(sev, t) for sev, t in step.texts]
        p.streams.due(out)
        return out

    def _physics(self, h: float, out: list[Out]) -> None:
        p = self.parts
        m, mission, body = p.modes, p.mission, p.body
        if not self.home_is_set and p.clock.ready:
            self._set_home(out)
        moving = False
        if not m.armed:
            m.auto_armed = False  # Copter::update_auto_armed: a MISSION_START while disarmed does not last
        if m.in_auto:
            if mission.waiting_to_start and p.clock.ready:
                mission.waiting_to_start = False
                mission.resume(out)
            if mission.running:
                mission.check_change(out)
        if m.armed:
            role = m.role()
            if role == "AUTO":
                if p.kind.auto_armed_in_auto(body.landed):
                    m.auto_armed = True
                if mission.running and not mission.paused and not mission.waiting_to_start and m.auto_armed:
                    moving = mission.fly(h, out)
                    mission.run_updates(out)
            elif role == "GUIDED" and m.guided_target is not None:
                moving = not body.goto(m.guided_target, h)
            elif role == "RTL":
                moving = p.kind.rtl(body, h, out, m.land)
            elif role == "LAND":
                moving = m.land(h, out)
        if not moving:
            body.vel = (0.0, 0.0, 0.0)
        out += p.payloads.update(p.clock.ready)
        m.auto_disarm(out)
        m.prearm(out)
        if p.battery.step(h, m.armed and (moving or not body.landed), out) and m.armed:
            m.change(m.modes[p.kind.failsafe_mode])  # ArduPilot's battery failsafe: land a copter, hold a rover

    def _set_home(self, out: list[Out]) -> None:
        """The position estimate is ready: home is set, item 0 reads it, HOME_POSITION goes out once."""
        p = self.parts
        self.home_is_set = True
        home = p.body.home
        p.store.home_set(
            Item(
                seq=0,
                frame=C.MAV_FRAME_GLOBAL,
                command=C.MAV_CMD_NAV_WAYPOINT,
                x=round(home.lat * 1e7),
                y=round(home.lon * 1e7),
                z=p.body.home_amsl,
            )
        )
        out.append((1, telemetry.home_position(p)))
        out.append((1, telemetry.gps_global_origin(p)))

    # -- incoming messages ------------------------------------------------------------

    def handle(self, msg: mavlink.MAVLink_message, wall_now: float) -> list[Out]:
        """Handle one decoded message whose target system is this vehicle (or broadcast)."""
        if not self.gcs.obeys(msg.get_srcSystem()):
            return []  # ArduPilot's accept_packet: not its GCS, dropped without a word
        p = self.parts
        kind = msg.get_type()
        tcomp = getattr(msg, "target_component", 0)
        out: list[Out] = []
        if kind.startswith("MISSION_") and kind != "MISSION_SET_CURRENT":
            if tcomp in (0, 1):
                self._mission_message(msg, kind, wall_now, out)
        elif kind == "MISSION_SET_CURRENT" and tcomp in (0, 1):
            if p.mission.set_current(msg.seq + self.firmware.mission.seq_offset, out):
                out.append((1, self.firmware.mission_current(p, echo=msg.seq)))
        elif kind.startswith("PARAM_") and tcomp in (0, 1):
            out += [(1, m) for m in self.params.handle(msg)]
        elif kind == "SET_MODE":
            p.modes.set_mode(msg.custom_mode, out)  # no COMMAND_ACK, as on ArduPilot
        elif kind in ("COMMAND_LONG", "COMMAND_INT"):
            dispatch.handle_command(p, self.commands, msg, tcomp, out)
        elif kind == "REQUEST_DATA_STREAM" and tcomp in (0, 1):
            p.streams.request_data_stream(msg.req_stream_id, msg.req_message_rate, msg.start_stop)
        elif kind == "TIMESYNC" and msg.tc1 == 0 and tcomp in (0, 1):
            reply = mavlink.MAVLink_timesync_message(
                round(p.clock.sim_t * 1e9), msg.ts1, msg.get_srcSystem(), msg.get_srcComponent()
            )
            out.append((1, reply))
        elif (
            kind == "SET_POSITION_TARGET_GLOBAL_INT"
            and tcomp in (0, 1)
            and p.modes.role() == "GUIDED"
            and p.modes.armed
            and valid_latlon(msg.lat_int / 1e7, msg.lon_int / 1e7)
        ):
            p.modes.guided_target = Position(lat=msg.lat_int / 1e7, lon=msg.lon_int / 1e7, alt=finite(msg.alt))
        return out

    def _mission_message(self, msg: mavlink.MAVLink_message, kind: str, wall_now: float, out: list[Out]) -> None:
        p = self.parts
        if kind in ("MISSION_COUNT", "MISSION_WRITE_PARTIAL_LIST") and self.faults.deny_uploads:
            ack = mavlink.MAVLink_mission_ack_message(
                msg.get_srcSystem(), msg.get_srcComponent(), C.MAV_MISSION_DENIED, getattr(msg, "mission_type", MISSION)
            )
            out.append((1, ack))
            return
        p.store.booting = p.clock.booting
        p.store.running = p.mission.running and p.modes.in_auto
        p.store.nav_index = self.firmware.current_index(p)
        step = p.store.handle(msg, wall_now)
        out += [(1, m) for m in step.send]
        out += [p.voice.text(sev, t) for sev, t in step.texts]
        if any(ev.mission_type == MISSION for ev in step.events):
            p.mission.list_changed()


def param_value(p: Parts, name: str) -> float:
    """The value of an ArduPilot parameter the stub has (`params`)."""
    return {
        "MAV_SYSID": p.sysid,
        "FRAME_CLASS": 1,
        "WPNAV_SPEED": p.body.cruise * 100,
        "WPNAV_SPEED_UP": CLIMB_RATE * 100,
        "WPNAV_SPEED_DN": SINK_RATE * 100,
        "WPNAV_RADIUS": 200,
        "RTL_ALT": RTL_ALT_M * 100,
        "BATT_CAPACITY": 5000,
        "MIS_TOTAL": p.store.count(MISSION),
        "WP_SPEED": p.body.cruise,
        "WP_RADIUS": 2,
        "AUTO_OPTIONS": p.modes.auto_options,
        "DISARM_DELAY": p.modes.disarm_delay,
        "FENCE_TOTAL": fence_total(p.store.count(FENCE)),
        "RALLY_TOTAL": p.store.count(RALLY),
    }[name]


def set_param(p: Parts, name: str, value: float) -> None:
    """A PARAM_SET of a writable parameter."""
    if name == "AUTO_OPTIONS":
        p.modes.auto_options = int(value)
    elif name == "DISARM_DELAY":
        p.modes.disarm_delay = float(max(0, min(127, int(value))))
    else:
        p.body.set_cruise(value / 100 if name == "WPNAV_SPEED" else value)
