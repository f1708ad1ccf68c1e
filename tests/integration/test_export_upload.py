"""Every export flies: `gcs export --format wpl|qgc-plan` of a fenced mission, each file uploaded to stub vehicles
in ArduPilot and PX4 modes over real UDP the way MAVProxy (`wp/fence/rally load`) and QGroundControl do it
(tests/mavproxy_way.py: pymavlink's mavwp loaders, the mission protocol with its mission_type), accepted and
read back as the firmware keeps what was sent."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from missions import load_mission
from sitl_stub.fleet import StubFleet
from tests.harness import gcs
from tests.integration.conftest import mission_on_free_port
from vehicles.firmware import BY_NAME, firmware_of
from vehicles.items import MissionItem, wire_differences

pytestmark = pytest.mark.slow

PX4_VEHICLES = ("b", "d")
QUIET = ("--workers", "1", "--quiet")  # fence.yaml's second copter and second rover fly PX4 here


def fenced_mission(tmp_path: Path) -> tuple[Path, int]:
    path, port = mission_on_free_port(tmp_path, "fence.yaml")
    text = path.read_text()
    for name in PX4_VEHICLES:
        text = text.replace(f"  {name}:\n    kind:", f"  {name}:\n    firmware: px4\n    kind:", 1)
    path.write_text(text)
    mission = load_mission(path)
    assert [n for n, v in mission.vehicles.items() if v.firmware == "px4"] == list(PX4_VEHICLES)
    return path, port


def export(path: Path, fmt: str, out: Path) -> None:
    r = gcs("export", str(path), "--format", fmt, "--out", str(out), *QUIET, timeout=120)
    assert r.returncode == 0, r.stderr


def peer(link: str, sysid: int, *args: str) -> dict:
    """tests/mavproxy_way.py in its own process: what it sent, the ACK and what it read back, per mission type."""
    r = subprocess.run(
        [sys.executable, "-m", "tests.mavproxy_way", link, str(sysid), *args],
        capture_output=True,
        text=True,
        timeout=200,
        env={**os.environ, "MAVLINK20": "1"},
    )
    assert r.returncode == 0, r.stderr
    return json.loads(r.stdout)


def item(row: dict, mission_type: int) -> MissionItem:
    """A row of the peer's JSON (MISSION_ITEM_INT fields) as an item."""
    scale = 1e7 if row["frame"] in (0, 3, 5, 6, 10, 11) else 1.0
    return MissionItem(**{**row, "x": row["x"] / scale, "y": row["y"] / scale, "mission_type": mission_type})


def assert_kept(result: dict, autopilot: int, types: tuple[str, ...]) -> None:
    """Every list was accepted and reads back as the firmware keeps what was sent (ArduPilot's item 0 is its
    own home, whatever was sent there)."""
    fw = firmware_of(autopilot)
    assert sorted(result) == sorted(types)
    for mt, r in result.items():
        assert r["ack"] == 0, f"mission type {mt} refused: MAV_MISSION_RESULT {r['ack']}"
        sent = [item(row, int(mt)) for row in r["sent"]]
        got = [item(row, int(mt)) for row in r["got"]]
        assert len(got) == len(sent) > 0
        for s, g in zip(sent, got, strict=True):
            if not (mt == "0" and s.seq == 0 and fw.home_at_item0):
                assert wire_differences(fw.stored(s), g) == [], (mt, s, g)


@pytest.mark.parametrize("fmt", ["wpl", "qgc-plan"])
def test_every_export_is_taken_by_stub_vehicles_of_both_firmwares(tmp_path, fmt):
    path, port = fenced_mission(tmp_path)
    out = tmp_path / "out"
    export(path, fmt, out)
    mission = load_mission(path)
    for name, v in mission.vehicles.items():
        if fmt == "wpl":
            text = (out / f"fenced-survey.{name}.waypoints").read_text()
            assert "nan" not in text.lower()
        else:
            doc = json.loads((out / f"fenced-survey.{name}.plan").read_text())["mission"]
            assert doc["firmwareType"] == BY_NAME[v.firmware or "ardupilot"]
            assert doc["vehicleType"] == (2 if v.kind == "copter" else 10)
    link = f"udpin:127.0.0.1:{port}"
    with StubFleet.from_mission_file(path, speedup=10).run_in_thread():
        for name, v in mission.vehicles.items():
            stem = out / f"fenced-survey.{name}"
            if fmt == "wpl":
                files = ["--wp", f"{stem}.waypoints", "--fence", f"{stem}.fence.waypoints"]
                files += ["--rally", f"{stem}.rally.waypoints"]
            else:
                files = ["--plan", f"{stem}.plan"]
            result = peer(link, v.sysid, *files)
            assert_kept(result, BY_NAME[v.firmware or "ardupilot"], ("0", "1", "2"))
