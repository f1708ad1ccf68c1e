"""`gcs demo --px4`: a mixed fleet on real firmware, a PX4 SITL quad (SIH) and an ArduRover SITL, flying
`missions/examples/mixed-px4.yaml` (they meet at the goal), in a private network namespace. PX4's SIH runs
in real time, so the demo does too (`--speed` is not used)."""

from __future__ import annotations

import contextlib
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import TYPE_CHECKING, Any

from gcs.execution.monitor import MonitorConfig
from gcs.px4_sitl import Px4Fleet, Px4Vehicle
from gcs.sitl import SitlFleet, SitlVehicle
from missions.loader import load_mission
from missions.planner import PlannerConfig
from vehicles.geo import to_latlon

if TYPE_CHECKING:
    from gcs.console.live import LiveBackend

MIXED_MISSION = Path(__file__).resolve().parents[1] / "missions" / "examples" / "mixed-px4.yaml"
GRACE = 30.0  # a real quad's take-off and a rover's turns are slower than distance / speed


@contextlib.contextmanager
def px4_backend(
    *,
    max_seconds: float | None = 600.0,
    on_record: Callable[[dict[str, Any]], None] | None = None,
    auto_repair: bool = True,
    on_ready: Callable[[str], None] | None = None,
    tlog_dir: str | None = None,
) -> Iterator[LiveBackend]:
    """PX4 and ArduPilot SITL for the mixed mission and a LiveBackend on them; this thread must be in a private
    network namespace. Everything is stopped on exit."""
    from gcs.console.live import LiveBackend

    mission = load_mission(MIXED_MISSION)
    px4 = [
        Px4Vehicle(name=n, kind=v.kind, instance=v.sysid - 1)
        for n, v in mission.vehicles.items()
        if v.firmware == "px4"
    ]
    ardu = []
    for i, (n, v) in enumerate((n, v) for n, v in mission.vehicles.items() if v.firmware == "ardupilot"):
        east, north = mission.map.points[v.start]
        lat, lon = to_latlon(mission.origin.lat, mission.origin.lon, east, north)
        ardu.append(SitlVehicle(name=n, kind=v.kind, sysid=v.sysid, instance=i, lat=lat, lon=lon))
    seconds = (max_seconds or 600.0) + 60
    with Px4Fleet(px4, seconds=seconds), SitlFleet(ardu, speedup=1.0):
        if on_ready is not None:
            on_ready(
                ", ".join(
                    [f"{v.name}: PX4 {v.kind} sysid {v.sysid} on udp 14550" for v in px4]
                    + [f"{v.name}: ArduPilot {v.kind} sysid {v.sysid} on {v.url}" for v in ardu]
                )
            )
        backend = LiveBackend(
            MIXED_MISSION,
            mission,
            time_scale=1.0,
            max_seconds=max_seconds,
            planner_config=PlannerConfig(workers=2, seed=0, time_limit=10),
            monitor=MonitorConfig(late_after=120.0, grace=GRACE),
            on_record=on_record,
            auto_repair=auto_repair,
            wait=60.0,
            tlog_dir=tlog_dir,
        )
        try:
            yield backend
        finally:
            backend.shutdown()
