"""`gcs upload FILE` as a user runs it, against ArduCopter and ArduRover 4.7 SITL: a subprocess started
inside the test's private network namespace, on a mission file whose links are the SITL TCP ports."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from gcs.sitl import SitlFleet
from tests.sitl.ardupilot_missions import fleet_plan, sitl_vehicles, write_mission
from tests.sitl.conftest import SPEEDUP, in_netns

pytestmark = pytest.mark.timeout(150)


def gcs_upload(netns, path: Path, running: list[str]) -> subprocess.CompletedProcess:
    """Run `gcs upload` beside SITL instances of the vehicles named in `running`."""

    def body():
        with SitlFleet([v for v in sitl_vehicles() if v.name in running], speedup=SPEEDUP):
            return subprocess.run([sys.executable, "-m", "gcs.cli", "upload", str(path), "--workers", "1",
                                   "--quiet", "--wait", "30"], capture_output=True, text=True, timeout=120)

    return in_netns(netns, body, timeout=140)


def rows(stdout: str) -> dict[str, list[str]]:
    """The result table by vehicle: sysid, items, time, verified."""
    out = {}
    for line in stdout.splitlines():
        cells = line.split()
        if cells and cells[0] in ("a", "c"):
            out[cells[0]] = [cells[1], cells[2], " ".join(cells[3:-1]), cells[-1]]
    return out


def test_gcs_upload_verifies_a_copter_and_a_rover(netns, tmp_path):
    r = gcs_upload(netns, write_mission(tmp_path), ["a", "c"])
    assert r.returncode == 0, r.stdout + r.stderr
    table = rows(r.stdout)
    items = fleet_plan().items
    assert table["a"][:2] == ["11", str(len(items["a"]))] and table["a"][3] == "yes"
    assert table["c"][:2] == ["12", str(len(items["c"]))] and table["c"][3] == "yes"
    assert "Traceback" not in r.stderr


def test_gcs_upload_with_one_vehicle_down_names_it_and_still_verifies_the_other(netns, tmp_path):
    r = gcs_upload(netns, write_mission(tmp_path), ["a"])  # the rover's SITL is not running
    assert r.returncode == 1, r.stdout + r.stderr
    table = rows(r.stdout)
    assert table["a"][3] == "yes" and table["c"][3] == "NO" and table["c"][2] == "-"
    rover = next(v for v in sitl_vehicles() if v.name == "c")
    assert f"c: link error: cannot connect to {rover.url}" in r.stdout.splitlines()[-1]
    assert [ln for ln in r.stdout.splitlines() if ln.startswith(("a:", "c:"))] == [r.stdout.splitlines()[-1]]
    assert "Traceback" not in r.stderr


def test_gcs_upload_of_a_mission_arducopter_refuses_says_which_item_why_and_what_it_kept(netns, tmp_path):
    # a service whose DO_JUMP goes past the end of the copter's mission: ArduPilot refuses it
    path = write_mission(tmp_path, servo="{command: DO_JUMP, params: [99, 1]}")
    r = gcs_upload(netns, path, ["a", "c"])
    assert r.returncode == 1, r.stdout + r.stderr
    table = rows(r.stdout)
    assert table["a"][3] == "NO" and table["c"][3] == "yes"
    dry = subprocess.run([sys.executable, "-m", "gcs.cli", "upload", str(path), "--dry-run", "--workers", "1",
                          "--quiet"], capture_output=True, text=True, timeout=60).stdout
    jump = next(ln.split() for ln in dry.splitlines() if "DO_JUMP" in ln)  # seq, command, ..., serves
    seq, serves = jump[0], jump[-1]
    assert r.stdout.splitlines()[-1] == (
        f"a: mission rejected: vehicle 11 rejected the mission at item {seq} (DO_JUMP, serves {serves}): "
        f"MAV_MISSION_ERROR; the vehicle now holds {seq} items: items 1-{int(seq) - 1} of this mission "
        "(do not fly it)")
    assert "Traceback" not in r.stderr
