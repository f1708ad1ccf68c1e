"""`gcs run` against stub vehicles over real UDP in accelerated time: the paper's execution cases.

Each test runs the real CLI in a subprocess on `missions/examples/paper-faults.yaml`, injects a
fault into the stub fleet at the right moment, and checks what went over the wire (the GCS's .tlog,
read back with pymavlink, and the missions the stub vehicles hold) as well as the JSON lines.
"""

from __future__ import annotations

import os
from collections import Counter
from pathlib import Path

import pytest
from pymavlink import mavutil
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from sitl_stub import faults as F
from sitl_stub.fleet import StubFleet
from tests.harness import GcsRun
from tests.integration.conftest import mission_on_free_port

pytestmark = [pytest.mark.slow, pytest.mark.timeout(90)]
SCALE = 20
SYSID = {"a": 1, "b": 2, "c": 3, "d": 4}
WRITES = ("MISSION_COUNT", "MISSION_WRITE_PARTIAL_LIST")


class Gcs(GcsRun):
    """`gcs run` at the stub fleet's speed-up, its JSON lines in an --events file and its frames in a .tlog."""

    time_scale = SCALE
    wait_s, finish_s = 40.0, 60.0

    def wire(self) -> dict[int, Counter]:
        """Mission writes the GCS sent, per target vehicle, from its .tlog."""
        counts: dict[int, Counter] = {s: Counter() for s in SYSID.values()}
        for f in self.tlog.glob("*.tlog"):
            log = mavutil.mavlink_connection(str(f), dialect="ardupilotmega")
            while (m := log.recv_match(type=[*WRITES, "COMMAND_LONG"])) is not None:
                if m.get_srcSystem() != 255 or m.target_system not in counts:
                    continue
                kind = m.get_type()
                if kind == "COMMAND_LONG":
                    if m.command != mavlink.MAV_CMD_DO_SET_MODE:
                        continue
                    kind = f"mode {int(m.param2)}"
                counts[m.target_system][kind] += 1
        return counts


@pytest.fixture
def faults_mission(tmp_path):
    path, _ = mission_on_free_port(tmp_path, "paper-faults.yaml")
    return path


def stub(path: Path) -> StubFleet:
    return StubFleet.from_mission_file(path, speedup=SCALE, ready_after=0.5)


def firing_started(task: str):
    return lambda r: r["type"] == "firing" and task in r["started"]


def untouched_after_start(wire, names) -> None:
    for n in names:
        assert wire[SYSID[n]]["MISSION_COUNT"] == 1, (n, wire[SYSID[n]])
        assert wire[SYSID[n]]["MISSION_WRITE_PARTIAL_LIST"] == 0, (n, wire[SYSID[n]])


def test_ir_camera_fails_during_stereo_and_a_local_repair_switches_to_eo(faults_mission, tmp_path):
    with stub(faults_mission) as fleet:
        gcs = Gcs(faults_mission, tmp_path)
        gcs.wait_for(firing_started("stereo"))
        fleet.inject(SYSID["b"], F.PayloadFailure(service="cam_ir"))
        ev = gcs.wait_for(lambda r: r["type"] == "event" and r.get("kind") == "service_lost")
        new = gcs.wait_for(lambda r: r["type"] == "plan" and r["version"] == 2)
        assert gcs.finish() == 0, gcs.stderr()
        missions = {v: fleet.state(SYSID[v]).mission for v in "ab"}
    assert (ev["vehicle"], ev["service"], ev["class"]) == ("b", "cam_ir", "identified")
    assert new["tasks"]["stereo"]["recipe"] == "stereo-eo"
    assert new["tasks"]["stereo"]["agents"] == ["a", "b"]
    repair = gcs.of("repair") or gcs.of("contingency")
    assert repair, "a repair or the prepared contingency"
    if gcs.of("repair"):
        r = gcs.of("repair")[0]
        assert r["level"] > 0 and set(r["changed_vehicles"]) <= {"a", "b"}, r
        # the default policy may have tried wider scopes: (node, status, seconds, objective, adopted) each
        assert all(len(w) == 5 and isinstance(w[4], bool) for w in r["widened"]), r
    wire = gcs.wire()
    untouched_after_start(wire, "cd")
    # the copters doing the stereo work wait on board for the EO recipe's 40 s at least (a copter
    # serving the relay beside it waits until both are over), written partially if it can
    assert new["uploaded"] and set(new["uploaded"]) <= {"a", "b"}, new["uploaded"]
    for v in new["uploaded"]:
        assert wire[SYSID[v]]["MISSION_COUNT"] + wire[SYSID[v]]["MISSION_WRITE_PARTIAL_LIST"] == 2, wire[SYSID[v]]
        loiters = [it.param1 for it in missions[v] if it.command == mavlink.MAV_CMD_NAV_LOITER_TIME]
        assert any(t >= 40.0 for t in loiters), f"the EO recipe's 40 s is on board {v}: {loiters}"
    for v in "ab":
        assert wire[SYSID[v]]["mode 17"] >= 1, f"{v} braked (its generic reaction) while the repair ran"
    assert gcs.of("finished")[-1]["status"] == "complete"


