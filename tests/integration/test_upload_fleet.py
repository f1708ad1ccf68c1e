"""`gcs upload` against stub vehicles over real UDP on 127.0.0.1: what arrives on each vehicle is the plan."""

from __future__ import annotations

import asyncio

import pytest

from gcs.fleetplan import prepare
from gcs.upload import upload_fleet
from missions import load_mission
from missions.planner import PlannerConfig, plan
from sitl_stub import faults as F
from sitl_stub.fleet import StubFleet
from tests.harness import gcs
from tests.integration.conftest import mission_on_free_port
from vehicles.firmware import ARDUPILOT
from vehicles.link import ProtocolTimeouts

pytestmark = pytest.mark.slow
FAST = ProtocolTimeouts(ack_timeout=0.4, item_timeout=0.15, retries=3)


def _same_on_vehicle(items, stored) -> bool:
    """The stub (ArduPilot-like) holds each planned item as the GCS's model of ArduPilot says it keeps it."""
    assert len(items) == len(stored)
    for want, have in zip(items[1:], stored[1:], strict=True):  # seq 0 is home, replaced by the vehicle
        kept = ARDUPILOT.stored(ARDUPILOT.on_wire(want))
        x, y = kept.wire_xy()
        if (kept.command, kept.frame, x, y, kept.param1) != (have.command, have.frame, have.x, have.y, have.param1):
            return False
    return True


def test_gcs_upload_cli_uploads_and_verifies_every_vehicle(paper_on_port):
    path, _ = paper_on_port
    with StubFleet.from_mission_file(path, speedup=10).run_in_thread() as fleet:
        r = gcs("upload", str(path), "--workers", "1", timeout=120)
        assert r.returncode == 0, r.stdout + r.stderr
        assert "Traceback" not in r.stderr
        lines = [ln.split() for ln in r.stdout.splitlines()[2:6]]
        assert [(ln[0], ln[-1]) for ln in lines] == [("a", "yes"), ("b", "yes"), ("c", "yes"), ("d", "yes")]
        mission = load_mission(path)
        fp = prepare(mission, plan(mission, PlannerConfig(workers=1, seed=0)))
        for name, v in mission.vehicles.items():
            assert _same_on_vehicle(fp.items[name], fleet.state(v.sysid).mission), name


def test_a_vehicle_that_never_appears_fails_alone(tmp_path):
    extra = "  e: {kind: rover, sysid: 9, link: udpin://127.0.0.1:PORT, start: base, speed: 4, services: {drive: 1}}"
    stub_file, port = mission_on_free_port(tmp_path)
    gcs_file = tmp_path / "with_e.yaml"
    gcs_file.write_text(
        stub_file.read_text().replace("\ngoals:", "\n" + extra.replace("PORT", str(port)) + "\ngoals:", 1)
    )
    with StubFleet.from_mission_file(stub_file, speedup=10).run_in_thread():
        r = gcs("upload", str(gcs_file), "--workers", "1", "--wait", "3", timeout=120)
    assert r.returncode == 1
    assert "e: vehicle not found: no heartbeat from vehicle 9" in r.stdout
    rows = {ln.split()[0]: ln.split()[-1] for ln in r.stdout.splitlines()[2:7]}
    assert rows == {"a": "yes", "b": "yes", "c": "yes", "d": "yes", "e": "NO"}


def test_a_vehicle_that_vanishes_mid_upload_fails_and_the_others_finish(paper_on_port):
    path, _ = paper_on_port
    mission = load_mission(path)
    fp = prepare(mission, plan(mission, PlannerConfig(workers=1, seed=0)))
    with StubFleet.from_mission_file(path, speedup=10).run_in_thread() as fleet:
        cut = []

        def progress(vehicle, phase, done, total):
            if vehicle == "d" and phase == "upload" and done >= 3 and not cut:
                cut.append(done)
                fleet.inject(4, F.LinkLoss(duration=60.0))

        results = asyncio.run(upload_fleet(mission, fp.items, timeouts=FAST, progress=progress))
    by = {r.vehicle: r for r in results}
    assert cut, "the link loss was injected during d's upload"
    assert [by[n].ok for n in "abc"] == [True, True, True]
    assert not by["d"].ok and "stopped answering" in by["d"].error


def test_upload_under_packet_loss_and_duplication_completes_and_verifies(paper_on_port):
    path, _ = paper_on_port
    mission = load_mission(path)
    fp = prepare(mission, plan(mission, PlannerConfig(workers=1, seed=0)))
    with StubFleet.from_mission_file(path, speedup=10, seed=7).run_in_thread() as fleet:
        for sysid in (1, 2, 3, 4):
            fleet.inject(sysid, F.PacketLoss(rate=0.2))
            fleet.inject(sysid, F.Duplication(rate=0.2))
        results = asyncio.run(upload_fleet(mission, fp.items, timeouts=ProtocolTimeouts(retries=10)))
    assert all(r.ok for r in results), [r.error for r in results]


def test_upload_to_ardupilot_legacy_requests(paper_on_port):
    path, _ = paper_on_port
    mission = load_mission(path)
    fp = prepare(mission, plan(mission, PlannerConfig(workers=1, seed=0)))
    with StubFleet.from_mission_file(path, speedup=10, ardupilot_legacy=True).run_in_thread():
        results = asyncio.run(upload_fleet(mission, fp.items))
    assert all(r.ok for r in results), [r.error for r in results]


def test_a_vehicle_whose_heartbeat_is_not_the_firmware_its_file_states_is_not_uploaded(paper_on_port, tmp_path):
    stub_file, _ = paper_on_port
    gcs_file = tmp_path / "stated.yaml"  # the stub is ArduPilot-like; the file says a is PX4
    gcs_file.write_text(
        stub_file.read_text().replace("  a:\n    kind: copter\n", "  a:\n    kind: copter\n    firmware: px4\n", 1)
    )
    assert load_mission(gcs_file).vehicles["a"].firmware == "px4"
    with StubFleet.from_mission_file(stub_file, speedup=10).run_in_thread() as fleet:
        r = gcs("upload", str(gcs_file), "--workers", "1", timeout=120)
        assert len(fleet.state(1).mission) <= 1  # nothing went to a (a stub's empty mission is its home)
    assert r.returncode == 1, r.stdout + r.stderr
    rows = {ln.split()[0]: ln.split()[-1] for ln in r.stdout.splitlines()[2:6]}
    assert rows == {"a": "NO", "b": "yes", "c": "yes", "d": "yes"}
    assert (
        "a: firmware: the mission file says firmware px4, its HEARTBEAT says ArduPilot (MAV_AUTOPILOT 3): fix "
        "the file's `firmware:` or the link"
    ) in r.stdout
    assert "Traceback" not in r.stderr
