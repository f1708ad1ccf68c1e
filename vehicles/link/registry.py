"""The vehicles a link can see, built from heartbeats and telemetry (sans-IO: fed messages and `now`)."""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, replace

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from vehicles.firmware import Firmware, firmware_of
from vehicles.geo import to_local
from vehicles.link.protocol import enum_name
from vehicles.link.statustext import ChunkedTexts

_COPTER_TYPES = frozenset(
    {
        mavlink.MAV_TYPE_QUADROTOR,
        mavlink.MAV_TYPE_COAXIAL,
        mavlink.MAV_TYPE_HELICOPTER,
        mavlink.MAV_TYPE_HEXAROTOR,
        mavlink.MAV_TYPE_OCTOROTOR,
        mavlink.MAV_TYPE_TRICOPTER,
        mavlink.MAV_TYPE_DODECAROTOR,
        mavlink.MAV_TYPE_DECAROTOR,
    }
)
_ROVER_TYPES = frozenset({mavlink.MAV_TYPE_GROUND_ROVER, mavlink.MAV_TYPE_SURFACE_BOAT})
_TELEMETRY = frozenset(
    {"GLOBAL_POSITION_INT", "SYS_STATUS", "MISSION_CURRENT", "MISSION_ITEM_REACHED", "GPS_RAW_INT", "HOME_POSITION"}
)
TEXTS_KEPT = 1000  # STATUSTEXTs a registry remembers, all vehicles together
_FIX_NAMES = {
    mavlink.GPS_FIX_TYPE_NO_GPS: "no GPS",
    mavlink.GPS_FIX_TYPE_NO_FIX: "no fix",
    mavlink.GPS_FIX_TYPE_2D_FIX: "2D",
    mavlink.GPS_FIX_TYPE_3D_FIX: "3D",
    mavlink.GPS_FIX_TYPE_DGPS: "DGPS",
    mavlink.GPS_FIX_TYPE_RTK_FLOAT: "RTK float",
    mavlink.GPS_FIX_TYPE_RTK_FIXED: "RTK fixed",
    mavlink.GPS_FIX_TYPE_STATIC: "static",
    mavlink.GPS_FIX_TYPE_PPP: "PPP",
}
_PLANE_TYPES = frozenset({mavlink.MAV_TYPE_FIXED_WING})


def kind_of(mav_type: int) -> str:
    """copter, rover, plane or unknown, from a HEARTBEAT's MAV_TYPE."""
    if mav_type in _COPTER_TYPES:
        return "copter"
    if mav_type in _ROVER_TYPES:
        return "rover"
    if mav_type in _PLANE_TYPES:
        return "plane"
    return "unknown"


def mode_name(kind: str, autopilot: int, custom_mode: int) -> str:
    """The firmware's name for a mode number ("MODE(n)" where it has none)."""
    return firmware_of(autopilot).mode_name(kind, custom_mode)


@dataclass(frozen=True, kw_only=True)
class Position:
    """From GLOBAL_POSITION_INT: degrees, metres above mean sea level and above home, m/s over the ground
    and upwards."""

    lat: float
    lon: float
    alt: float
    relative_alt: float
    heading: float | None
    time: float
    ground_speed: float | None = None
    climb: float | None = None

    @property
    def fixed(self) -> bool:
        """A real position: ArduPilot sends 0, 0 before its position estimate is up."""
        return self.lat != 0.0 or self.lon != 0.0


@dataclass(frozen=True, kw_only=True)
class Gps:
    """From GPS_RAW_INT: the fix (GPS_FIX_TYPE), satellites and HDOP; `None` where the receiver says "unknown"."""

    fix_type: int
    satellites: int | None
    hdop: float | None
    time: float

    @property
    def fix_name(self) -> str:
        """The fix in a word or two: no GPS, no fix, 2D, 3D, DGPS, RTK float, RTK fixed…"""
        return _FIX_NAMES.get(self.fix_type, f"fix {self.fix_type}")


@dataclass(frozen=True, kw_only=True)
class Home:
    """From HOME_POSITION: degrees and metres above mean sea level."""

    lat: float
    lon: float
    alt: float
    time: float


@dataclass(frozen=True, kw_only=True)
class StatusText:
    """One STATUSTEXT a vehicle sent (chunks joined), numbered in the order the registry heard them."""

    number: int
    sysid: int
    compid: int
    severity: int  # MAV_SEVERITY: 0 emergency … 7 debug
    text: str
    time: float

    @property
    def severity_name(self) -> str:
        """EMERGENCY, ALERT, CRITICAL, ERROR, WARNING, NOTICE, INFO or DEBUG."""
        return enum_name("MAV_SEVERITY", self.severity).removeprefix("MAV_SEVERITY_")


