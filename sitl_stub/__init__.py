"""A pure-Python MAVLink vehicle simulator (imports none of gcs, missions, vehicles).

The Python API in one place; see docs/sitl-stub.md.
"""

from sitl_stub.faults import (
    BatteryDrain,
    BlockedWay,
    Duplication,
    Fault,
    LinkLoss,
    PacketLoss,
    PayloadFailure,
    Reboot,
    ScheduledFault,
    Slow,
    StubConfigError,
    load_scenario,
)
from sitl_stub.fleet import StubFleet
from sitl_stub.item import Item
from sitl_stub.mission_protocol import MissionServer
from sitl_stub.vehicle import VehicleSpec, VehicleState

__all__ = [
    "BatteryDrain",
    "BlockedWay",
    "Duplication",
    "Fault",
    "Item",
    "LinkLoss",
    "MissionServer",
    "PacketLoss",
    "PayloadFailure",
    "Reboot",
    "ScheduledFault",
    "Slow",
    "StubConfigError",
    "StubFleet",
    "VehicleSpec",
    "VehicleState",
    "load_scenario",
]