def test_a_late_rover_misses_its_window_and_the_alignment_gets_another_recipe(faults_mission, tmp_path):
    with stub(faults_mission) as fleet:
        fleet.inject(SYSID["c"], F.Slow(factor=0.25))
        gcs = Gcs(faults_mission, tmp_path, "--late-after", "12", "--repair-policy", "paper")
        ev = gcs.wait_for(lambda r: r["type"] == "event" and r.get("kind") == "late")
        fleet.inject(SYSID["c"], F.Slow(factor=1.0))  # the rover gets its speed back
        new = gcs.wait_for(lambda r: r["type"] == "plan" and r["version"] == 2)
        assert gcs.finish() == 0, gcs.stderr()
    assert (ev["vehicle"], ev["task"]) == ("c", "align")
    diag = gcs.of("diagnosis")[0]
    assert diag["halted"] == ["c"]
    assert new["tasks"]["align"]["recipe"] == "gnss-align"
    assert all(r["widened"] == [] for r in gcs.of("repair")), "the paper's policy never widens a repair"
    first = gcs.of("plan")[0]["tasks"]
    for later in ("stereo", "relay", "scout"):
        assert new["tasks"][later]["recipe"] == first[later]["recipe"]
        assert new["tasks"][later]["agents"] == first[later]["agents"]
    wire = gcs.wire()
    assert wire[SYSID["c"]]["mode 4"] >= 1, "c held (its generic reaction)"
    untouched_after_start(wire, "ab")  # the copters' items hold the later tasks unchanged
    assert gcs.of("finished")[-1]["status"] == "complete"


def test_a_lost_link_is_a_reaction_then_the_vehicles_tasks_are_reallocated(faults_mission, tmp_path):
    with stub(faults_mission) as fleet:
        gcs = Gcs(faults_mission, tmp_path, "--heartbeat-timeout", "1.5")
        gcs.wait_for(firing_started("align"))
        fleet.inject(SYSID["b"], F.LinkLoss(duration=10_000))
        ev = gcs.wait_for(lambda r: r["type"] == "event" and r.get("kind") == "vehicle_lost")
        new = gcs.wait_for(lambda r: r["type"] == "plan" and r["version"] == 2)
        assert gcs.finish() == 0, gcs.stderr()
        d_mission = fleet.state(SYSID["d"]).mission
    assert ev["vehicle"] == "b"
    assert "b" not in new["tasks"]["stereo"]["agents"] and "b" not in new["tasks"]["rendezvous"]["agents"]
    wire = gcs.wire()
    assert wire[SYSID["b"]]["MISSION_COUNT"] == 1 and not wire[SYSID["b"]]["MISSION_WRITE_PARTIAL_LIST"]
    for v in new["uploaded"]:
        assert wire[SYSID[v]]["MISSION_COUNT"] + wire[SYSID[v]]["MISSION_WRITE_PARTIAL_LIST"] == 2, v
    if "d" in new["tasks"]["stereo"]["agents"]:
        assert any(it.command == mavlink.MAV_CMD_DO_DIGICAM_CONTROL for it in d_mission), "d takes b's picture"
    assert gcs.of("finished")[-1]["status"] == "complete"


def test_a_blocked_road_reroutes_the_rovers(faults_mission, tmp_path):
    with stub(faults_mission) as fleet:
        fleet.inject(SYSID["d"], F.BlockedWay(seq=3, short_m=15))  # d's way point at the ridge, from the ford
        gcs = Gcs(faults_mission, tmp_path)
        ev = gcs.wait_for(lambda r: r["type"] == "event" and r.get("kind") == "road_blocked")
        new = gcs.wait_for(lambda r: r["type"] == "plan" and r["version"] == 2)
        assert gcs.finish() == 0, gcs.stderr()
        d_mission = fleet.state(SYSID["d"]).mission
    assert (ev["vehicle"], ev["road"]) == ("d", ["ford", "ridge"])
    assert "d" in new["uploaded"]
    bridge = round(43.5650 + 250 / 111_320.0 * 1e0, 3)  # north 250 m of the origin
    lats = {round(it.x / 1e7, 3) for it in d_mission if it.command == mavlink.MAV_CMD_NAV_WAYPOINT}
    assert bridge in lats, "d goes round by the bridge"
    wire = gcs.wire()
    untouched_after_start(wire, "ab")
    assert gcs.of("finished")[-1]["status"] == "complete"


def test_a_gcs_crash_is_resumed_from_the_journal_without_reuploading(faults_mission, tmp_path):
    with stub(faults_mission) as fleet:
        gcs = Gcs(faults_mission, tmp_path)
        gcs.wait_for(firing_started("reach_ridge"))
        gcs.kill()
        fired = {r["transition"] for r in gcs.of("firing")}
        again = Gcs(faults_mission, tmp_path, "--resume", name="resumed")
        resumed = again.wait_for(lambda r: r["type"] == "resumed")
        assert again.finish() == 0, again.stderr()
        states = fleet.states()
    assert set(resumed["done"]) >= {"align", "scout"}
    skipped = {r["vehicle"] for r in again.of("upload_skipped")}
    assert skipped == {"a", "b", "c", "d"}
    wire = again.wire()
    for v, s in SYSID.items():
        assert wire[s]["MISSION_COUNT"] == 0 and wire[s]["MISSION_WRITE_PARTIAL_LIST"] == 0, v
    refired = {r["transition"] for r in again.of("firing")}
    assert not (refired & fired), "nothing fired twice"
    assert again.of("finished")[-1]["status"] == "complete"
    assert all(s.mission_state == mavlink.MISSION_STATE_COMPLETE or not s.armed for s in states.values())
    assert os.path.getsize(gcs.journal) > 0
