"""The operator stays in control (issue 12) and never the wrong mission (issue 13, start gates), over real UDP
on 127.0.0.1 against stub vehicles: hold / RTL / land / disarm as Python calls, `gcs run` on Ctrl-C, on a
failed start and with stdin commands, a refused upload that no longer flies an old mission."""

from __future__ import annotations

import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from gcs.safety import Decision, Step
from gcs.safety_link import FleetSafety
from missions.loader import load_mission
from sitl_stub import faults as F
from sitl_stub.fleet import StubFleet
from tests.conftest import until, wait
from tests.harness import GcsRun
from tests.integration.conftest import mission_on_free_port
from vehicles.link import open_link

pytestmark = [pytest.mark.slow, pytest.mark.timeout(120)]
SCALE = 20
SYSID = {"a": 1, "b": 2, "c": 3, "d": 4}


def stub(path: Path) -> StubFleet:
    return StubFleet.from_mission_file(path, speedup=SCALE, ready_after=0.5)


class Run(GcsRun):
    """`gcs run` with its stdin a pipe (for commands) and its JSON lines on stdout."""

    time_scale = SCALE
    max_seconds = 90

    def __init__(self, path: Path, tmp: Path, *extra: str) -> None:
        super().__init__(path, tmp, *extra, events=False, tlog=False, stdin=True)


@pytest.fixture
def faults_mission(tmp_path):
    path, _ = mission_on_free_port(tmp_path, "paper-faults.yaml")
    return path


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_ctrl_c_makes_the_fleet_safe_reports_it_and_writes_a_final_finished_record(faults_mission, tmp_path, sig):
    with stub(faults_mission) as fleet:
        run = Run(faults_mission, tmp_path)
        run.wait_for(lambda r: r["type"] == "firing" and "scout" in r["started"])
        # a stdin command while the mission runs: the rover c holds in the mission's reaction (HOLD)
        run.say("hold c")
        held = run.wait_for(lambda r: r["type"] == "safety" and r["command"] == "hold")
        wait(lambda: fleet.state(3).mode_name == "HOLD", what="c in HOLD")
        assert fleet.state(1).armed and fleet.state(1).position.alt > 1.0, "copter a is flying"
        run.proc.send_signal(sig)
        rc = run.finish()
        err = run.stderr()
        lines = run.lines()
        # copters in the air return home (and land and disarm there); the rovers hold and are disarmed
        wait(
            lambda: (
                {fleet.state(s).mode_name for s in (1, 2)} <= {"RTL", "LAND"}
                or not any(fleet.state(s).armed for s in (1, 2))
            ),
            what="copters RTL",
        )
        states = fleet.states()
    assert rc == 130, err[-2000:]
    assert held["vehicles"] == [{"vehicle": "c", "command": "hold", "ok": True, "done": "mode HOLD"}]
    assert f"{sig.name}: stopping" in err
    leave = [r for r in lines if r["type"] == "safety" and r["command"] == "leave"]
    assert len(leave) == 1, lines[-5:]
    done = {v["vehicle"]: v for v in leave[0]["vehicles"]}
    assert done["a"]["ok"] and done["a"]["done"] == "mode RTL" and done["b"]["done"] == "mode RTL"
    assert done["c"]["ok"] and done["c"]["done"].startswith("mode HOLD, disarmed")
    assert done["d"]["ok"] and done["d"]["done"].startswith("mode HOLD, disarmed")
    # and on stderr, a line per vehicle
    assert f"gcs run: making the fleet safe (interrupted: {sig.name}):" in err
    assert "  a: rtl ok: mode RTL" in err and "  c: land ok: mode HOLD, disarmed" in err
    assert lines[-1]["type"] == "finished" and lines[-1]["status"] == "interrupted" and lines[-1]["why"] == sig.name
    for s in (3, 4):
        assert not states[s].armed and states[s].mode_name == "HOLD"
    for s in (1, 2):
        assert states[s].mode_name in ("RTL", "LAND") or not states[s].armed


