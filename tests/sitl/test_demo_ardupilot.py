"""`gcs demo --ardupilot --headless` as a user runs it: four SITL vehicles, the paper mission, two of the
paper's faults made the ArduPilot way, each diagnosed and repaired, the mission complete."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from gcs.sitl import sitl_unavailable

pytestmark = pytest.mark.timeout(420)


def test_the_ardupilot_demo_repairs_a_failed_camera_and_a_blocked_road(tmp_path):
    why = sitl_unavailable()
    if why:
        pytest.skip(f"ArduPilot SITL unavailable: {why}")
    # the command puts itself in a private network namespace (SITL listens on every interface)
    r = subprocess.run(
        [
            sys.executable,
            "-m",
            "gcs.cli",
            "demo",
            "--ardupilot",
            "--headless",
            "--speed",
            "5",
            "--fault",
            "ir-camera",
            "--fault",
            "blocked-road",
            "--max-seconds",
            "300",
            "--tlog",
            str(tmp_path / "tlog"),
        ],
        capture_output=True,
        text=True,
        timeout=400,
        cwd=tmp_path,
    )
    lines = [json.loads(ln) for ln in r.stdout.splitlines() if ln.startswith("{")]
    assert r.returncode == 0, r.stderr[-3000:]
    assert "ArduPilot SITL at speedup 5" in r.stderr and "arducopter sysid 1" in r.stderr
    events = {(e["kind"], e["vehicle"]) for e in lines if e["type"] == "event" and e.get("id")}
    camera = next(e for e in lines if e["type"] == "event" and e["kind"] == "service_lost")
    road = next(e for e in lines if e["type"] == "event" and e["kind"] == "road_blocked")
    assert camera["service"] == "cam_ir" and camera["class"] == "identified"
    assert road["road"] == ["ford", "ridge"] and "left AUTO for HOLD by itself" in road["detail"]
    assert len(events) == 2, events
    repairs = [e for e in lines if e["type"] in ("repair", "contingency")]
    assert len(repairs) == 2
    plans = [e for e in lines if e["type"] == "plan"]
    assert len(plans) == 3 and all(p["uploaded"] for p in plans[1:])
    assert all(u["ok"] for u in lines if u["type"] == "upload")
    finished = next(e for e in lines if e["type"] == "finished")
    assert finished["status"] == "complete"
    assert {"stereo", "rendezvous", "reach_ridge"} <= set(finished["done"])
    assert sorted(p.name for p in (tmp_path / "tlog").iterdir()) == [
        f"tcp_127.0.0.1_{5760 + 10 * i}.tlog" for i in range(4)
    ]