@dataclass(frozen=True, kw_only=True)
class Battery:
    """From SYS_STATUS; `None` where the vehicle reports "unknown"."""

    voltage: float | None
    current: float | None
    remaining: int | None
    time: float


@dataclass(frozen=True, kw_only=True)
class Component:
    """Another component of a vehicle (camera, gimbal, companion) seen by its own heartbeat."""

    compid: int
    mav_type: int
    system_status: int
    last_heartbeat: float


@dataclass(frozen=True, kw_only=True)
class VehicleState:
    """One vehicle as the link last saw it."""

    sysid: int
    compid: int
    kind: str
    mav_type: int
    autopilot: int
    custom_mode: int
    mode: str
    armed: bool
    system_status: int
    last_heartbeat: float
    first_seen: float
    position: Position | None = None
    battery: Battery | None = None
    sensors_healthy: bool | None = None
    current_seq: int | None = None
    mission_total: int | None = None
    reached_seq: int | None = None
    components: tuple[Component, ...] = ()
    gps: Gps | None = None
    home: Home | None = None  # where the vehicle says its home is (HOME_POSITION)
    first_fix: Position | None = None  # the first real position heard, home when the vehicle never says

    @property
    def ground_speed(self) -> float | None:
        return self.position.ground_speed if self.position is not None else None

    @property
    def home_distance(self) -> float | None:
        """Metres over the ground from home (HOME_POSITION, else the first position heard); None unknown."""
        pos = self.position
        if pos is None or not pos.fixed:
            return None
        if self.home is not None:
            lat, lon = self.home.lat, self.home.lon
        elif self.first_fix is not None:
            lat, lon = self.first_fix.lat, self.first_fix.lon
        else:
            return None
        return math.hypot(*to_local(lat, lon, pos.lat, pos.lon))

    @property
    def autopilot_name(self) -> str:
        return enum_name("MAV_AUTOPILOT", self.autopilot).removeprefix("MAV_AUTOPILOT_")

    @property
    def firmware(self) -> Firmware:
        return firmware_of(self.autopilot)

    @property
    def role(self) -> str:
        """What its mode does, in the GCS's words (AUTO, LOITER, HOLD, RTL, LAND…; ArduPilot's names)."""
        return self.firmware.mode_role(self.kind, self.mode)

    @property
    def booting(self) -> bool:
        """Still starting up (ArduPilot: MAV_STATE_BOOT/CALIBRATING; PX4 says UNINIT first): no missions yet."""
        return self.system_status in self.firmware.booting_states

    def heartbeat_age(self, now: float) -> float:
        return now - self.last_heartbeat

    def component(self, compid: int) -> Component | None:
        return next((c for c in self.components if c.compid == compid), None)


@dataclass(frozen=True, kw_only=True)
class VehicleAppeared:
    """The first heartbeat of a vehicle."""

    state: VehicleState


@dataclass(frozen=True, kw_only=True)
class VehicleChanged:
    """A heartbeat changed a vehicle's mode or arming."""

    before: VehicleState
    state: VehicleState


