"""A PX4 SITL quad re-uploaded while it is inside its photo task carries on there (issue 23, item 1). PX4 has
no partial write: the repaired mission goes up whole, and MISSION_SET_CURRENT after it puts the quad back on
the wait it was in. Its partner, an ArduRover SITL with a camera, is killed as the quad's photo begins; the
repair gives the rover's photo to the quad."""

from __future__ import annotations

import pytest

from gcs.px4_sitl import Px4Fleet, Px4Vehicle, px4_unavailable
from gcs.sitl import SitlFleet, SitlVehicle
from missions.loader import load_mission
from tests.sitl.conftest import in_netns
from tests.sitl.px4_missions import SIH_HOME
from tests.sitl.test_run_ardupilot import Run
from vehicles.geo import to_latlon

pytestmark = pytest.mark.timeout(330)
LAT, LON = SIH_HOME
PAIR = f"""
mission: px4-reupload
origin: {{lat: {LAT}, lon: {LON}, alt: 0}}
weights: {{time: 1.0, reward: 10.0, cost: 0.1}}
map:
  points: {{base: [0, 0], ridge: [10, 25], east: [14, 0], far: [24, 8]}}
  roads: [[base, east], [east, far], [base, ridge]]
vehicles:
  q: {{kind: copter, sysid: 1, link: "udpin://127.0.0.1:14550", firmware: px4, start: base, speed: 4, altitude: 6,
      services: {{fly: 1, cam_ir: 1}}}}
  c: {{kind: rover, sysid: 12, link: "tcp://127.0.0.1:5760", firmware: ardupilot, start: base, speed: 2,
      services: {{drive: 1, cam_ir: 1}}}}
goals:
  g: {{all: [photo, east, far]}}
tasks:
  photo:
    at: ridge
    recipes: [{{name: ir, needs: {{cam_ir: 1}}, duration: [40, 40], reward: 5, cost: 1}}]
  east:
    at: east
    recipes: [{{name: ir, needs: {{cam_ir: 1}}, duration: [3, 3], reward: 5, cost: 1}}]
  far:
    at: far
    after: [east]
    recipes: [{{name: ir, needs: {{cam_ir: 1}}, duration: [3, 3], reward: 5, cost: 1}}]
"""


def test_a_px4_quad_re_uploaded_inside_its_photo_carries_on_there(netns, tmp_path):
    if px4_unavailable():
        pytest.skip(f"PX4 SITL unavailable: {px4_unavailable()}")
    path = tmp_path / "mission.yaml"
    path.write_text(PAIR)
    mission = load_mission(path)
    lat, lon = to_latlon(LAT, LON, *mission.map.points["base"])
    rover = SitlVehicle(name="c", kind="rover", sysid=12, instance=0, lat=lat, lon=lon)

    def body():
        with (
            Px4Fleet([Px4Vehicle(name="q", kind="copter", instance=0)], seconds=300),
            SitlFleet([rover], speedup=1.0) as rovers,
        ):
            run = Run(path, tmp_path, "--time-scale", "1", "--heartbeat-timeout", "2", "--wait", "60")
            first = run.wait_for(lambda r: r["type"] == "plan")
            assert first["tasks"]["photo"]["agents"] == ["q"] and first["tasks"]["far"]["agents"] == ["c"], first
            run.wait_for(lambda r: r["type"] == "firing" and "photo" in r["started"], timeout=150)
            rovers.kill("c")
            rc = run.finish(timeout=240)
            return rc, run.lines(), run.stderr()

    rc, lines, err = in_netns(netns, body, timeout=320)
    assert rc == 0, err[-2500:] + "\n".join(map(str, lines[-15:]))
    v2 = next(r for r in lines if r["type"] == "plan" and r["version"] == 2)
    assert "q" in v2["uploaded"] and v2["tasks"]["far"]["agents"] == ["q"], v2
    first = next(r for r in lines if r["type"] == "plan")
    assert v2["tasks"]["photo"]["start"] == first["tasks"]["photo"]["start"], "the photo carries on"
    uploads = [(r["vehicle"], r["version"], r["partial"], r["ok"]) for r in lines if r["type"] == "upload"]
    assert ("q", 2, False, True) in uploads, uploads  # PX4: the whole mission
    firings = [r for r in lines if r["type"] == "firing"]
    began = [r for r in firings if "photo" in r["started"]]
    assert len(began) == 1, f"the photo started again after the re-upload: {firings}"
    ended = next(r["time"] for r in firings if "photo" in r["finished"])
    assert ended - began[0]["time"] < 40.0 + 15.0, (began[0]["time"], ended)
    finished = next(r for r in lines if r["type"] == "finished")
    assert finished["status"] == "complete" and "far" in finished["done"], finished
