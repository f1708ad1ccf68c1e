"""`gcs run` on a mixed fleet, as a user runs it: a PX4 SITL quad (SIH) and an ArduRover SITL meet at a point;
the rover's marker fails on the way (its payload component says CRITICAL) and the repair, local to the rover,
re-plans and re-uploads the ArduPilot rover only: the PX4 quad keeps its mission and flies to the end."""

from __future__ import annotations

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from gcs.px4_sitl import Px4Fleet, Px4Vehicle, px4_unavailable
from gcs.sitl import Companion, SitlFleet, SitlVehicle
from missions.loader import load_mission
from tests.sitl.conftest import in_netns
from tests.sitl.px4_missions import SIH_HOME
from tests.sitl.test_run_ardupilot import Run, frames
from vehicles.geo import to_latlon

pytestmark = pytest.mark.timeout(330)
LAT, LON = SIH_HOME
MIXED = f"""
mission: mixed-fleet
origin: {{lat: {LAT}, lon: {LON}, alt: 0}}
weights: {{time: 1.0, reward: 10.0, cost: 0.1}}
map:
  points: {{base: [0, 0], ford: [12, 4], ridge: [10, 25], goal: [24, 14]}}
  roads: [[base, ford], [ford, goal], [base, goal]]
vehicles:
  q: {{kind: copter, sysid: 1, link: "udpin://127.0.0.1:14550", firmware: px4, start: base, speed: 4, altitude: 6,
      services: {{fly: 1, cam_ir: 1}}}}
  c: {{kind: rover, sysid: 12, link: "tcp://127.0.0.1:5760", firmware: ardupilot, start: base, speed: 2,
      services: {{drive: 1, marker: 1}}}}
goals:
  g: {{all: [photo, meet]}}
tasks:
  photo:
    at: ridge
    recipes: [{{name: ir, needs: {{cam_ir: 1}}, duration: [3, 3], reward: 5, cost: 1}}]
  mark:
    at: ford
    optional: true
    recipes: [{{name: drop, needs: {{marker: 1}}, duration: [25, 25], reward: 5, cost: 1}}]
  meet:
    at: goal
    after: [photo, mark]
    recipes: [{{name: meet, needs: {{fly: 1, drive: 1}}, duration: [3, 3], reward: 5, cost: 1}}]
"""
MARKER = mavlink.MAV_COMP_ID_USER1  # the rover's marker payload (gcs.execution.runner.component_services)


def test_a_px4_quad_and_an_ardupilot_rover_meet_and_a_rover_fault_is_repaired_without_touching_the_quad(
    netns, tmp_path
):
    if px4_unavailable():
        pytest.skip(f"PX4 SITL unavailable: {px4_unavailable()}")
    path = tmp_path / "mission.yaml"
    path.write_text(MIXED)
    mission = load_mission(path)
    start = mission.map.points["base"]
    lat, lon = to_latlon(LAT, LON, start[0], start[1])
    rover = SitlVehicle(name="c", kind="rover", sysid=12, instance=0, lat=lat, lon=lon)

    def body():
        with (
            Px4Fleet([Px4Vehicle(name="q", kind="copter", instance=0)], seconds=300),
            SitlFleet([rover], speedup=1.0),
        ):
            marker = Companion(rover, {MARKER: mavlink.MAV_TYPE_ONBOARD_CONTROLLER}).start()
            try:
                run = Run(
                    path,
                    tmp_path,
                    "--time-scale",
                    "1",
                    "--late-after",
                    "120",
                    "--grace",
                    "60",
                    "--wait",
                    "60",
                )
                run.wait_for(lambda r: r["type"] == "firing" and "mark" in r["started"], timeout=150)
                marker.set_status(MARKER, mavlink.MAV_STATE_CRITICAL)  # the marker fails as the rover uses it
                rc = run.finish(timeout=240)
            finally:
                marker.close()
            return rc, run.lines(), run.stderr()

    rc, lines, err = in_netns(netns, body, timeout=320)
    assert rc == 0, err[-2500:] + "\n".join(map(str, lines[-15:]))
    lost = next(r for r in lines if r["type"] == "event")
    assert (lost["kind"], lost["vehicle"]) == ("service_lost", "c"), lost
    repair = next(r for r in lines if r["type"] == "repair")
    assert repair["dropped"] == ["mark"], repair
    v2 = next(r for r in lines if r["type"] == "plan" and r["version"] == 2)
    assert v2["uploaded"] == ["c"], v2  # the quad's items are the same: not sent again
    # every release went through (PX4 runs the camera trigger after a hold at once: past it is released)
    assert not [r for r in lines if r["type"] == "action_failed"], [r for r in lines if r["type"] == "action_failed"]
    uploads = sorted((r["vehicle"], r["version"], r["ok"]) for r in lines if r["type"] == "upload")
    assert uploads == [("c", 1, True), ("c", 2, True), ("q", 1, True)], uploads
    finished = next(r for r in lines if r["type"] == "finished")
    assert finished["status"] == "complete" and {"photo", "meet"} <= set(finished["done"]), finished
    assert {r["vehicle"] for r in lines if r["type"] == "started"} == {"q", "c"}
    # on the wire: one mission write to the PX4 quad (version 1), none after the fault
    sent = [m for m in frames(tmp_path / "tlog-run", "udpin://127.0.0.1:14550") if m.get_srcSystem() == 255]
    assert len([m for m in sent if m.get_type() == "MISSION_COUNT" and m.target_system == 1]) == 1
    # the PX4 quad landed at the end of its mission, and the run ended with it disarmed
    log = frames(tmp_path / "tlog-run", "udpin://127.0.0.1:14550")
    texts = [m.text for m in log if m.get_type() == "STATUSTEXT" and m.get_srcSystem() == 1]
    # PX4 says "Landing detected", then "Mission finished, landed" unless the GCS's disarm at the mission's
    # end comes first (seen on a clean-clone CI run): either way it is on the ground, as its altitude says
    assert any(t.startswith(("Landing detected", "Mission finished, landed")) for t in texts), texts
    # its altitude estimate on the ground wanders by more than a metre (-0.97 m before take-off, 1.2 m after
    # landing, seen on a clean-clone CI run): it is checked only against the 6 m the mission flies at
    alt = [m.relative_alt for m in log if m.get_type() == "GLOBAL_POSITION_INT" and m.get_srcSystem() == 1]
    assert alt and alt[-1] < 3000, alt[-5:]
    assert "q" in [r["vehicle"] for r in lines if r["type"] == "disarmed"]
