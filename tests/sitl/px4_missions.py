"""What the PX4 SITL tests share: a quad + rover mission on PX4's SIH home, planned and projected as
`gcs upload` does it, and a way to run a coroutine beside PX4 instances in a namespace."""

from __future__ import annotations

import asyncio
import functools
from collections.abc import Awaitable, Callable, Sequence
from pathlib import Path
from typing import Any

from gcs.fleetplan import FleetPlan, prepare
from gcs.px4_sitl import GCS_URL, Px4Fleet, Px4Vehicle
from missions.loader import load_mission, parse_mission
from missions.planner import PlannerConfig, plan
from tests.sitl.conftest import in_netns

# SIH puts every instance at the same home (PX4's default, Zürich airfield): the mission's origin
SIH_HOME = (47.397742, 8.545594)
# the quad photographs the ridge (camera trigger, then an actuator), the rover moves an actuator at the ford,
# then they meet; durations and the quad's altitude are not whole seconds or centimetres
MISSION = """
mission: px4-sitl
origin: {lat: LAT, lon: LON, alt: 0}
weights: {time: 1.0, reward: 10.0, cost: 0.1}
map:
  points: {base: [0, 0], ford: [30, 10], ridge: [40, 50], goal: [60, 30]}
  roads: [[base, ford], [ford, goal], [ford, ridge], [ridge, goal]]
vehicles:
  q: {kind: copter, sysid: 1, link: URL, firmware: px4, start: base, speed: 5, altitude: 8.345,
      services: {fly: 1, cam_ir: 1, arm: 1}}
  r: {kind: rover, sysid: 2, link: URL, firmware: px4, start: base, speed: 3, services: {drive: 1, marker: 1}}
commands:
  marker: {command: DO_SET_ACTUATOR, params: [0.5], end_params: [-0.5]}
  arm: ARM
goals:
  g: {all: [photo, mark, meet]}
tasks:
  photo:
    at: ridge
    recipes: [{name: ir, needs: {cam_ir: 1, arm: 1}, duration: [4.75, 4.75], reward: 5, cost: 1}]
  mark:
    at: ford
    recipes: [{name: drop, needs: {marker: 1}, duration: [3.4, 3.4], reward: 5, cost: 1}]
  meet:
    at: goal
    after: [photo, mark]
    recipes: [{name: meet, needs: {fly: 1, drive: 1}, duration: [2.5, 2.5], reward: 5, cost: 1}]
"""
GOOD_ARM = "{command: DO_SET_ACTUATOR, params: [1], end_params: [-1]}"
VEHICLES = [
    Px4Vehicle(name="q", kind="copter", instance=0),
    Px4Vehicle(name="r", kind="rover", instance=1),
]


def mission_text(arm: str = GOOD_ARM, url: str = GCS_URL) -> str:
    lat, lon = SIH_HOME
    return MISSION.replace("LAT", str(lat)).replace("LON", str(lon)).replace("URL", url).replace("ARM", arm)


def write_mission(tmp_path: Path, arm: str = GOOD_ARM) -> Path:
    path = tmp_path / "mission.yaml"
    path.write_text(mission_text(arm))
    load_mission(path)  # a bad file fails here, not in the subprocess
    return path


@functools.cache
def fleet_plan(arm: str = GOOD_ARM) -> FleetPlan:
    """The mission planned and projected as `gcs upload` does it (one worker, seed 0)."""
    mission = parse_mission(mission_text(arm))
    return prepare(mission, plan(mission, PlannerConfig(workers=1, seed=0, time_limit=20)))


def beside_px4(
    netns,
    vehicles: Sequence[Px4Vehicle],
    body: Callable[[Px4Fleet], Awaitable[Any]],
    *,
    timeout: float = 120.0,
) -> Any:
    """Start PX4 for `vehicles` in the test's namespace (for at most timeout + 30 s), then `await body(fleet)`."""

    def run() -> Any:
        with Px4Fleet(vehicles, seconds=timeout + 30) as fleet:
            return asyncio.run(asyncio.wait_for(body(fleet), timeout))

    return in_netns(netns, run, timeout=timeout + 40)
