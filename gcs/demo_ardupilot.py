"""`gcs demo --ardupilot`: the bundled paper mission on four ArduPilot SITL instances (two ArduCopter, two
ArduRover) in a private network namespace, with the paper's faults made the ArduPilot way:

- the IR camera fails: the copter's camera component (a MAVLink camera on its second serial port, which
  ArduPilot routes to the GCS) reports MAV_STATE_CRITICAL;
- a rover runs slow: MAV_CMD_DO_CHANGE_SPEED to a quarter of its speed, on its second serial port (the
  GCS's new mission, entering AUTO again, restores its cruise speed);
- a copter's link is lost: its SITL process is killed;
- the road is blocked: an exclusion fence on the rover's road, enabled with FENCE_ACTION HOLD, stops it
  there as an obstacle would (lifted once the GCS has noticed, so that the rover can turn back).
"""

from __future__ import annotations

import contextlib
from collections.abc import Callable, Iterator, Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from gcs.commands.demo import DEMO_MISSION, LATE_AFTER
from gcs.demo_faults import ROAD, DemoFaults
from gcs.execution.monitor import MonitorConfig
from gcs.execution.runner import component_services
from gcs.sitl import Companion, SitlFleet, on_sitl, vehicles_for
from missions.loader import load_mission
from missions.model import Mission
from missions.planner import PlannerConfig
from vehicles.geo import to_latlon

if TYPE_CHECKING:
    from gcs.console.live import LiveBackend

CAMERA = mavlink.MAV_COMP_ID_CAMERA
FENCE_RADIUS = 6.0  # metres: a roadblock, well clear of every other road
# mission seconds past a window before it is missed: real vehicles accelerate, and a rover sent back the
# way it came turns round (about 10 s), which the planner's distance / speed does not count
GRACE = 10.0
LATE = LATE_AFTER + GRACE  # behind the initial plan before late, for the same reason


def payload_components(services: Mapping[str, int]) -> dict[int, int]:
    """compid -> MAV_TYPE of the payload components a vehicle with these services carries."""
    return {
        c: mavlink.MAV_TYPE_CAMERA if s.startswith("cam") else mavlink.MAV_TYPE_ONBOARD_CONTROLLER
        for c, s in component_services(services).items()
    }


class ArduPilotFaults(DemoFaults):
    """The demo's faults on SITL vehicles (the console's FaultSource), chosen from the plan as on the stub."""

    who = "the demo"

    def __init__(
        self, fleet: SitlFleet, companions: Mapping[str, Companion], mission: Mission, *, scheduled: Sequence[str] = ()
    ) -> None:
        super().__init__(None, mission, scheduled=scheduled)
        self.fleet, self.companions = fleet, companions

    def _inject(self, key: str, state) -> str:
        from sitl_stub.faults import StubConfigError

        if key == "ir-camera":
            v = self._stereo_copter(state.schedule)
            self.companions[v].set_status(CAMERA, mavlink.MAV_STATE_CRITICAL)
            return f"{v}: IR camera fails (its camera component's heartbeat goes CRITICAL)"
        if key == "slow-rover":
            v = self._aligning_rover(state.schedule)
            slow = self.mission.vehicles[v].speed / 4
            self.companions[v].change_speed(slow)
            return f"{v}: slowed to {slow:g} m/s (MAV_CMD_DO_CHANGE_SPEED), a quarter of its speed"
        if key == "lost-link":
            v = self._busiest_copter(state.schedule, state)
            self.fleet.kill(v)
            return f"{v}: its SITL process is killed (the vehicle and its link are gone)"
        v, _ = self._rover_on_road(state)
        points, o = self.mission.map.points, self.mission.origin
        east, north = ((points[ROAD[0]][i] + points[ROAD[1]][i]) / 2 for i in (0, 1))
        lat, lon = to_latlon(o.lat, o.lon, east, north)
        if not self.companions[v].exclusion_circle(lat, lon, FENCE_RADIUS):
            raise StubConfigError(f"{v} did not take the exclusion fence")
        self.lift[("road_blocked", v)] = lambda: self.companions[v].set_param("FENCE_ENABLE", 0)
        return f"{v}: an obstacle on the road {ROAD[0]}–{ROAD[1]} (an exclusion fence, FENCE_ACTION HOLD)"


@contextlib.contextmanager
def ardupilot_backend(
    speed: float,
    *,
    scheduled: Sequence[str] = (),
    max_seconds: float | None = 600.0,
    on_record: Callable[[dict[str, Any]], None] | None = None,
    planner: PlannerConfig | None = None,
    auto_repair: bool = True,
    on_ready: Callable[[str], None] | None = None,
    tlog_dir: str | None = None,
) -> Iterator[LiveBackend]:
    """SITL vehicles for the demo mission and a LiveBackend on them; this thread must be in a private
    network namespace (the caller re-execs itself into one). Everything is stopped on exit."""
    from gcs.console.live import LiveBackend

    mission = load_mission(DEMO_MISSION)
    vehicles = vehicles_for(mission)
    with SitlFleet(vehicles, speedup=speed) as fleet:
        companions: dict[str, Companion] = {}
        backend = None
        try:
            for v in vehicles:
                companions[v.name] = Companion(
                    v, payload_components(mission.vehicles[v.name].services), speedup=speed
                ).start(timeout=60.0)  # after a reboot for CAM1_TYPE the second serial port comes late
            if on_ready is not None:
                on_ready(
                    ", ".join(
                        f"{v.name}: {Path(fleet.binaries, 'ardu' + v.kind).name} sysid {v.sysid} on {v.url}"
                        for v in vehicles
                    )
                )
            backend = LiveBackend(
                DEMO_MISSION,
                on_sitl(mission, vehicles),
                time_scale=speed,
                faults=ArduPilotFaults(fleet, companions, mission, scheduled=scheduled),
                max_seconds=max_seconds,
                planner_config=planner or PlannerConfig(workers=2, seed=0, time_limit=10),
                monitor=MonitorConfig(late_after=LATE, grace=GRACE),
                on_record=on_record,
                auto_repair=auto_repair,
                wait=60.0,
                tlog_dir=tlog_dir,
            )
            yield backend
        finally:
            if backend is not None:
                backend.shutdown()
            for c in companions.values():
                c.close()
