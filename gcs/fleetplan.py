"""From a solved schedule to what goes on the wire: the plan net and every vehicle's mission items."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field

from missions.model import Mission
from missions.net.build import build_net
from missions.net.petri import PlanNet
from missions.schedule import Schedule
from vehicles.fence_items import fence_items, rally_items
from vehicles.from_plan import fleet_items
from vehicles.items import MissionItem


@dataclass(frozen=True, kw_only=True)
class FleetPlan:
    """A plan ready to fly: schedule, its net, and the items of each vehicle (by name)."""

    mission: Mission
    schedule: Schedule
    net: PlanNet
    items: Mapping[str, tuple[MissionItem, ...]]
    # the geofence (mission type 1) and rally points (type 2) of the vehicles that have them
    fence: Mapping[str, tuple[MissionItem, ...]] = field(default_factory=dict)
    rally: Mapping[str, tuple[MissionItem, ...]] = field(default_factory=dict)


def prepare(mission: Mission, schedule: Schedule) -> FleetPlan:
    """Build the plan net and project it onto each vehicle's MAVLink items."""
    net = build_net(schedule, mission)
    return FleetPlan(
        mission=mission,
        schedule=schedule,
        net=net,
        items=fleet_items(net, mission, schedule),
        **fence_and_rally(mission),
    )


def fence_and_rally(mission: Mission) -> dict[str, dict[str, tuple[MissionItem, ...]]]:
    """FleetPlan's `fence` and `rally`: the items of each vehicle that has a geofence or rally points."""
    return {
        "fence": {v: fence_items(mission.fence_of(v)) for v in mission.vehicles if mission.fence_of(v)},
        "rally": {v: rally_items(mission.rally_of(v)) for v in mission.vehicles if mission.rally_of(v)},
    }
