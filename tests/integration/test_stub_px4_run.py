"""`gcs upload` and `gcs run` over real UDP against a stub fleet mixing a PX4-mode copter and an ArduPilot
rover: the mission completes, and the PX4 vehicle was driven the PX4 way (its items without home, its
main/sub custom modes, MISSION_SET_CURRENT, never DO_SET_MISSION_CURRENT, which it refuses) while the rover was
driven ArduPilot's."""

from __future__ import annotations

from pathlib import Path

import pytest
from pymavlink import mavutil
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from sitl_stub.fleet import StubFleet
from tests.harness import GcsRun, free_port, gcs

pytestmark = [pytest.mark.slow, pytest.mark.timeout(120)]
M = mavlink
SCALE = GcsRun.time_scale  # the stubs' speed-up is the GCS's mission clock
MISSION = """
mission: stub-mixed
origin: {lat: 47.397742, lon: 8.545594, alt: 0}
weights: {time: 1.0, reward: 10.0, cost: 0.1}
map:
  points: {base: [0, 0], ridge: [40, 50], goal: [60, 30]}
  roads: [[base, goal], [base, ridge], [ridge, goal]]
vehicles:
  q: {kind: copter, sysid: 1, link: "URL", firmware: px4, start: base, speed: 5, altitude: 8,
      services: {fly: 1, cam_ir: 1}}
  r: {kind: rover, sysid: 2, link: "URL", start: base, speed: 3, services: {drive: 1}}
goals:
  g: {all: [photo, meet]}
tasks:
  photo:
    at: ridge
    recipes: [{name: ir, needs: {cam_ir: 1}, duration: [3, 3], reward: 5, cost: 1}]
  meet:
    at: goal
    after: [photo]
    recipes: [{name: meet, needs: {fly: 1, drive: 1}, duration: [2, 2], reward: 5, cost: 1}]
"""


def sent(tlog: Path) -> list:
    """What the GCS sent (COMMAND_LONG, MISSION_SET_CURRENT, mission writes) and the vehicles' COMMAND_ACKs."""
    kinds = ["COMMAND_LONG", "COMMAND_ACK", "MISSION_SET_CURRENT", "MISSION_COUNT", "MISSION_WRITE_PARTIAL_LIST"]
    out = []
    for f in sorted(tlog.glob("*.tlog")):
        log = mavutil.mavlink_connection(str(f), dialect="ardupilotmega")
        while (m := log.recv_match(type=kinds)) is not None:
            out.append(m)
    return out


def test_gcs_flies_a_px4_copter_and_an_ardupilot_rover_on_the_stub(tmp_path):
    path = tmp_path / "mixed.yaml"
    path.write_text(MISSION.replace("URL", f"udpin://127.0.0.1:{free_port()}"))
    with StubFleet.from_mission_file(path, speedup=SCALE, ready_after=0.5) as fleet:
        up = gcs("upload", str(path), "--workers", "1", "--quiet", "--wait", "20", timeout=90)
        held = {s: fleet.state(s).mission for s in (1, 2)}
        run = GcsRun(path, tmp_path, journal=tmp_path / "j.sqlite")
        rc = run.finish(timeout=90)
        end = {s: fleet.state(s) for s in (1, 2)}
    assert up.returncode == 0, up.stdout + up.stderr
    rows = {ln.split()[0]: ln.split() for ln in up.stdout.splitlines() if ln.split()[:1] in (["q"], ["r"])}
    assert rows["q"][-1] == "yes" and rows["r"][-1] == "yes", up.stdout
    # PX4 holds the plan's items without home: its item 0 is the take-off, its frames PX4's (6, or 2 unlocated)
    q, r = held[1], held[2]
    assert int(rows["q"][2]) == len(q) + 1 and int(rows["r"][2]) == len(r), (rows, len(q), len(r))
    assert q[0].command == M.MAV_CMD_NAV_TAKEOFF and {it.frame for it in q} <= {2, 6}
    assert (r[0].command, r[0].frame) == (M.MAV_CMD_NAV_WAYPOINT, M.MAV_FRAME_GLOBAL)  # ArduPilot's home
    assert rc == 0, run.out_path.read_text()[-2000:] + run.stderr()[-2000:]
    records = run.lines()
    assert records[-1]["type"] == "finished" and records[-1]["status"] == "complete", records[-3:]
    wire = sent(run.tlog)
    modes = {
        m.target_system: (m.param2, m.param3)
        for m in wire
        if m.get_type() == "COMMAND_LONG" and m.command == M.MAV_CMD_DO_SET_MODE and m.get_srcSystem() == 255
    }
    assert modes == {1: (4.0, 4.0), 2: (10.0, 0.0)}  # AUTO.MISSION as main 4, sub 4; ArduRover's AUTO 10
    asked = {
        m.target_system
        for m in wire
        if m.get_type() == "COMMAND_LONG" and m.command == M.MAV_CMD_DO_SET_MISSION_CURRENT and m.get_srcSystem() == 255
    }
    assert 1 not in asked  # PX4 has not the command: it is not asked it (each refusal cost 1.5 s of reason wait)
    current = [m.target_system for m in wire if m.get_type() == "MISSION_SET_CURRENT"]
    assert current and set(current) == {1}, "PX4's releases go by MISSION_SET_CURRENT"
    assert not [m for m in wire if m.get_type() == "MISSION_WRITE_PARTIAL_LIST" and m.target_system == 1]
    # both flew it: the copter landed and disarmed itself, the rover finished and was disarmed
    assert (end[1].firmware, end[1].mode_name, end[1].armed, end[1].landed) == ("px4", "AUTO.MISSION", False, True)
    # MISSION_ITEM_REACHED in PX4's numbers: the take-off is 0, and every one reached is a take-off, waypoint or
    # timed loiter of the items it holds (unlimited loiters are released, the landing ends in disarming)
    done = {M.MAV_CMD_NAV_TAKEOFF, M.MAV_CMD_NAV_WAYPOINT, M.MAV_CMD_NAV_LOITER_TIME}
    assert end[1].reached[0] == 0 and {q[s].command for s in end[1].reached} == done, end[1].reached
    assert not any(t.startswith(("Mission: ", "Reached command")) for t in end[1].statustexts)
    assert "Mission Complete" in end[2].statustexts and not end[2].armed
