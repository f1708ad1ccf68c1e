"""`gcs run` against stub vehicles over real UDP (issue 23): photo tasks counted done from the vehicles' own
camera messages, and a vehicle gone silent with its camera components diagnosed as itself, then left alone."""

from __future__ import annotations

import time

import pytest
from pymavlink import mavutil

from sitl_stub import faults as F
from tests.integration.conftest import mission_on_free_port
from tests.integration.test_run_cases import SYSID, Gcs, firing_started, stub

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
