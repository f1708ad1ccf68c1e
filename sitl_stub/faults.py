"""Faults a stub vehicle can suffer, and the scenario file that schedules them.

Times and durations are simulated seconds (they shrink with `--speedup` like every
other simulated duration). A scenario file looks like::

    faults:
      - {at: 30, vehicle: 1, kind: link_loss, duration: 10}
      - {at: 0, vehicle: all, kind: packet_loss, rate: 0.2}
      - {at: 60, vehicle: c, kind: payload_failure, service: marker, mode: silent}
      - {at: 10, vehicle: 2, kind: blocked_way, seq: 3, short_m: 15}
      - {at: 0, vehicle: a, kind: mission_denied}
      - {at: 0, vehicle: b, kind: battery_unreported}
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

import yaml


class StubConfigError(ValueError):
    """A bad fault, scenario, mission file or command-line value for the stub."""


@dataclass(frozen=True, kw_only=True)
class LinkLoss:
    """Nothing is sent or received for `duration` simulated seconds."""

    duration: float


@dataclass(frozen=True, kw_only=True)
class PacketLoss:
    """Each packet, either way, is lost with probability `rate` (0 turns it off)."""

    rate: float


@dataclass(frozen=True, kw_only=True)
class Duplication:
    """Each packet, either way, is delivered twice with probability `rate`."""

    rate: float


@dataclass(frozen=True, kw_only=True)
class Slow:
    """The vehicle moves at `factor` times its commanded speed (late on its windows)."""

    factor: float


@dataclass(frozen=True, kw_only=True)
class PayloadFailure:
    """A payload component's heartbeat goes CRITICAL, stops (`silent`), or recovers (`ok`).

    `service` None means every payload of the vehicle.
    """

    service: str | None = None
    mode: str = "critical"


@dataclass(frozen=True, kw_only=True)
class BatteryDrain:
    """Extra battery drain in percent per simulated second, armed or not."""

    rate: float


@dataclass(frozen=True, kw_only=True)
class BatteryCharge:
    """The battery's charge is set to `level` percent now (a part-charged pack)."""

    level: float


@dataclass(frozen=True, kw_only=True)
class BatteryUnreported:
    """SYS_STATUS says the battery's remaining charge is unknown (-1, as a firmware does before its monitor
    has a reading); `on` False reports it again."""

    on: bool = True


@dataclass(frozen=True, kw_only=True)
class BlockedWay:
    """The way to mission item `seq` is blocked: the vehicle stops `short_m` before it, until a mission
    list is uploaded (or cleared) once it has stopped there: that is the way round."""

    seq: int
    short_m: float = 10.0


@dataclass(frozen=True, kw_only=True)
class Reboot:
    """The autopilot reboots: mission lost, disarmed, new boot time, silent for a moment."""

    silent_s: float = 2.0


@dataclass(frozen=True, kw_only=True)
class MissionDenied:
    """The vehicle refuses every mission upload (MISSION_COUNT, MISSION_WRITE_PARTIAL_LIST) with
    MAV_MISSION_DENIED and keeps the mission it holds; `on` False lifts it."""

    on: bool = True


@dataclass(frozen=True, kw_only=True)
class ArmRefused:
    """The vehicle refuses to arm, saying why as ArduPilot does ("Arm: <reason>"); `reason` "" lifts it."""

    reason: str = "Hardware safety switch"


Fault = (
    LinkLoss
    | PacketLoss
    | Duplication
    | Slow
    | PayloadFailure
    | BatteryDrain
    | BatteryCharge
    | BatteryUnreported
    | BlockedWay
    | Reboot
    | MissionDenied
    | ArmRefused
)

KINDS: dict[str, type] = {
    "link_loss": LinkLoss,
    "packet_loss": PacketLoss,
    "duplication": Duplication,
    "slow": Slow,
    "payload_failure": PayloadFailure,
    "battery_drain": BatteryDrain,
    "battery_charge": BatteryCharge,
    "battery_unreported": BatteryUnreported,
    "blocked_way": BlockedWay,
    "reboot": Reboot,
    "mission_denied": MissionDenied,
    "arm_refused": ArmRefused,
}


@dataclass(frozen=True, kw_only=True)
class ScheduledFault:
    """A fault applied `at` simulated seconds after the fleet starts.

    `vehicle` is a sysid, a vehicle name from the mission file, or None for every vehicle.
    """

    at: float
    vehicle: int | str | None
    fault: Fault