def test_a_second_ctrl_c_exits_at_once(faults_mission, tmp_path):
    with stub(faults_mission) as fleet:
        run = Run(faults_mission, tmp_path)
        run.wait_for(lambda r: r["type"] == "firing" and "scout" in r["started"])
        fleet.inject(SYSID["a"], F.LinkLoss(duration=10_000))  # a no longer answers: making it safe takes long
        run.proc.send_signal(signal.SIGINT)
        wait(lambda: "SIGINT: stopping" in run.stderr(), what="the first SIGINT taken")
        run.proc.send_signal(signal.SIGINT)
        started = time.monotonic()
        rc = run.finish(timeout=30)
        took = time.monotonic() - started
        err, lines = run.stderr(), run.lines()
    assert rc == 130 and "SIGINT again: exiting at once, the vehicles are left as they are" in err, err[-2000:]
    assert not [r for r in lines if r["type"] == "finished"], "it did not wait for the fleet"
    assert took < 5.0, took  # a's mode change alone retries for ~9 s


def test_a_rejected_repair_keeps_the_halted_vehicles_holding_and_says_so(faults_mission, tmp_path):
    with stub(faults_mission) as fleet:
        run = Run(faults_mission, tmp_path, "--approve", "--heartbeat-timeout", "1.5")
        run.wait_for(lambda r: r["type"] == "firing" and "stereo" in r["started"])
        fleet.inject(SYSID["b"], F.LinkLoss(duration=10_000))  # b lost while a and b take the stereo picture
        diag = run.wait_for(lambda r: r["type"] == "diagnosis")
        run.wait_for(lambda r: r["type"] == "approval_needed")
        wait(lambda: "apply it? type y or n" in run.stderr(), what="the question on stderr")
        run.say("n")
        rejected = run.wait_for(lambda r: r["type"] == "rejected")
        wait(lambda: "keep holding" in run.stderr(), what="the rejection said")
        # a would have been sent home in the rejection's own dispatch, as it was before: three round trips of
        # the run's stdin loop (each answered after everything dispatched before it) instead of a fixed sleep
        for n in range(1, 4):
            run.say("conflicts")
            wait(
                lambda n=n: run.stderr().count("no address claims a vehicle of the fleet") >= n,
                what=f"answer {n} to conflicts",
            )
        a_mode = fleet.state(SYSID["a"]).mode_name
        sent = [r for r in run.lines() if r["type"] in ("abort", "safety")]
        run.say("land a")
        landed = run.wait_for(lambda r: r["type"] == "safety" and r["command"] == "land")
        run.proc.send_signal(signal.SIGINT)
        rc = run.finish()
    assert diag["halted"] == ["a"], diag
    assert rejected["holding"] == ["a"] and rejected["modes"] == {"a": "BRAKE"}
    assert a_mode == "BRAKE" and not sent, (a_mode, sent)
    assert landed["vehicles"] == [{"vehicle": "a", "command": "land", "ok": True, "done": "mode LAND"}]
    assert rc == 130


def test_a_failed_start_leaves_no_vehicle_armed(faults_mission, tmp_path):
    with stub(faults_mission) as fleet:
        fleet.inject(SYSID["d"], F.ArmRefused(reason="Hardware safety switch"))
        tlog = tmp_path / "not" / "yet"  # gcs run makes a missing --tlog DIR
        run = Run(faults_mission, tmp_path, "--arm-timeout", "2", "--tlog", str(tlog))
        rc = run.finish()
        lines, err = run.lines(), run.stderr()
        wait(
            lambda: not any(st.armed for st in fleet.states().values()),
            timeout=60,
            what="every vehicle disarmed (copters land from RTL)",
        )
        states = fleet.states()
    assert rc == 1, err[-2000:]
    assert "Arm: Hardware safety switch" in err  # the vehicle's own reason
    final = lines[-1]
    assert final["type"] == "finished" and final["status"] == "start_failed" and "d" in final["why"], final
    leave = next(r for r in lines if r["type"] == "safety" and r["command"] == "leave")
    armed_by_run = {v["vehicle"] for v in leave["vehicles"]}
    assert {"a", "b", "c"} & armed_by_run, leave
    assert all(v["ok"] for v in leave["vehicles"]), leave
    assert not any(st.armed for st in states.values())
    assert [p.suffix for p in tlog.iterdir()] == [".tlog"]


