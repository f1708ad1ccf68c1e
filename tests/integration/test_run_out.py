"""`gcs run --out URL` with stub vehicles over real UDP and pymavlink as a second GCS on 127.0.0.1: the second
GCS hears every vehicle and flies commands through this one; a mission it writes is reported, and a resume
after it refuses to carry on blindly."""

from __future__ import annotations

import signal
import subprocess
import time

import pytest
from pymavlink import mavutil
from pymavlink.dialects.v20 import ardupilotmega as C

from sitl_stub.fleet import StubFleet
from tests.harness import GCS, GcsRun, free_port, gcs
from tests.integration.conftest import mission_on_free_port

pytestmark = pytest.mark.slow
OTHER = 250  # the second GCS's sysid (not this GCS's 255, whose answers the link takes for itself)


def hear(conn, what, pred=lambda m: True, timeout: float = 30.0):
    """The first message of type `what` that `pred` accepts, or an AssertionError."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        m = conn.recv_match(type=what, blocking=True, timeout=0.5)
        if m is not None and pred(m):
            return m
    raise AssertionError(f"no {what} within {timeout} s")


def upload(conn, sysid: int, points) -> int:
    """A mission written the way a GCS does (MISSION_COUNT, an item per request); the MISSION_ACK's type."""
    conn.mav.mission_count_send(sysid, 1, len(points), C.MAV_MISSION_TYPE_MISSION)
    deadline = time.monotonic() + 30
    while time.monotonic() < deadline:
        m = conn.recv_match(type=["MISSION_REQUEST_INT", "MISSION_REQUEST", "MISSION_ACK"], blocking=True, timeout=1)
        if m is None or m.get_srcSystem() != sysid or m.target_system != OTHER:
            continue
        if m.get_type() == "MISSION_ACK":
            return m.type
        lat, lon, alt = points[m.seq]
        conn.mav.mission_item_int_send(
            sysid, 1, m.seq, C.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, C.MAV_CMD_NAV_WAYPOINT, 0, 1,
            0, 0, 0, 0, int(lat * 1e7), int(lon * 1e7), alt, C.MAV_MISSION_TYPE_MISSION,
        )  # fmt: skip
    raise AssertionError("the upload through --out did not end")


def test_a_second_gcs_through_out_hears_the_fleet_commands_it_and_its_mission_change_blocks_a_blind_resume(
    tmp_path,
):
    path, _ = mission_on_free_port(tmp_path)
    port = free_port()
    other = mavutil.mavlink_connection(f"udpin:127.0.0.1:{port}", source_system=OTHER, dialect="ardupilotmega")
    try:
        with StubFleet.from_mission_file(path, speedup=20, gcs_sysids=(255, OTHER)).run_in_thread() as fleet:
            run = GcsRun(path, tmp_path, "--out", f"udpout:127.0.0.1:{port}")
            try:
                heard = {
                    hear(other, "HEARTBEAT", lambda m, s=s: m.get_srcSystem() == s).get_srcSystem()
                    for s in (1, 2, 3, 4)
                }
                run.wait_for(lambda r: r.get("type") == "started" and r.get("vehicle") == "a")
                other.port.sendto(
                    b"\xfd\x09garbage" * 40, next(iter(other.clients))
                )  # noise first: dropped, nothing else
                # a command of the second GCS reaches the vehicle it targets and its answer comes back
                other.mav.param_request_read_send(3, 1, b"MAV_SYSID", -1)
                answer = hear(other, "PARAM_VALUE", lambda m: m.get_srcSystem() == 3)
                lat, lon = 43.565, 1.474  # the mission's origin
                points = [(lat, lon, 0), (lat + 2e-4, lon, 20), (lat, lon + 2e-4, 20)]
                ack = upload(other, 1, points)
                changed = run.wait_for(lambda r: r.get("type") == "mission_changed" and r.get("written"))
                begun = run.wait_for(lambda r: r.get("type") == "mission_changed" and not r.get("written"))
                stored = len(fleet.state(1).mission)
            finally:
                run.kill()  # as a GCS that crashes: the journal is what it wrote
            refused = gcs("run", str(path), "--resume", "--journal", str(run.journal), "--workers", "1", "--quiet")
            again = GcsRun(path, tmp_path, "--resume", "--reupload", name="again")
            try:
                reuploaded = again.wait_for(lambda r: r.get("type") == "upload" and r.get("vehicle") == "a")
                again.wait_for(lambda r: r.get("type") == "resumed")
                skipped = {r["vehicle"] for r in again.of("upload_skipped")}
            finally:
                again.kill()
    finally:
        other.close()
    assert heard == {1, 2, 3, 4}
    assert answer.param_id == "MAV_SYSID" and answer.param_value == 3
    assert ack == C.MAV_MISSION_ACCEPTED and stored == 3  # the vehicle holds the other GCS's 3 items
    assert changed["vehicle"] == "a" and changed["by"] == OTHER and changed["out"] == f"udpout://127.0.0.1:{port}"
    assert changed["what"] == "3 items written (MISSION_ACK accepted)"
    assert begun["what"] == "MISSION_COUNT 3: an upload begun"
    assert refused.returncode == 2, refused.stderr
    assert "not resuming: another GCS changed the mission on board" in refused.stderr
    assert f"a: GCS {OTHER} through udpout://127.0.0.1:{port}: 3 items written" in refused.stderr
    assert "--reupload" in refused.stderr
    # --reupload: the vehicle the other GCS changed gets the plan's mission again, the others keep theirs
    assert reuploaded["ok"] and not reuploaded["partial"] and skipped == {"b", "c", "d"}