def parse_fault(spec: dict[str, Any], where: str = "fault") -> Fault:
    """Build a fault from a mapping with `kind` and the fault's own fields."""
    if not isinstance(spec, dict) or "kind" not in spec:
        raise StubConfigError(f"{where}: expected a mapping with 'kind' (one of {', '.join(KINDS)})")
    kind = spec["kind"]
    cls = KINDS.get(kind)
    if cls is None:
        raise StubConfigError(f"{where}: unknown kind {kind!r} (expected one of {', '.join(KINDS)})")
    names = {f.name: f for f in fields(cls)}
    args = {k: v for k, v in spec.items() if k not in ("kind", "at", "vehicle")}
    unknown = set(args) - set(names)
    if unknown:
        raise StubConfigError(
            f"{where}: {kind} has no field(s) {', '.join(sorted(unknown))} (fields: {', '.join(names) or 'none'})"
        )
    try:
        fault = cls(**args)
    except TypeError as exc:
        raise StubConfigError(f"{where}: {kind}: {exc}") from None
    _check(fault, where)
    return fault


def _check(fault: Fault, where: str) -> None:
    def number(name: str, lo: float | None = None, hi: float | None = None) -> None:
        v = getattr(fault, name)
        if isinstance(v, bool) or not isinstance(v, int | float):
            raise StubConfigError(f"{where}: {name} must be a number, got {v!r}")
        if (lo is not None and v < lo) or (hi is not None and v > hi):
            raise StubConfigError(f"{where}: {name} must be in [{lo}, {hi}], got {v!r}")

    match fault:
        case LinkLoss():
            number("duration", 0)
        case PacketLoss() | Duplication():
            number("rate", 0, 1)
        case Slow():
            number("factor", 0)
        case BatteryDrain():
            number("rate", 0)
        case BatteryCharge():
            number("level", 0, 100)
        case BlockedWay():
            number("seq", 1)
            number("short_m", 0)
        case Reboot():
            number("silent_s", 0)
        case ArmRefused():
            if not isinstance(fault.reason, str):
                raise StubConfigError(f"{where}: reason must be a text, got {fault.reason!r}")
        case MissionDenied() | BatteryUnreported():
            if not isinstance(fault.on, bool):
                raise StubConfigError(f"{where}: on must be true or false, got {fault.on!r}")
        case PayloadFailure():
            if fault.mode not in ("critical", "silent", "ok"):
                raise StubConfigError(f"{where}: mode must be critical, silent or ok, got {fault.mode!r}")


def parse_scenario(data: Any, source: str = "scenario") -> tuple[ScheduledFault, ...]:
    """Scheduled faults from the parsed YAML of a scenario file."""
    if not isinstance(data, dict) or not isinstance(data.get("faults"), list):
        raise StubConfigError(f"{source}: expected a mapping with a 'faults' list")
    out = []
    for i, entry in enumerate(data["faults"]):
        where = f"{source}: faults[{i}]"
        fault = parse_fault(entry, where)
        at = entry.get("at", 0)
        if isinstance(at, bool) or not isinstance(at, int | float) or at < 0:
            raise StubConfigError(f"{where}: at must be a number of seconds >= 0, got {at!r}")
        vehicle = entry.get("vehicle", "all")
        if vehicle == "all":
            vehicle = None
        elif isinstance(vehicle, bool) or not isinstance(vehicle, int | str):
            raise StubConfigError(f"{where}: vehicle must be a sysid, a name or 'all', got {vehicle!r}")
        out.append(ScheduledFault(at=float(at), vehicle=vehicle, fault=fault))
    return tuple(sorted(out, key=lambda s: s.at))


def load_scenario(path: str | Path) -> tuple[ScheduledFault, ...]:
    """Read a scenario YAML file."""
    p = Path(path)
    try:
        data = yaml.safe_load(p.read_text(encoding="utf-8"))
    except OSError as exc:
        raise StubConfigError(f"{p}: cannot read: {exc.strerror}") from None
    except yaml.YAMLError as exc:
        raise StubConfigError(f"{p}: not valid YAML: {exc}") from None
    return parse_scenario(data, str(p))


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
    battery_unreported: bool = False