class Registry:
    """Vehicle states keyed by sysid; messages from sysids without a heartbeat are ignored."""

    def __init__(self, *, own_sysid: int = 255) -> None:
        self._own = own_sysid
        self._states: dict[int, VehicleState] = {}
        self._texts: deque[StatusText] = deque(maxlen=TEXTS_KEPT)
        self._heard_texts = 0
        self._chunks = ChunkedTexts()

    def get(self, sysid: int) -> VehicleState | None:
        return self._states.get(sysid)

    def known(self, sysid: int) -> VehicleState:
        """A vehicle heard already (KeyError if not): the registry forgets no vehicle it heard."""
        return self._states[sysid]

    def vehicles(self) -> tuple[VehicleState, ...]:
        return tuple(self._states[s] for s in sorted(self._states))

    def texts(self, since: int = 0) -> tuple[StatusText, ...]:
        """The STATUSTEXTs heard whose `number` is `since` or more, oldest first (the last TEXTS_KEPT at most)."""
        return tuple(t for t in self._texts if t.number >= since)

    @property
    def texts_heard(self) -> int:
        """How many STATUSTEXTs were heard: the `number` the next one gets."""
        return self._heard_texts

    def receive(self, msg, now: float) -> list:
        """Update from one message; returns VehicleAppeared/VehicleChanged events."""
        sysid = msg.get_srcSystem()
        if sysid == self._own or sysid == 0:
            return []
        kind = msg.get_type()
        if kind == "HEARTBEAT":
            return self._heartbeat(msg, sysid, now)
        if kind == "STATUSTEXT":
            if sysid in self._states:  # from any of its components: a camera has things to say too
                self._status_text(msg, sysid, now)
            return []
        if kind not in _TELEMETRY:
            return []  # the mission protocol's messages, most of all during an upload, change no state
        state = self._states.get(sysid)
        if state is None or msg.get_srcComponent() != state.compid:
            return []
        new = self._telemetry(state, msg, kind, now)
        if new is not state:
            self._states[sysid] = new
        return []

    def _heartbeat(self, msg, sysid: int, now: float) -> list:
        if msg.type == mavlink.MAV_TYPE_GCS:
            return []
        compid = msg.get_srcComponent()
        state = self._states.get(sysid)
        is_autopilot = msg.autopilot != mavlink.MAV_AUTOPILOT_INVALID
        if state is not None and compid != state.compid:
            comp = Component(compid=compid, mav_type=msg.type, system_status=msg.system_status, last_heartbeat=now)
            others = tuple(c for c in state.components if c.compid != compid)
            self._states[sysid] = replace(state, components=tuple(sorted((*others, comp), key=lambda c: c.compid)))
            return []
        if state is None and not is_autopilot:
            return []  # a payload speaking before its autopilot: wait for the autopilot
        k = kind_of(msg.type)
        new = VehicleState(
            sysid=sysid,
            compid=compid,
            kind=k,
            mav_type=msg.type,
            autopilot=msg.autopilot,
            custom_mode=msg.custom_mode,
            mode=mode_name(k, msg.autopilot, msg.custom_mode),
            armed=bool(msg.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED),
            system_status=msg.system_status,
            last_heartbeat=now,
            first_seen=now if state is None else state.first_seen,
        )
        if state is not None:
            new = replace(
                state,
                kind=new.kind,
                mav_type=new.mav_type,
                autopilot=new.autopilot,
                custom_mode=new.custom_mode,
                mode=new.mode,
                armed=new.armed,
                system_status=new.system_status,
                last_heartbeat=now,
            )
        self._states[sysid] = new
        if state is None:
            return [VehicleAppeared(state=new)]
        if (state.mode, state.armed) != (new.mode, new.armed):
            return [VehicleChanged(before=state, state=new)]
        return []

    def _status_text(self, msg, sysid: int, now: float) -> None:
        compid = msg.get_srcComponent()
        text = msg.text if isinstance(msg.text, str) else bytes(msg.text).decode("utf-8", "replace")
        text = text.split("\x00", 1)[0]
        for t in self._chunks.feed(sysid, compid, getattr(msg, "id", 0) or 0, msg.severity, text, now):
            self._add_text(t.sysid, t.compid, t.severity, t.text, t.time)

    def _add_text(self, sysid: int, compid: int, severity: int, text: str, now: float) -> None:
        self._texts.append(
            StatusText(
                number=self._heard_texts, sysid=sysid, compid=compid, severity=severity, text=text.strip(), time=now
            )
        )
        self._heard_texts += 1

    @staticmethod
    def _telemetry(state: VehicleState, msg, kind: str, now: float) -> VehicleState:
        if kind == "GLOBAL_POSITION_INT":
            heading = None if msg.hdg == 65535 else msg.hdg / 100.0
            pos = Position(
                lat=msg.lat / 1e7,
                lon=msg.lon / 1e7,
                alt=msg.alt / 1000.0,
                relative_alt=msg.relative_alt / 1000.0,
                heading=heading,
                time=now,
                ground_speed=math.hypot(msg.vx, msg.vy) / 100.0,
                climb=-msg.vz / 100.0,
            )
            first = state.first_fix if state.first_fix is not None or not pos.fixed else pos
            return replace(state, position=pos, first_fix=first)
        if kind == "GPS_RAW_INT":
            gps = Gps(
                fix_type=msg.fix_type,
                satellites=None if msg.satellites_visible == 255 else msg.satellites_visible,
                hdop=None if msg.eph == 65535 else msg.eph / 100.0,
                time=now,
            )
            return replace(state, gps=gps)
        if kind == "HOME_POSITION":
            return replace(
                state, home=Home(lat=msg.latitude / 1e7, lon=msg.longitude / 1e7, alt=msg.altitude / 1000.0, time=now)
            )
        if kind == "SYS_STATUS":
            battery = Battery(
                voltage=None if msg.voltage_battery == 65535 else msg.voltage_battery / 1000.0,
                current=None if msg.current_battery == -1 else msg.current_battery / 100.0,
                remaining=None if msg.battery_remaining == -1 else msg.battery_remaining,
                time=now,
            )
            enabled = msg.onboard_control_sensors_enabled & msg.onboard_control_sensors_present
            healthy = (enabled & ~msg.onboard_control_sensors_health) == 0
            return replace(state, battery=battery, sensors_healthy=healthy)
        if kind == "MISSION_CURRENT":
            return replace(state, current_seq=msg.seq, mission_total=msg.total if msg.total != 65535 else None)
        if kind == "MISSION_ITEM_REACHED":
            return replace(state, reached_seq=msg.seq)
        return state
