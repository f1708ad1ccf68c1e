"""`gcs run` against stub copters over UDP: a copter re-uploaded while it is inside a photo task carries on
there (issue 23, item 1). Its photo is not taken twice, and the task is not started twice."""

from __future__ import annotations

from collections import Counter
from pathlib import Path

import pytest

from sitl_stub import faults as F
from sitl_stub.fleet import StubFleet
from tests.harness import GcsRun, free_port

pytestmark = [pytest.mark.slow, pytest.mark.timeout(150)]
SCALE = 10
SYSID = {"a": 1, "b": 2}

# Two copters, two photo tasks each (20 s), 100 battery units each; the plan gives t1, t3 to one copter
# and t2, t4 to the other. Each photo task consumes 20 units.
MISSION = """\
mission: reupload-pair
origin: {lat: -35.363262, lon: 149.165237, alt: 584}
weights: {time: 1.0, reward: 10.0, cost: 0.1}
map:
  points: {base: [0, 0], p1: [60, 0], p2: [0, 60], p3: [120, 0], p4: [0, 120]}
vehicles:
  a: {kind: copter, sysid: 1, link: "udpin://127.0.0.1:PORT", start: base, speed: 10, altitude: 20,
      services: {fly: 1, cam_ir: 1}, consumables: {battery: 100}}
  b: {kind: copter, sysid: 2, link: "udpin://127.0.0.1:PORT", start: base, speed: 10, altitude: 20,
      services: {fly: 1, cam_ir: 1}, consumables: {battery: 100}}
goals:
  all: {all: [t1, t2, t3, t4]}
tasks:
  t1: {at: p1, recipes: [{name: r, needs: {cam_ir: 1}, duration: [20, 20], reward: 5, cost: 1, consumes: {battery: 20}}]}
  t2: {at: p2, recipes: [{name: r, needs: {cam_ir: 1}, duration: [20, 20], reward: 5, cost: 1, consumes: {battery: 20}}]}
  t3: {at: p3, after: [t1], recipes: [{name: r, needs: {cam_ir: 1}, duration: [20, 20], reward: 5, cost: 1,
       consumes: {battery: 20}}]}
  t4: {at: p4, after: [t2], recipes: [{name: r, needs: {cam_ir: 1}, duration: [20, 20], reward: 5, cost: 1,
       consumes: {battery: 20}}]}
"""


class Gcs(GcsRun):
    time_scale = SCALE
    max_seconds = 90.0
    wait_s, finish_s = 60.0, 120.0


def test_a_copter_re_uploaded_inside_its_photo_task_does_not_take_the_photo_again(tmp_path: Path):
    path = tmp_path / "reupload.yaml"
    path.write_text(MISSION.replace("PORT", str(free_port())))
    with StubFleet.from_mission_file(path, speedup=SCALE, ready_after=0.5) as fleet:
        gcs = Gcs(path, tmp_path)
        first = gcs.wait_for(lambda r: r["type"] == "plan" and r["version"] == 1)
        # the copter whose second task comes after t2: inside it, the other copter's battery fails
        second = {a for t, e in first["tasks"].items() if t in ("t3", "t4") for a in e["agents"]}
        assert len(second) == 2, first["tasks"]
        owner = {t: e["agents"][0] for t, e in first["tasks"].items()}
        busy, weak = owner["t4"], owner["t3"]
        gcs.wait_for(lambda r: r["type"] == "firing" and "t4" in r["started"])
        fleet.inject(SYSID[weak], F.BatteryDrain(rate=20.0))
        gcs.wait_for(lambda r: r["type"] == "event" and r.get("kind") == "battery_low" and r["vehicle"] == weak)
        new = gcs.wait_for(lambda r: r["type"] == "plan" and r["version"] == 2)
        assert gcs.finish() == 0, gcs.stderr()
        images = {v: fleet.state(s).images for v, s in SYSID.items()}
    assert busy in new["uploaded"], "the busy copter gets the weak one's work while inside t4"
    assert new["tasks"]["t4"]["start"] == first["tasks"]["t4"]["start"], "t4 carries on in the repaired plan"
    started = Counter(t for r in gcs.of("firing") for t in r["started"])
    assert started["t4"] == 1, f"t4 started twice: {gcs.of('firing')}"
    # the wait carried on with the time left: t4 lasts its 20 s and the hold and upload (about 3 mission s
    # here, 8 allowed for a loaded machine), not the 30 s a wait restarted from the beginning takes
    began = next(r["time"] for r in gcs.of("firing") if "t4" in r["started"])
    ended = next(r["time"] for r in gcs.of("firing") if "t4" in r["finished"])
    assert ended - began < 20.0 + 8.0, (began, ended)
    assert gcs.of("finished")[-1]["status"] == "complete"
    # the busy copter's own camera: one picture per photo task it did (t2, t4, and what it took over)
    last = gcs.of("plan")[-1]
    mine = [t for t, e in last["tasks"].items() if busy in e["agents"]]
    assert images[busy] == len(mine), (images, last["tasks"])