def test_a_refused_upload_is_not_started_and_the_repair_plans_without_it(faults_mission, tmp_path):
    with stub(faults_mission) as fleet:
        fleet.inject(SYSID["a"], F.MissionDenied())
        run = Run(faults_mission, tmp_path)
        rc = run.finish()
        lines, err = run.lines(), run.stderr()
        a = fleet.state(SYSID["a"])
    up = next(r for r in lines if r["type"] == "upload" and r["vehicle"] == "a")
    assert not up["ok"] and "MAV_MISSION_DENIED" in up["error"]
    gate = next(r for r in lines if r["type"] == "not_started")
    assert gate["vehicle"] == "a" and "MAV_MISSION_DENIED" in gate["why"]
    assert "a" not in {r["vehicle"] for r in lines if r["type"] == "started"}
    ev = next(r for r in lines if r["type"] == "event" and r.get("vehicle") == "a")
    assert ev["kind"] == "vehicle_lost" and "not started" in ev["detail"]
    # a never armed, never flew the mission it held
    assert not a.armed and "Arming motors" not in a.statustexts and a.position.alt == 0.0
    final = lines[-1]
    assert final["type"] == "finished", lines[-3:]
    if final["status"] == "complete":  # the repair gave a's tasks to the others
        last_plan = [r for r in lines if r["type"] == "plan"][-1]
        assert last_plan["version"] > 1
        assert all("a" not in t["agents"] for t in last_plan["tasks"].values()), last_plan
        assert rc == 0, err[-2000:]
    else:
        assert rc == 1 and final["status"] in ("failed", "aborted"), final


def test_stdin_is_not_read_from_dev_null_and_tlog_dir_is_made(faults_mission, tmp_path):
    tlog = tmp_path / "no" / "such" / "dir"
    with stub(faults_mission):
        up = subprocess.run(
            [
                sys.executable,
                "-m",
                "gcs.cli",
                "upload",
                str(faults_mission),
                "--workers",
                "1",
                "--quiet",
                "--tlog",
                str(tlog),
                "--vehicle",
                "c",
            ],
            capture_output=True,
            text=True,
            timeout=90,
            stdin=subprocess.DEVNULL,
        )
    assert up.returncode == 0, up.stderr
    assert [p.suffix for p in tlog.iterdir()] == [".tlog"] and next(tlog.iterdir()).stat().st_size > 0


