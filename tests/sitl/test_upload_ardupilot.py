"""`gcs upload FILE` as a user runs it, against ArduCopter and ArduRover 4.7 SITL: a subprocess started
inside the test's private network namespace, on a mission file whose links are the SITL TCP ports."""

from __future__ import annotations

import asyncio
import subprocess
import sys
from pathlib import Path

import pytest
from pymavlink.dialects.v20 import ardupilotmega as C

from gcs.sitl import SitlFleet
from tests.integration.conftest import read_params
from tests.sitl.ardupilot_missions import fleet_plan, sitl_vehicles, write_mission
from tests.sitl.conftest import SPEEDUP, in_netns

pytestmark = pytest.mark.timeout(150)


def gcs_upload(netns, path: Path, running: list[str], then=None) -> subprocess.CompletedProcess:
    """Run `gcs upload` beside SITL instances of the vehicles named in `running`; `then()`, if given, runs
    after it in the same boot, and the result is (the upload's, then's)."""

    def body():
        with SitlFleet([v for v in sitl_vehicles() if v.name in running], speedup=SPEEDUP):
            r = subprocess.run(
                [sys.executable, "-m", "gcs.cli", "upload", str(path), "--workers", "1", "--quiet", "--wait", "30"],
                capture_output=True,
                text=True,
                timeout=120,
            )
            return r if then is None else (r, then())

    return in_netns(netns, body, timeout=140)


def rows(stdout: str) -> dict[str, list[str]]:
    """The result table by vehicle: sysid, items, time, verified (and fence, rally where it has them)."""
    out = {}
    lines = stdout.splitlines()
    extra = bool(lines) and "fence" in lines[0].split()
    for line in lines:
        cells = line.split()
        if cells and cells[0] in ("a", "c"):
            fence = cells[3:5] if extra else []
            rest = cells[5:] if extra else cells[3:]
            out[cells[0]] = [cells[1], cells[2], " ".join(rest[:-1]), rest[-1], *fence]
    return out


# a survey area round the map (stay inside), a keep-out circle off every leg, two rally points: one at 20.7 m,
# which ArduPilot keeps as 20 (whole metres), and the verify's model must know it
FENCED = """geofence:
  - {inclusion: true, polygon: [[43.5645508, 1.4733801], [43.5645508, 1.4764795], [43.5664373, 1.4764795],
                                [43.5664373, 1.4733801]]}
  - {inclusion: false, circle: {center: [43.5661678, 1.4736281], radius: 12.5}}
rally:
  - {at: ford, alt: 15}
  - [43.5655, 1.4745, 20.7]
"""


def _read_back(path: Path) -> dict[str, dict[int, tuple]]:
    """Each vehicle's fence and rally list, downloaded from its SITL after `gcs upload` closed its link."""
    from missions.loader import load_mission
    from vehicles.link import open_link

    async def one(v):
        async with open_link(v.link) as link:
            await link.vehicles.wait(v.sysid, timeout=30)
            got = {t: await link.mission.download(v.sysid, mission_type=t) for t in (1, 2)}
            got["params"] = await read_params(link, v.sysid, ("FENCE_TOTAL", "RALLY_TOTAL"))
            return got

    async def every():
        return {name: await one(v) for name, v in load_mission(path).vehicles.items()}

    return asyncio.run(asyncio.wait_for(every(), 60))


def test_gcs_upload_verifies_a_copter_and_a_rover_with_their_fence_and_rally_points(netns, tmp_path):
    path = write_mission(tmp_path)
    path.write_text(path.read_text() + FENCED)
    r, got = gcs_upload(netns, path, ["a", "c"], then=lambda: _read_back(path))
    assert r.returncode == 0, r.stdout + r.stderr
    table = rows(r.stdout)
    items = fleet_plan().items  # the fence is off every leg: the plan is the unfenced one
    assert table["a"][:2] == ["11", str(len(items["a"]))] and table["a"][3] == "yes"
    assert table["c"][:2] == ["12", str(len(items["c"]))] and table["c"][3] == "yes"
    assert table["a"][4:] == table["c"][4:] == ["5", "2"]
    for name in ("a", "c"):
        fence, rally = got[name][1], got[name][2]
        assert [it.command for it in fence] == [C.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION] * 4 + [
            C.MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION
        ]
        assert [it.param1 for it in fence] == [4.0] * 4 + [12.5]
        assert (round(fence[4].x, 7), round(fence[4].y, 7)) == (43.5661678, 1.4736281)
        assert [it.command for it in rally] == [C.MAV_CMD_NAV_RALLY_POINT] * 2
        assert [it.z for it in rally] == [15.0, 20.0]  # whole metres, as the firmware model says
        # what the firmware says it holds (AC_PolyFence_loader's count for the old protocol: items + 2)
        assert got[name]["params"] == {
            "FENCE_TOTAL": (7.0, C.MAV_PARAM_TYPE_INT8),
            "RALLY_TOTAL": (2.0, C.MAV_PARAM_TYPE_INT8),
        }
    assert "Traceback" not in r.stderr


def errors(stdout: str) -> list[str]:
    """`gcs upload`'s lines but the pre-flight warnings (what each vehicle does if this GCS is lost)."""
    return [ln for ln in stdout.splitlines() if not ln.startswith("warning: ")]


def test_gcs_upload_with_one_vehicle_down_names_it_and_still_verifies_the_other(netns, tmp_path):
    r = gcs_upload(netns, write_mission(tmp_path), ["a"])  # the rover's SITL is not running
    assert r.returncode == 1, r.stdout + r.stderr
    table = rows(r.stdout)
    assert table["a"][3] == "yes" and table["c"][3] == "NO" and table["c"][2] == "-"
    rover = next(v for v in sitl_vehicles() if v.name == "c")
    said = errors(r.stdout)
    assert f"c: link error: cannot connect to {rover.url}" in said[-1]
    assert [ln for ln in said if ln.startswith(("a:", "c:"))] == [said[-1]]
    assert "Traceback" not in r.stderr


def test_gcs_upload_of_a_mission_arducopter_refuses_says_which_item_why_and_what_it_kept(netns, tmp_path):
    # a service whose DO_JUMP goes past the end of the copter's mission: ArduPilot refuses it
    path = write_mission(tmp_path, servo="{command: DO_JUMP, params: [99, 1]}")
    r = gcs_upload(netns, path, ["a", "c"])
    assert r.returncode == 1, r.stdout + r.stderr
    table = rows(r.stdout)
    assert table["a"][3] == "NO" and table["c"][3] == "yes"
    dry = subprocess.run(
        [sys.executable, "-m", "gcs.cli", "upload", str(path), "--dry-run", "--workers", "1", "--quiet"],
        capture_output=True,
        text=True,
        timeout=60,
    ).stdout
    jump = next(ln.split() for ln in dry.splitlines() if "DO_JUMP" in ln)  # seq, command, ..., serves
    seq, serves = jump[0], jump[-1]
    assert errors(r.stdout)[-1] == (
        f"a: mission rejected: vehicle 11 rejected the mission at item {seq} (DO_JUMP, serves {serves}): "
        f"MAV_MISSION_ERROR; the vehicle now holds {seq} items: items 1-{int(seq) - 1} of this mission "
        "(do not fly it)"
    )
    assert "Traceback" not in r.stderr
