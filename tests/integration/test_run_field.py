"""`gcs run` against stub vehicles over real UDP (issue 23): photo tasks counted done from the vehicles' own
camera messages, and a vehicle gone silent with its camera components diagnosed as itself, then left alone."""

from __future__ import annotations

import time
from dataclasses import replace

import pytest
from pymavlink import mavutil

from sitl_stub import faults as F
from sitl_stub.fleet import StubFleet
from sitl_stub.missionfile import load_vehicles
from tests.harness import free_port
from tests.integration.conftest import mission_on_free_port
from tests.integration.test_run_cases import SCALE, SYSID, Gcs, firing_started, stub
from vehicles.geo import to_latlon

ARM = mavutil.mavlink.MAV_CMD_COMPONENT_ARM_DISARM
pytestmark = [pytest.mark.slow, pytest.mark.timeout(120)]


def test_photo_tasks_are_done_by_the_vehicles_own_camera_messages(tmp_path):
    path, _ = mission_on_free_port(tmp_path, "paper-faults.yaml")
    with stub(path) as fleet:
        gcs = Gcs(path, tmp_path)
        assert gcs.finish() == 0, gcs.stderr()
        images = {n: fleet.state(s).images for n, s in SYSID.items()}
    finished = gcs.of("finished")[-1]
    assert finished["status"] == "complete", gcs.lines()[-5:]
    photos = [r for r in gcs.of("photo") if r["task"] is not None]
    # the stub's cameras report CAMERA_IMAGE_CAPTURED, one per picture; each is the evidence of a task done
    assert photos and {r["message"] for r in photos} == {"CAMERA_IMAGE_CAPTURED"}
    assert {r["task"] for r in photos} <= set(finished["done"])
    assert {"scout", "stereo"} <= {r["task"] for r in photos}
    assert not [w for w in gcs.of("warning") if "picture" in w["detail"]], "the cameras were heard before the start"
    for n in SYSID:
        assert len([r for r in gcs.of("photo") if r["vehicle"] == n]) == images[n], n


def test_a_vehicle_silent_with_its_cameras_is_one_vehicle_lost_and_nothing_is_sent_to_it(tmp_path):
    path, _ = mission_on_free_port(tmp_path, "paper-faults.yaml")
    with stub(path) as fleet:
        gcs = Gcs(path, tmp_path, "--heartbeat-timeout", "1.5")
        gcs.wait_for(firing_started("align"))
        fleet.inject(SYSID["b"], F.LinkLoss(duration=10_000))  # b and its camera components go silent together
        gcs.wait_for(lambda r: r["type"] == "event" and r.get("vehicle") == "b")
        seen = time.time()
        assert gcs.finish() == 0, gcs.stderr()
    events = [(r["kind"], r.get("service")) for r in gcs.of("event") if r.get("vehicle") == "b"]
    assert events == [("vehicle_lost", None)], events
    assert gcs.of("finished")[-1]["status"] == "complete"
    sent = []
    for f in gcs.tlog.glob("*.tlog"):
        log = mavutil.mavlink_connection(str(f), dialect="ardupilotmega")
        while (m := log.recv_match()) is not None:
            if m.get_srcSystem() == 255 and getattr(m, "target_system", 0) == SYSID["b"] and m._timestamp > seen:
                sent.append((m.get_type(), getattr(m, "command", None)))
    # the link itself asks a silent vehicle for its telemetry streams again (vehicles.link's keepalive):
    # housekeeping of the link, no action of the mission's (no mission write, set-current, mode, arm)
    streams = mavutil.mavlink.MAV_CMD_SET_MESSAGE_INTERVAL
    assert not [s for s in sent if s != ("COMMAND_LONG", streams)], sent


TWO = """
mission: two-copters
origin: {lat: 43.5650, lon: 1.4740, alt: 0}
map:
  points: {base: [0, 0], hill: [60, 40], ridge: [40, 80]}
  roads: [[base, hill], [base, ridge], [hill, ridge]]
vehicles:
  a: {kind: copter, sysid: 1, link: "udpin://127.0.0.1:PORT_A", start: base, speed: 8, services: {fly: 1}}
  b: {kind: copter, sysid: 2, link: "udpin://127.0.0.1:PORT_B", start: base, speed: 8, services: {fly: 1}}
goals:
  g: {all: [look, meet]}
tasks:
  look:
    at: hill
    recipes: [{name: look, needs: {fly: 1}, duration: [5, 5], reward: 5, cost: 1}]
  meet:
    at: ridge
    after: [look]
    recipes: [{name: meet, needs: {fly: 2}, duration: [5, 5], reward: 5, cost: 1}]
"""


def test_no_vehicle_is_armed_before_every_vehicle_has_a_position_estimate(tmp_path):
    path = tmp_path / "two.yaml"
    path.write_text(TWO.replace("PORT_A", str(free_port())).replace("PORT_B", str(free_port())))
    specs = {s.sysid: s for s in load_vehicles(path)}
    # b has no position estimate for 100 simulated seconds (5 wall seconds at 20x), a has one at once
    with (
        StubFleet([specs[1]], speedup=SCALE, ready_after=0.5),
        StubFleet([specs[2]], speedup=SCALE, ready_after=100.0),
    ):
        gcs = Gcs(path, tmp_path)
        assert gcs.finish() == 0, gcs.stderr()
    assert gcs.of("finished")[-1]["status"] == "complete", gcs.lines()[-5:]
    arms, fixes = {}, {}
    for f in gcs.tlog.glob("*.tlog"):
        log = mavutil.mavlink_connection(str(f), dialect="ardupilotmega")
        while (m := log.recv_match(type=["COMMAND_LONG", "GPS_RAW_INT"])) is not None:
            if m.get_type() == "GPS_RAW_INT" and m.fix_type >= 3:
                fixes.setdefault(m.get_srcSystem(), m._timestamp)
            elif m.get_type() == "COMMAND_LONG" and m.command == ARM and m.param1 == 1:
                arms.setdefault(m.target_system, m._timestamp)
    assert set(arms) == {1, 2} and set(fixes) == {1, 2}, (arms, fixes)
    # today's GCS armed a (a quad that takes off and hovers at its first hold) seconds before b could fly
    assert min(arms.values()) >= max(fixes.values()), (arms, fixes)


def test_a_vehicle_set_down_40_m_from_its_start_point_is_warned_how_far_and_which_way(tmp_path):
    # issue 23, finding 7: a vehicle 40 m from its start point got no warning
    path = tmp_path / "two.yaml"
    path.write_text(TWO.replace("PORT_A", str(free_port())).replace("PORT_B", str(free_port())))
    specs = {s.sysid: s for s in load_vehicles(path)}
    lat, lon = to_latlon(43.5650, 1.4740, 0.0, 40.0)  # b stands 40 m north of base
    with StubFleet([specs[1], replace(specs[2], lat=lat, lon=lon)], speedup=SCALE, ready_after=0.5):
        gcs = Gcs(path, tmp_path)
        assert gcs.finish() == 0, gcs.stderr()
    warned = [w for w in gcs.of("warning") if "start point" in w["detail"]]
    assert [w.get("vehicle") for w in warned] == ["b"], warned
    assert warned[0]["detail"].startswith("b is 40 m north of its start point base (more than 10 m for a copter)")
    started = next(r for r in gcs.lines() if r["type"] == "started")
    assert warned[0]["time"] <= started["time"], "said before the start"
