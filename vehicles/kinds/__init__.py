"""Vehicle kinds, one file each, behind the small `VehicleKind` protocol."""

from vehicles.kinds.base import ArduKind, ServiceAction, VehicleKind
from vehicles.kinds.copter import COPTER
from vehicles.kinds.rover import ROVER

KINDS: dict[str, ArduKind] = {"copter": COPTER, "rover": ROVER}


def kind_of(name: str) -> ArduKind:
    """The kind called `name` (copter, rover)."""
    return KINDS[name]


__all__ = ["COPTER", "KINDS", "ROVER", "ArduKind", "ServiceAction", "VehicleKind", "kind_of"]