async def test_hold_rtl_land_disarm_as_python_calls_before_any_mission(tmp_path):
    path, _ = mission_on_free_port(tmp_path, "paper-faults.yaml")
    mission = load_mission(path)
    url = mission.vehicles["a"].link
    with stub(path) as fleet:
        async with open_link(url) as link:
            safety = FleetSafety(mission, {url: link})
            for n in mission.vehicles:
                await link.vehicles.wait_ready(mission.vehicles[n].sysid, timeout=20)
            # nothing armed: every command says there is nothing to do, nothing is sent
            report = await safety.command("hold", None)
            assert [o.done for o in report.outcomes] == ["nothing to do: not armed"] * 4 and report.ok
            with pytest.raises(KeyError, match="no vehicle or subteam 'zz'"):
                await safety.command("rtl", "zz")
            # copter a takes off in GUIDED (the GCS's own calls, as an operator would)
            await wait_ready_position(fleet, 1)
            await link.command.set_mode(1, "GUIDED")
            await link.command.arm(1)
            await until(lambda: link.registry.get(1).armed)
            await link.command.send(1, mavlink.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 20)
            await until(lambda: (st := link.registry.get(1)).position is not None and st.position.relative_alt > 5)
            refused = (await safety.command("disarm", "a")).outcome("a")
            assert not refused.ok and "refused: flying" in refused.done
            assert fleet.state(1).armed
            held = (await safety.command("hold", "a")).outcome("a")
            assert held.ok and held.done == "mode BRAKE" and fleet.state(1).mode_name == "BRAKE"
            landed = (await safety.command("land", "a")).outcome("a")
            assert landed.ok and landed.done == "mode LAND"
            await until(lambda: not fleet.state(1).armed, timeout=40)  # lands and disarms by itself
            # rover c: armed in HOLD, "land" is HOLD then disarm
            await link.command.set_mode(3, "HOLD")
            await link.command.arm(3)
            await until(lambda: link.registry.get(3).armed)  # the GCS knows it from the next heartbeat
            out = (await safety.command("land", "c")).outcome("c")
            assert out.ok and out.done.startswith("mode HOLD, disarmed") and "no landing" in out.done
            assert not fleet.state(3).armed
            # the vehicle's own refusal, with its reason: a forced disarm of a flying copter goes out,
            # a plain one the stub (as ArduPilot) refuses with MAV_RESULT_FAILED
            await link.command.set_mode(2, "GUIDED")
            await link.command.arm(2)
            await until(lambda: link.registry.get(2).armed)
            await link.command.send(2, mavlink.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 20)
            await until(lambda: (st := link.registry.get(2)).position is not None and st.position.relative_alt > 5)
            d = Decision(vehicle="b", command="disarm", steps=(Step(action="disarm"),))
            vehicle_said = (await safety.carry_out("disarm", [d], why="test")).outcome("b")
            assert not vehicle_said.ok and vehicle_said.reason == "MAV_RESULT_FAILED"
            forced = (await safety.command("disarm", "b", force=True)).outcome("b")
            assert forced.ok and forced.done == "disarmed (forced)" and not fleet.state(2).armed


async def wait_ready_position(fleet: StubFleet, sysid: int) -> None:
    await until(lambda: fleet.state(sysid).ready)


def test_an_address_claiming_a_vehicle_is_reported_and_accepted_only_by_the_operator(tmp_path):
    # issue 13: another address heartbeating as rover c is ignored, named by `conflicts`, and takes c's
    # place only on `accept c` (a vehicle rebooted on a new UDP port); then c's real address is the stranger
    path, port = mission_on_free_port(tmp_path, "paper-faults.yaml")
    impostor = mavlink.MAVLink(None, srcSystem=SYSID["c"], srcComponent=1)
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind(("127.0.0.1", 0))
    stranger = sock.getsockname()[1]
    beat = impostor.heartbeat_encode(
        mavlink.MAV_TYPE_GROUND_ROVER, mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA, 0, 0, mavlink.MAV_STATE_STANDBY
    ).pack(impostor)
    try:
        with stub(path):
            run = Run(path, tmp_path)
            run.wait_for(lambda r: r["type"] == "firing" and "scout" in r["started"])
            run.say("accept c")  # nobody claims c yet: nothing changes
            wait(lambda: "no other address claims vehicle 3" in run.stderr(), what="accept refused")
            # the stranger beats until `conflicts` lists it (the GCS may read the pipe before the socket)
            deadline = time.monotonic() + 40
            while "'accept c' if it is really c" not in run.stderr():
                assert time.monotonic() < deadline, "the stranger never listed by 'conflicts'"
                sock.sendto(beat, ("127.0.0.1", port))
                run.say("conflicts")
                time.sleep(0.5)
            assert not run.of("peer_accepted")
            run.say("accept c")
            accepted = run.wait_for(lambda r: r["type"] == "peer_accepted")
            run.proc.send_signal(signal.SIGINT)
            run.finish()
    finally:
        sock.close()
    assert accepted["vehicle"] == "c" and accepted["sysid"] == 3 and str(stranger) in accepted["new"]
