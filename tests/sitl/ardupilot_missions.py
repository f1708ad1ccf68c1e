"""What the ArduPilot SITL link and upload tests share: a small copter + rover mission file, planned and
projected as `gcs upload` does it, and a way to run a coroutine beside SITL instances in a namespace."""

from __future__ import annotations

import asyncio
import functools
from collections.abc import Awaitable, Callable, Sequence
from pathlib import Path
from typing import Any

from gcs.fleetplan import FleetPlan, prepare
from gcs.sitl import SitlFleet, SitlVehicle, vehicles_for
from missions.loader import load_mission, parse_mission
from missions.planner import PlannerConfig, plan
from tests.sitl.conftest import SPEEDUP, in_netns

# a copter photographs the ridge and moves a servo there, the rover drops a marker at the ford, then they
# meet; durations and the copter's altitude are not whole seconds or centimetres
MISSION = """
mission: sitl-upload
origin: {lat: 43.5650, lon: 1.4740, alt: 0}
weights: {time: 1.0, reward: 10.0, cost: 0.1}
map:
  points: {base: [0, 0], ford: [60, 20], ridge: [90, 110], goal: [140, 60]}
  roads: [[base, ford], [ford, goal], [ford, ridge], [ridge, goal]]
vehicles:
  a: {kind: copter, sysid: 11, link: LINK_a, start: base, speed: 8, altitude: 12.345,
      services: {fly: 1, cam_ir: 1, servo: 1}}
  c: {kind: rover, sysid: 12, link: LINK_c, start: base, speed: 4, services: {drive: 1, marker: 1}}
commands:
  servo: SERVO
goals:
  g: {all: [photo, mark, meet]}
tasks:
  photo:
    at: ridge
    recipes: [{name: ir, needs: {cam_ir: 1, servo: 1}, duration: [12.75, 12.75], reward: 5, cost: 1}]
  mark:
    at: ford
    recipes: [{name: drop, needs: {marker: 1}, duration: [8.4, 8.4], reward: 5, cost: 1}]
  meet:
    at: goal
    after: [photo, mark]
    recipes: [{name: meet, needs: {fly: 1, drive: 1}, duration: [5.5, 5.5], reward: 5, cost: 1}]
"""
GOOD_SERVO = "{command: DO_SET_SERVO, params: [9, 1900.5], end_params: [9, 1100]}"
KIND_OF = {"a": "copter", "c": "rover"}
NAME_OF = {"copter": "a", "rover": "c"}


def mission_text(links: dict[str, str], servo: str = GOOD_SERVO) -> str:
    text = MISSION.replace("SERVO", servo)
    for name, url in links.items():
        text = text.replace(f"LINK_{name}", url)
    return text


def sitl_vehicles() -> list[SitlVehicle]:
    """The mission's vehicles as SITL instances (a: instance 0, port 5760; c: instance 1, port 5770)."""
    return vehicles_for(parse_mission(mission_text({"a": "tcp://127.0.0.1:1", "c": "tcp://127.0.0.1:1"})))


def write_mission(tmp_path: Path, servo: str = GOOD_SERVO) -> Path:
    """The mission file with each vehicle's link on its SITL instance."""
    path = tmp_path / "mission.yaml"
    path.write_text(mission_text({v.name: v.url for v in sitl_vehicles()}, servo))
    assert {v.link for v in load_mission(path).vehicles.values()} == {v.url for v in sitl_vehicles()}
    return path


@functools.cache
def fleet_plan() -> FleetPlan:
    """The mission planned and projected as `gcs upload` does it (one worker, seed 0)."""
    mission = parse_mission(mission_text({v.name: v.url for v in sitl_vehicles()}))
    return prepare(mission, plan(mission, PlannerConfig(workers=1, seed=0, time_limit=20)))


def beside_sitl(
    netns,
    vehicles: Sequence[SitlVehicle],
    body: Callable[[SitlFleet], Awaitable[Any]],
    *,
    speedup: float = SPEEDUP,
    timeout: float = 90.0,
) -> Any:
    """Start SITL for `vehicles` in the test's namespace, then `await body(fleet)` there; its result."""

    def run() -> Any:
        with SitlFleet(vehicles, speedup=speedup) as fleet:
            return asyncio.run(asyncio.wait_for(body(fleet), timeout))

    return in_netns(netns, run, timeout=timeout + 30)
