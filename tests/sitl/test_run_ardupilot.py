"""`gcs run` on real ArduPilot SITL (Copter and Rover), as a user runs it: a team mission to its end, a
vehicle lost mid-mission and repaired, a GCS killed and resumed. Each test starts its SITL instances
and the `gcs run` subprocess inside its own private network namespace."""

from __future__ import annotations

import subprocess
import sys
import time
from pathlib import Path

import pytest
from pymavlink import mavutil

from gcs.sitl import SitlFleet, vehicles_for
from missions.loader import load_mission
from tests.harness import GcsRun
from tests.sitl.conftest import in_netns

pytestmark = pytest.mark.timeout(300)
SPEEDUP = 10.0  # these missions have no windows: the GCS's clock may run ahead of a loaded SITL
EXAMPLE = Path(__file__).resolve().parents[2] / "missions" / "examples" / "sitl.yaml"

# a copter photographs the ridge while the rover drops a marker at the ford; then they meet at the goal
TEAM = """
mission: sitl-team
origin: {lat: 43.5650, lon: 1.4740, alt: 0}
weights: {time: 1.0, reward: 10.0, cost: 0.1}
map:
  points: {base: [0, 0], ford: [60, 20], ridge: [90, 110], goal: [140, 60]}
  roads: [[base, ford], [ford, goal], [ford, ridge], [ridge, goal]]
vehicles:
  a: {kind: copter, sysid: 11, link: udpin://127.0.0.1:14550, start: base, speed: 8, services: {fly: 1, cam_ir: 1}}
  c: {kind: rover, sysid: 12, link: udpin://127.0.0.1:14550, start: base, speed: 4, services: {drive: 1, marker: 1}}
goals:
  g: {all: [photo, mark, meet]}
tasks:
  photo:
    at: ridge
    recipes: [{name: ir, needs: {cam_ir: 1}, duration: [12.5, 12.5], reward: 5, cost: 1}]
  mark:
    at: ford
    recipes: [{name: drop, needs: {marker: 1}, duration: [8, 8], reward: 5, cost: 1}]
  meet:
    at: goal
    after: [photo, mark]
    recipes: [{name: meet, needs: {fly: 1, drive: 1}, duration: [5, 5], reward: 5, cost: 1}]
"""


def write_mission(tmp_path: Path, text: str) -> tuple[Path, list]:
    """The mission with its vehicles' links on their SITL instances, and those instances."""
    raw = tmp_path / "raw.yaml"
    raw.write_text(text)
    vehicles = vehicles_for(load_mission(raw))
    for v in vehicles:
        text = text.replace(f"sysid: {v.sysid}, link: udpin://127.0.0.1:14550", f"sysid: {v.sysid}, link: {v.url}")
    path = tmp_path / "mission.yaml"
    path.write_text(text)
    assert {v.link for v in load_mission(path).vehicles.values()} == {v.url for v in vehicles}
    return path, vehicles


class Run(GcsRun):
    """`gcs run` on SITL (started from a thread inside the namespace), its JSON lines in an --events file."""

    time_scale = SPEEDUP
    max_seconds = 200
    wait_s, finish_s, step_s = 150.0, 200.0, 0.05


def frames(tlog_dir: Path, url: str) -> list:
    """Every frame of a link's .tlog, as pymavlink reads it."""
    path = tlog_dir / (url.replace("://", "_").replace(":", "_").replace("/", "_") + ".tlog")
    log = mavutil.mavlink_connection(str(path))
    out = []
    while (m := log.recv_match()) is not None:
        out.append(m)
    return out


