"""`gcs upload` of a mission with a geofence and rally points to stub vehicles over real UDP: each vehicle holds
its fence and rally list as ArduPilot keeps them, a vehicle's own (empty) fence is its own, and a fence the
vehicle refuses fails that vehicle alone, named."""

from __future__ import annotations

import asyncio
import json
import math

import pytest
from pymavlink.dialects.v20 import ardupilotmega as C

from gcs.fleetplan import prepare
from missions import load_mission
from missions.planner import PlannerConfig, plan
from sitl_stub.fleet import StubFleet
from tests.harness import GcsRun, gcs
from tests.integration.conftest import mission_on_free_port, read_params
from vehicles.firmware import ARDUPILOT
from vehicles.geo import to_latlon
from vehicles.link import open_link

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
        r = gcs("upload", str(path), "--workers", "1", "--json")
        states = {name: fleet.state(v.sysid) for name, v in mission.vehicles.items()}

        async def totals():  # what the stub says it holds, as ArduPilot SITL says it (tests/sitl)
            async with open_link(mission.vehicles["a"].link) as link:
                await link.vehicles.wait(1, timeout=10)
                return {
                    n: await read_params(link, v.sysid, ("FENCE_TOTAL", "RALLY_TOTAL"))
                    for n, v in mission.vehicles.items()
                }

        params = asyncio.run(totals())
    assert r.returncode == 1, r.stdout + r.stderr
    int8 = C.MAV_PARAM_TYPE_INT8
    assert params["a"] == {"FENCE_TOTAL": (7.0, int8), "RALLY_TOTAL": (2.0, int8)}
    assert params["d"] == {"FENCE_TOTAL": (0.0, int8), "RALLY_TOTAL": (2.0, int8)}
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


def _run(path, tmp_path, name: str) -> tuple[int, str, list[dict]]:
    """`gcs run` to its end: its exit code, its stderr and stdout, and its JSON lines."""
    run = GcsRun(path, tmp_path, name=name, journal=tmp_path / f"{name}.sqlite", tlog=False)
    rc = run.finish(timeout=120)
    return rc, run.stderr() + run.out_path.read_text(), run.lines()


@pytest.mark.timeout(150)
def test_gcs_run_puts_each_vehicle_s_fence_on_board_before_it_starts_and_starts_none_without_it(tmp_path):
    path, _ = mission_on_free_port(tmp_path, "fence.yaml")
    mission = load_mission(path)
    with StubFleet.from_mission_file(path, speedup=20).run_in_thread() as fleet:
        rc, err, records = _run(path, tmp_path, "run")
        fences = {n: fleet.state(v.sysid).fence for n, v in mission.vehicles.items()}
    assert rc == 0, err
    ups = [(x["vehicle"], x["what"], x["items"], x["ok"]) for x in records if x["type"] == "fence_upload"]
    assert sorted(ups) == sorted((v, w, n, True) for v in "abcd" for w, n in (("fence", 5), ("rally", 2)))
    first_start = min(i for i, x in enumerate(records) if x["type"] == "firing")
    assert max(i for i, x in enumerate(records) if x["type"] == "fence_upload") < first_start
    assert all(len(f) == 5 for f in fences.values())
    assert records[-1]["type"] == "finished" and records[-1]["status"] == "complete"
    # every vehicle refuses its fence (too many vertices): none has what the plan needs on board, none starts
    ring = ", ".join(
        f"[{43.565 + 0.008 * math.sin(k / 12):.7f}, {1.474 + 0.011 * math.cos(k / 12):.7f}]" for k in range(75)
    )
    lines = path.read_text().splitlines(keepends=True)
    at = next(i for i, ln in enumerate(lines) if ln.startswith("    polygon: [[43.56410"))
    big = tmp_path / "big.yaml"
    big.write_text("".join([*lines[:at], f"    polygon: [{ring}]\n", *lines[at + 1 :]]))
    with StubFleet.from_mission_file(big, speedup=20).run_in_thread() as fleet:
        rc, err, _ = _run(big, tmp_path, "big")
        armed = [fleet.state(v.sysid).armed for v in mission.vehicles.values()]
    assert rc != 0 and armed == [False] * 4
    assert "no vehicle has the plan's mission on board" in err
    assert "a: fence upload failed: mission rejected: vehicle 1 rejected the mission: MAV_MISSION_NO_SPACE" in err
    assert "Traceback" not in err