def test_a_bad_out_is_named_with_exit_2(tmp_path):
    path, _ = mission_on_free_port(tmp_path)
    r = gcs("run", str(path), "--out", "udp:127.0.0.1:14560")
    assert r.returncode == 2 and "--out udp:127.0.0.1:14560: " in r.stderr and "udpout:" in r.stderr
    assert "Traceback" not in r.stderr


def test_gcs_demo_out_forwards_signed_frames_intact_both_ways(tmp_path, monkeypatch):
    monkeypatch.setenv("MAVLINK20", "1")  # mavutil's MAVLink 2 parser: the one that checks signatures
    key = bytes(range(32))
    key_file = tmp_path / "fleet.key"
    key_file.write_text(key.hex() + "\n")
    port = free_port()
    other = mavutil.mavlink_connection(f"udpin:127.0.0.1:{port}", source_system=OTHER, dialect="ardupilotmega")
    other.setup_signing(key, sign_outgoing=True, link_id=7)
    out = ("--signing-key", str(key_file), "--out", f"udpout://127.0.0.1:{port}")
    demo = subprocess.Popen(
        [*GCS, "demo", "--headless", "--speed", "20", "--max-seconds", "60", *out],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
    )
    try:
        # pymavlink, holding the fleet's key, checks each forwarded frame's signature: made by the vehicle
        beat = hear(other, "HEARTBEAT", lambda m: m.get_srcSystem() == 1, timeout=60)
        # a frame the second GCS signs reaches the vehicle as it was signed, and the vehicle answers it
        deadline, answer = time.monotonic() + 30, None
        while answer is None and time.monotonic() < deadline:
            other.mav.param_request_read_send(2, 1, b"MAV_SYSID", -1)
            answer = other.recv_match(type="PARAM_VALUE", blocking=True, timeout=1)
    finally:
        demo.send_signal(signal.SIGINT)
        try:
            demo.wait(60)
        except subprocess.TimeoutExpired:
            demo.kill()
        other.close()
    assert beat._signed and other.mav.signing.goodsig_count > 0
    assert answer is not None and answer.get_srcSystem() == 2 and answer._signed and answer.param_value == 2


def test_console_and_demo_name_a_bad_out(tmp_path):
    path, _ = mission_on_free_port(tmp_path)
    for args in (("console", str(path)), ("demo", "--headless")):
        r = gcs(*args, "--out", "udpout:127.0.0.1")
        assert r.returncode == 2 and "--out udpout:127.0.0.1: expected" in r.stderr, r.stderr