def test_the_bundled_copter_and_rover_mission_uploads_and_flies_to_its_end_on_sitl_as_shipped(netns, tmp_path):
    # missions/examples/sitl.yaml: ArduPilot's defaults (MAV_SYSID 1 on each link, home at CMAC)
    vehicles = vehicles_for(load_mission(EXAMPLE))
    assert [(v.url, v.sysid) for v in vehicles] == [("tcp://127.0.0.1:5760", 1), ("tcp://127.0.0.1:5770", 1)]

    def body():
        with SitlFleet(vehicles, speedup=SPEEDUP):
            up = subprocess.run(
                [sys.executable, "-m", "gcs.cli", "upload", str(EXAMPLE), "--quiet"],
                capture_output=True,
                text=True,
                timeout=120,
                cwd=tmp_path,
            )
            run = Run(EXAMPLE, tmp_path)
            return up, run.finish(), run.lines(), run.stderr()

    up, rc, lines, err = in_netns(netns, body, timeout=280)
    assert up.returncode == 0 and [ln.split()[-1] for ln in up.stdout.splitlines()[2:4]] == ["yes", "yes"], up
    assert rc == 0, err[-2000:] + "\n".join(map(str, lines[-12:]))
    plan = next(r for r in lines if r["type"] == "plan")
    fired = {r["transition"]: r for r in lines if r["type"] == "firing"}
    finished = next(r for r in lines if r["type"] == "finished")
    assert finished["status"] == "complete" and finished["done"] == ["mark", "meet", "photo"]
    # every synchronisation point was reached and released, none before its planned time
    assert all(r["time"] >= r["planned"] - 0.05 for r in fired.values())
    for task, t in plan["tasks"].items():
        start = next(r for r in fired.values() if task in r["started"])
        end = next(r for r in fired.values() if task in r["finished"])
        # the task lasted its duration, as the GCS sees it: each firing is stamped when its telemetry arrives, and a
        # start heard ~60 ms of wall time late is 0.3 s of mission time at --time-scale 5 (11.7 s of a 12 s photo
        # on a clean-clone CI run); a task cut short would be seconds short
        assert end["time"] - start["time"] >= t["end"] - t["start"] - 1.0, task
    assert {r["vehicle"] for r in lines if r["type"] == "started"} == {"a", "c"}
    # the pre-flight check read each vehicle's own failsafe parameters (none of them unknown) before the start
    checks = {r["vehicle"]: r for r in lines if r["type"] == "failsafe"}
    assert set(checks) == {"a", "c"} and all("unknown" not in r["line"] for r in checks.values()), checks
    assert checks["a"]["line"].startswith("a: GCS loss → ") and "RTL at " in checks["a"]["line"]
    assert [ln for ln in up.stdout.splitlines() if "GCS loss" in ln] == [
        r["line"] if not r["warning"] else "warning: " + r["line"] for r in checks.values()
    ]
    # the copter landed and disarmed by itself; the GCS disarmed the rover, which stays armed in AUTO
    assert [r["vehicle"] for r in lines if r["type"] == "disarmed"] == ["c"]
    copter = vehicles[0]
    log = frames(tmp_path / "tlog-run", copter.url)
    beats = [m for m in log if m.get_type() == "HEARTBEAT" and m.get_srcComponent() == 1]
    assert beats[-1].base_mode & mavutil.mavlink.MAV_MODE_FLAG_SAFETY_ARMED == 0
    texts = [m.text for m in log if m.get_type() == "STATUSTEXT" and m.get_srcSystem() == copter.sysid]
    assert "Disarming motors" in texts and any(t.startswith("Mission: ") and "Land" in t for t in texts)


# two copters photograph the west and the east; b, in the east, has a second picture to take there
PAIR = """
mission: sitl-pair
origin: {lat: 43.5650, lon: 1.4740, alt: 0}
weights: {time: 1.0, reward: 10.0, cost: 0.1}
map:
  points: {base: [0, 0], west: [-80, 30], east: [80, 30], far: [120, 60]}
vehicles:
  a: {kind: copter, sysid: 21, link: udpin://127.0.0.1:14550, start: base, speed: 8, services: {fly: 1, cam_ir: 1}}
  b: {kind: copter, sysid: 22, link: udpin://127.0.0.1:14550, start: base, speed: 8, services: {fly: 1, cam_ir: 1}}
goals:
  g: {all: [west, east, far]}
tasks:
  west: {at: west, recipes: [{name: ir, needs: {cam_ir: 1}, duration: [10, 10], reward: 5, cost: 1}]}
  east: {at: east, recipes: [{name: ir, needs: {cam_ir: 1}, duration: [10, 10], reward: 5, cost: 1}]}
  far:
    at: far
    after: [east]
    recipes: [{name: ir, needs: {cam_ir: 1}, duration: [10, 10], reward: 5, cost: 1}]
"""


