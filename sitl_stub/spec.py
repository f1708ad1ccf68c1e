"""Values around a stub vehicle: what it is (`VehicleSpec`) and a snapshot of it (`VehicleState`)."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from sitl_stub import faults as F
from sitl_stub.faults import FaultState
from sitl_stub.firmware import FIRMWARES
from sitl_stub.item import Item
from sitl_stub.kinds import KINDS
from sitl_stub.kinematics import Position
from sitl_stub.payloads import payload_map


@dataclass(frozen=True, kw_only=True)
class VehicleSpec:
    """What a stub vehicle is: kind, firmware, ids, start position, speed and payloads.

    `alt` is the home altitude above mean sea level. `payloads` maps payload service
    names to component ids; None derives them from `services` with `payload_map`.
    `link` overrides the fleet's default link URL for this vehicle; `boot_time` (simulated
    seconds of MAV_STATE_BOOT) the fleet's. `firmware` is "ardupilot" (the default) or "px4".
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
    firmware: str = "ardupilot"

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise F.StubConfigError(f"vehicle kind must be copter or rover, got {self.kind!r}")
        if self.firmware not in FIRMWARES:
            raise F.StubConfigError(f"firmware must be {' or '.join(FIRMWARES)}, got {self.firmware!r}")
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
    """A snapshot of a stub vehicle for assertions (`StubFleet.state(sysid)`); mission numbers as on the wire."""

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
    firmware: str = "ardupilot"


__all__ = ["FaultState", "VehicleSpec", "VehicleState"]
