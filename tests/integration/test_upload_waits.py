"""`gcs upload --wait S` against vehicles not up yet and against the wrong sysid (issue 23, item 7): a tcp vehicle
that starts listening late (SITL still booting) is connected to within the wait, not given up on after 5 s; a
vehicle that is not the one the file names is named."""

from __future__ import annotations

import json
import socket
import subprocess
import sys
import time

import pytest

from sitl_stub.fleet import StubFleet
from tests.harness import GcsRun, free_port, gcs
from vehicles.link.transport import TcpTransport

pytestmark = pytest.mark.slow

MISSION = """
mission: one-copter
origin: {lat: 43.565, lon: 1.474, alt: 0}
map: {points: {base: [0, 0], ridge: [40, 30]}}
vehicles:
  a: {kind: copter, sysid: SYSID, link: "LINK", start: base, speed: 8, services: {fly: 1, cam: 1}}
tasks:
  photo: {at: ridge, recipes: [{name: shot, needs: {cam: 1}, duration: [5, 5]}]}
"""


def mission(tmp_path, name: str, sysid: int, link: str):
    path = tmp_path / f"{name}.yaml"
    path.write_text(MISSION.replace("SYSID", str(sysid)).replace("LINK", link))
    return path


def test_upload_keeps_connecting_to_a_tcp_vehicle_until_its_wait_runs_out(tmp_path):
    port = free_port(socket.SOCK_STREAM)
    path = mission(tmp_path, "late", 1, f"tcp://127.0.0.1:{port}")
    saved = tmp_path / "plan.json"  # planned first: the upload starts connecting at once
    plan = gcs("plan", str(path), "--out", str(saved), "--workers", "1")
    assert plan.returncode == 0, plan.stderr
    cmd = [sys.executable, "-m", "gcs.cli", "upload", str(path), "--plan", str(saved), "--wait", "60", "--json"]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        # the vehicle appears twice the old give-up time after the GCS started: it must still be trying then
        deadline = time.monotonic() + 2 * TcpTransport.CONNECT_WAIT
        while time.monotonic() < deadline and proc.poll() is None:
            time.sleep(0.1)
        assert proc.poll() is None, f"gcs upload gave up before the vehicle came up: {proc.communicate()}"
        with StubFleet.from_mission_file(path, link=f"tcp://127.0.0.1:{port}", speedup=10).run_in_thread():
            out, err = proc.communicate(timeout=90)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    assert proc.returncode == 0, err
    (row,) = json.loads(out)
    assert row["ok"] and row["verified"] and row["link"] == f"tcp://127.0.0.1:{port}"


def test_upload_gives_up_when_its_wait_runs_out_saying_how_long(tmp_path):
    port = free_port(socket.SOCK_STREAM)  # nothing will ever listen there
    path = mission(tmp_path, "never", 1, f"tcp://127.0.0.1:{port}")
    started = time.monotonic()
    r = gcs("upload", str(path), "--wait", "7", "--workers", "1", "--quiet")
    assert r.returncode == 1, r.stdout + r.stderr
    assert f"cannot connect to tcp://127.0.0.1:{port} within 7 s" in r.stdout
    assert time.monotonic() - started >= 7


def test_a_wrong_sysid_names_the_vehicle_that_heartbeats_on_the_link(tmp_path):
    port = free_port()
    link = f"udpin://127.0.0.1:{port}"
    vehicle = mission(tmp_path, "vehicle", 31, link)
    wrong = mission(tmp_path, "wrong", 33, link)
    with StubFleet.from_mission_file(vehicle, speedup=10).run_in_thread():
        r = gcs("upload", str(wrong), "--wait", "4", "--workers", "1", "--quiet")
    assert r.returncode == 1, r.stdout + r.stderr
    assert (
        f"a: vehicle not found: no heartbeat from vehicle 33 on {link} within 4 s; vehicle 31 heartbeats on this "
        "link: is sysid 33 right?"
    ) in r.stdout, r.stdout


class _Run(GcsRun):
    time_scale = 10.0
    max_seconds = 120.0
    finish_s = 150.0


def test_run_keeps_connecting_to_a_tcp_vehicle_until_its_wait_runs_out(tmp_path):
    port = free_port(socket.SOCK_STREAM)
    path = mission(tmp_path, "late", 1, f"tcp://127.0.0.1:{port}")
    run = _Run(path, tmp_path, "--wait", "60")
    try:
        deadline = time.monotonic() + 2 * TcpTransport.CONNECT_WAIT
        while time.monotonic() < deadline and run.proc.poll() is None:
            time.sleep(0.1)
        assert run.proc.poll() is None, f"gcs run gave up before the vehicle came up: {run.stderr()}"
        with StubFleet.from_mission_file(path, link=f"tcp://127.0.0.1:{port}", speedup=10).run_in_thread():
            assert run.finish() == 0, run.stderr()
    finally:
        run.kill()
    assert [r["status"] for r in run.of("finished")] == ["complete"]


def test_run_that_cannot_connect_says_so_and_records_its_end(tmp_path):
    port = free_port(socket.SOCK_STREAM)  # nothing will ever listen there
    path = mission(tmp_path, "never", 1, f"tcp://127.0.0.1:{port}")
    run = _Run(path, tmp_path, "--wait", "3")
    try:
        assert run.finish() == 1, run.stderr()
    finally:
        run.kill()
    assert f"cannot connect to tcp://127.0.0.1:{port} within 3 s" in run.stderr()
    assert len(run.of("finished")) == 1, run.lines()
