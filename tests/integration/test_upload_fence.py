"""`gcs upload` of a mission with a geofence and rally points to stub vehicles over real UDP: each vehicle holds
its fence and rally list as ArduPilot keeps them, a vehicle's own (empty) fence is its own, and a fence the
vehicle refuses fails that vehicle alone, named."""

from __future__ import annotations

import json
import math
import subprocess
import sys

import pytest

from gcs.fleetplan import prepare
from missions import load_mission
from missions.planner import PlannerConfig, plan
from sitl_stub.fleet import StubFleet
from tests.integration.conftest import mission_on_free_port
from vehicles.firmware import ARDUPILOT
from vehicles.geo import to_latlon

pytestmark = pytest.mark.slow


def _kept(items, stored) -> list[tuple]:
    """(command, frame, x, y, param1, z) of what the GCS's ArduPilot model says is kept, and of what is."""
    want = []
    for it in items:
        k = ARDUPILOT.stored(ARDUPILOT.on_wire(it))
        want.append((k.command, k.frame, *k.wire_xy(), k.param1, k.z))
    have = [(s.command, s.frame, s.x, s.y, s.param1, s.z) for s in stored]
    return [want, have]


def test_fence_and_rally_go_to_every_vehicle_that_has_them_verified(tmp_path):
    path, _ = mission_on_free_port(tmp_path, "fence.yaml")
    # rover d: no fence of its own (an empty list), and a fence too big for rover c (ArduPilot keeps 70 items)
    corners = [to_latlon(43.565, 1.474, 900 * math.cos(k / 12), 900 * math.sin(k / 12)) for k in range(75)]
    ring = ", ".join(f"[{lat:.7f}, {lon:.7f}]" for lat, lon in corners)
    text = path.read_text()
    text = text.replace("    start: base\n    speed: 4\n", "    start: base\n    speed: 4\n    geofence: []\n", 2)
    path.write_text(text.replace("    geofence: []\n", f"    geofence: [{{polygon: [{ring}], inclusion: true}}]\n", 1))
    mission = load_mission(path)
    assert len(mission.fence_of("c")) == 1 and mission.fence_of("d") == ()
    fp = prepare(mission, plan(mission, PlannerConfig(workers=1, seed=0)))
    with StubFleet.from_mission_file(path, speedup=10).run_in_thread() as fleet:
        r = subprocess.run([sys.executable, "-m", "gcs.cli", "upload", str(path), "--workers", "1", "--json"],
                           capture_output=True, text=True, timeout=120)
        states = {name: fleet.state(v.sysid) for name, v in mission.vehicles.items()}
    assert r.returncode == 1, r.stdout + r.stderr
    got = {row["vehicle"]: row for row in json.loads(r.stdout)}
    for name in ("a", "b"):
        assert (got[name]["ok"], got[name]["fence"], got[name]["rally"]) == (True, 5, 2), got[name]
        want, have = _kept(fp.fence[name], states[name].fence)
        assert want == have and len(have) == 5
        want, have = _kept(fp.rally[name], states[name].rally)
        assert want == have and [z for *_, z in have] == [30.0, 40.0]
    assert (got["d"]["ok"], got["d"]["fence"], got["d"]["rally"]) == (True, 0, 2)
    assert states["d"].fence == () and len(states["d"].rally) == 2 and "d" not in fp.fence
    # c: its mission verified, then its fence refused, said so (and no rally uploaded after it)
    assert got["c"]["ok"] is False and got["c"]["verified"] is False
    assert got["c"]["error"].startswith("fence: mission rejected: vehicle 3 rejected the mission: MAV_MISSION_NO_SPACE")
    assert len(states["c"].mission) == len(fp.items["c"]) and states["c"].rally == ()
    assert "Traceback" not in r.stderr