def test_a_copter_killed_mid_mission_is_diagnosed_and_only_the_other_is_re_uploaded(netns, tmp_path):
    path, vehicles = write_mission(tmp_path, PAIR)
    by_name = {v.name: v for v in vehicles}

    def body():
        with SitlFleet(vehicles, speedup=SPEEDUP) as fleet:
            run = Run(path, tmp_path, "--heartbeat-timeout", "2")
            plan = run.wait_for(lambda r: r["type"] == "plan")
            assert plan["tasks"]["east"]["agents"] == ["b"] and plan["tasks"]["far"]["agents"] == ["b"], plan
            run.wait_for(lambda r: r["type"] == "firing" and "east" in r["finished"])
            killed = time.time()
            fleet.kill("b")  # the vehicle and its link are gone, mid-mission
            rc = run.finish()
            return rc, run.lines(), run.stderr(), killed

    rc, lines, err, killed = in_netns(netns, body, timeout=280)
    assert rc == 0, err[-2000:] + "\n".join(map(str, lines[-12:]))
    lost = next(r for r in lines if r["type"] == "event")
    assert (lost["kind"], lost["vehicle"]) == ("vehicle_lost", "b")
    repair = next(r for r in lines if r["type"] == "repair")
    assert repair["changed_vehicles"] == ["a"] and "far" in repair["changed_tasks"]
    v2 = next(r for r in lines if r["type"] == "plan" and r["version"] == 2)
    assert v2["uploaded"] == ["a"] and v2["tasks"]["far"]["agents"] == ["a"]
    uploads = [(r["vehicle"], r["version"], r["ok"]) for r in lines if r["type"] == "upload"]
    assert uploads == [("a", 1, True), ("b", 1, True), ("a", 2, True)] or uploads == [
        ("b", 1, True),
        ("a", 1, True),
        ("a", 2, True),
    ]
    finished = next(r for r in lines if r["type"] == "finished")
    assert finished["status"] == "complete" and "far" in finished["done"]

    # on the wire, after the kill: mission writes to a's SITL only, none even tried towards b
    def writes(name):
        return [
            m
            for m in frames(tmp_path / "tlog-run", by_name[name].url)
            if m.get_srcSystem() == 255
            and m.get_type() in ("MISSION_COUNT", "MISSION_WRITE_PARTIAL_LIST")
            and m._timestamp > killed
        ]

    assert writes("a") and not writes("b")


def test_a_gcs_killed_mid_mission_resumes_from_its_journal_without_writing_or_firing_twice(netns, tmp_path):
    path, vehicles = write_mission(tmp_path, TEAM)

    def body():
        with SitlFleet(vehicles, speedup=SPEEDUP):
            first = Run(path, tmp_path, name="first")
            first.wait_for(lambda r: r["type"] == "firing" and r["started"])
            first.kill()  # the GCS dies; the vehicles go on to their next hold and wait there
            again = Run(path, tmp_path, "--resume", name="again")
            rc = again.finish()
            return rc, first.lines(), again.lines(), again.stderr()

    rc, before, after, err = in_netns(netns, body, timeout=280)
    assert rc == 0, err[-2000:] + "\n".join(map(str, after[-12:]))
    assert any(r["type"] == "resumed" for r in after)
    skipped = sorted(r["vehicle"] for r in after if r["type"] == "upload_skipped")
    assert skipped == ["a", "c"] and not [r for r in after if r["type"] == "upload"]
    fired_before = {r["transition"] for r in before if r["type"] == "firing"}
    fired_after = [r["transition"] for r in after if r["type"] == "firing"]
    assert fired_before and fired_after and not fired_before & set(fired_after)
    assert len(fired_after) == len(set(fired_after))
    finished = next(r for r in after if r["type"] == "finished")
    assert finished["status"] == "complete" and finished["done"] == ["mark", "meet", "photo"]
    # what the resumed GCS sent: no mission write, no arming, no mode change to either vehicle
    for v in vehicles:
        sent = [m for m in frames(tmp_path / "tlog-again", v.url) if m.get_srcSystem() == 255]
        assert not [m for m in sent if m.get_type() in ("MISSION_COUNT", "MISSION_WRITE_PARTIAL_LIST", "SET_MODE")]
        assert not [
            m
            for m in sent
            if m.get_type() == "COMMAND_LONG"
            and m.command in (mavutil.mavlink.MAV_CMD_COMPONENT_ARM_DISARM, mavutil.mavlink.MAV_CMD_DO_SET_MODE)
            and not (m.command == mavutil.mavlink.MAV_CMD_COMPONENT_ARM_DISARM and m.param1 == 0)
        ]
