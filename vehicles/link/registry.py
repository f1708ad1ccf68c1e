"""The vehicles a link can see, built from heartbeats and telemetry (sans-IO: fed messages and `now`)."""

from __future__ import annotations

from dataclasses import dataclass, replace

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from vehicles.firmware import Firmware, firmware_of
from vehicles.link.protocol import enum_name

_COPTER_TYPES = frozenset({
    mavlink.MAV_TYPE_QUADROTOR, mavlink.MAV_TYPE_COAXIAL, mavlink.MAV_TYPE_HELICOPTER,
    mavlink.MAV_TYPE_HEXAROTOR, mavlink.MAV_TYPE_OCTOROTOR, mavlink.MAV_TYPE_TRICOPTER,
    mavlink.MAV_TYPE_DODECAROTOR, mavlink.MAV_TYPE_DECAROTOR,
})
_ROVER_TYPES = frozenset({mavlink.MAV_TYPE_GROUND_ROVER, mavlink.MAV_TYPE_SURFACE_BOAT})
_TELEMETRY = frozenset({"GLOBAL_POSITION_INT", "SYS_STATUS", "MISSION_CURRENT", "MISSION_ITEM_REACHED"})
_PLANE_TYPES = frozenset({mavlink.MAV_TYPE_FIXED_WING})
# UNINIT is not among them: it means "unknown", and MAVSDK's vehicle side never says more
_BOOTING = frozenset({mavlink.MAV_STATE_BOOT, mavlink.MAV_STATE_CALIBRATING})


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
    """From GLOBAL_POSITION_INT: degrees, metres above mean sea level and above home."""

    lat: float
    lon: float
    alt: float
    relative_alt: float
    heading: float | None
    time: float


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

    @property
    def autopilot_name(self) -> str:
        return enum_name("MAV_AUTOPILOT", self.autopilot).removeprefix("MAV_AUTOPILOT_")

    @property
    def firmware(self) -> Firmware:
        return firmware_of(self.autopilot)

    @property
    def booting(self) -> bool:
        """Still starting up (MAV_STATE_BOOT/CALIBRATING): ArduPilot refuses missions until then."""
        return self.system_status in _BOOTING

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

    def get(self, sysid: int) -> VehicleState | None:
        return self._states.get(sysid)

    def vehicles(self) -> tuple[VehicleState, ...]:
        return tuple(self._states[s] for s in sorted(self._states))

    def receive(self, msg, now: float) -> list:
        """Update from one message; returns VehicleAppeared/VehicleChanged events."""
        sysid = msg.get_srcSystem()
        if sysid == self._own or sysid == 0:
            return []
        kind = msg.get_type()
        if kind == "HEARTBEAT":
            return self._heartbeat(msg, sysid, now)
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
            comp = Component(compid=compid, mav_type=msg.type, system_status=msg.system_status,
                             last_heartbeat=now)
            others = tuple(c for c in state.components if c.compid != compid)
            self._states[sysid] = replace(state, components=tuple(sorted((*others, comp), key=lambda c: c.compid)))
            return []
        if state is None and not is_autopilot:
            return []  # a payload speaking before its autopilot: wait for the autopilot
        k = kind_of(msg.type)
        new = VehicleState(
            sysid=sysid, compid=compid, kind=k, mav_type=msg.type, autopilot=msg.autopilot,
            custom_mode=msg.custom_mode, mode=mode_name(k, msg.autopilot, msg.custom_mode),
            armed=bool(msg.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED), system_status=msg.system_status,
            last_heartbeat=now, first_seen=now if state is None else state.first_seen)
        if state is not None:
            new = replace(state, kind=new.kind, mav_type=new.mav_type, autopilot=new.autopilot,
                          custom_mode=new.custom_mode, mode=new.mode, armed=new.armed,
                          system_status=new.system_status, last_heartbeat=now)
        self._states[sysid] = new
        if state is None:
            return [VehicleAppeared(state=new)]
        if (state.mode, state.armed) != (new.mode, new.armed):
            return [VehicleChanged(before=state, state=new)]
        return []

    @staticmethod
    def _telemetry(state: VehicleState, msg, kind: str, now: float) -> VehicleState:
        if kind == "GLOBAL_POSITION_INT":
            heading = None if msg.hdg == 65535 else msg.hdg / 100.0
            pos = Position(lat=msg.lat / 1e7, lon=msg.lon / 1e7, alt=msg.alt / 1000.0,
                           relative_alt=msg.relative_alt / 1000.0, heading=heading, time=now)
            return replace(state, position=pos)
        if kind == "SYS_STATUS":
            battery = Battery(
                voltage=None if msg.voltage_battery == 65535 else msg.voltage_battery / 1000.0,
                current=None if msg.current_battery == -1 else msg.current_battery / 100.0,
                remaining=None if msg.battery_remaining == -1 else msg.battery_remaining, time=now)
            enabled = msg.onboard_control_sensors_enabled & msg.onboard_control_sensors_present
            healthy = (enabled & ~msg.onboard_control_sensors_health) == 0
            return replace(state, battery=battery, sensors_healthy=healthy)
        if kind == "MISSION_CURRENT":
            return replace(state, current_seq=msg.seq, mission_total=msg.total if msg.total != 65535 else None)
        if kind == "MISSION_ITEM_REACHED":
            return replace(state, reached_seq=msg.seq)
        return state
