"""The console on a live fleet: Pilot drives it against stub vehicles over real UDP (plan, upload, start, a
fault, its diagnosis and the repair approved, to the end); `gcs demo` opens and quits cleanly, and runs
headless; `gcs export --format svg`."""

from __future__ import annotations

import dataclasses
import json
import subprocess
import sys
import threading
import xml.etree.ElementTree as ET

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink
from textual.widgets import ProgressBar

from gcs.cli import main as gcs_main
from gcs.commands.demo import demo_backend
from gcs.console.app import ConsoleApp
from gcs.console.fault_screen import FaultScreen
from gcs.console.live import LiveBackend, record_line
from gcs.console.upload_panel import UploadPanel
from gcs.demo_faults import FAULTS, DemoFaults
from gcs.execution import records
from gcs.execution.monitor import MonitorConfig
from missions.loader import load_mission
from missions.planner import PlannerConfig
from sitl_stub.fleet import StubFleet
from tests.console.console_helpers import PAPER, confirmed, log_text, screen_text
from tests.console.console_helpers import app_until as until
from tests.integration.conftest import mission_on_free_port

SCALE = 20
CONFIG = PlannerConfig(workers=1, seed=0, time_limit=20)
THREADS = ("console-live", "console-publish", "sitl-stub")


def our_threads() -> list[str]:
    return [t.name for t in threading.enumerate() if t.name in THREADS and t.is_alive()]


@pytest.mark.slow
@pytest.mark.timeout(120)
async def test_plan_upload_start_then_a_blocked_road_is_diagnosed_and_the_approved_repair_carries_on(tmp_path):
    path, _ = mission_on_free_port(tmp_path, "paper-faults.yaml")
    mission = load_mission(path)
    with StubFleet.from_mission_file(path, speedup=SCALE, ready_after=0.5).run_in_thread() as stub:
        backend = LiveBackend(
            path,
            mission,
            time_scale=SCALE,
            planner_config=CONFIG,
            # no --late-after: the blocked road is found when d reaches it, whatever the machine's speed; a
            # late_after of 12 mission s (0.6 wall s at 20x) found c or d "late" first on a loaded machine
            monitor=MonitorConfig(late_after=None),
            faults=DemoFaults(stub, mission),
        )
        app = ConsoleApp(backend)
        try:
            async with app.run_test(size=(120, 40)) as pilot:
                await until(
                    app,
                    pilot,
                    lambda: all(r.heartbeat_age is not None for r in app.state.vehicles),
                    "every vehicle heard",
                )
                await pilot.press("p")
                await until(app, pilot, lambda: app.state.schedule is not None, "a plan")
                await pilot.press("u")
                await until(
                    app,
                    pilot,
                    lambda: backend.phase == "on_board" and "press s to start" in log_text(app),
                    "the plan on board, and shown",
                )
                items = app.state.items
                assert {v: (u.done, u.total) for v, u in app.state.uploads.items()} == {
                    v: (len(its), len(its)) for v, its in items.items()
                }
                await pilot.pause()
                bars = list(app.query_one(UploadPanel).query(ProgressBar))
                assert len(bars) == 4 and all(b.progress == b.total > 1 for b in bars)
                assert len(stub.state(1).mission) == len(items["a"]), "a holds its items"
                assert stub.state(1).armed is False, "nothing moves before start"

                # the road is blocked before the start, in front of d's plan: however slowly a loaded machine
                # presses the keys, d cannot have driven past it yet
                await pilot.press("f")
                await pilot.pause()
                assert isinstance(app.screen, FaultScreen)
                await pilot.press("down", "down", "down", "enter")  # the fourth: the blocked road in front of d
                await until(app, pilot, lambda: "road ford–ridge is blocked" in log_text(app), "the fault injected")

                hold = min(backend.runner.controller.plan.holds["c"].values())
                assert app.state.current_item.get("c", 0) <= hold
                await confirmed(app, pilot, "s")
                # c, released from its first synchronisation, drives to the ford: its current item advances
                await until(
                    app,
                    pilot,
                    lambda: (
                        app.state.now is not None
                        and app.state.current_item.get("c", 0) > hold
                        and (app.state.vehicle("c").current_item or 0) > hold
                    ),
                    "c's current item advances",
                )
                row = app.state.vehicle("c")
                assert row.armed and row.mode == "AUTO" and row.total_items == len(items["c"]) - 1  # home left out

                await until(
                    app, pilot, lambda: any(e.kind == "diagnosis" for e in app.state.events), "a diagnosis", timeout=40
                )
                await until(app, pilot, lambda: bool(app.state.pending()), "a repair proposal")
                proposal = app.state.pending()[0]
                assert "d" in proposal.vehicles_changed and "d goes by bridge" in proposal.summary, (
                    f"{proposal.summary}\n{log_text(app)}"
                )
                assert proposal.objective_before is not None and proposal.objective_after is not None
                assert ("ford", "ridge") in app.state.blocked
                assert any(e.kind == "event" and "d: road_blocked ford–ridge" in e.text for e in app.state.events)
                await until(app, pilot, lambda: stub.state(4).mode_name == "HOLD", "d holds (its reaction)")
                v1 = app.state.schedule
                await pilot.pause()
                assert "repair r1" in screen_text(app) + log_text(app)

                await pilot.press("a")
                await until(app, pilot, lambda: app.state.proposals[0].status == "approved", "approved")
                await until(
                    app, pilot, lambda: app.state.schedule is not v1 and "plan v2" in log_text(app), "plan v2 shown"
                )
                v2_objective = app.state.schedule.objective
                d_legs = [leg for leg in app.state.schedule.travel if leg.agent == "d" and leg.end > app.state.now]
                assert any("bridge" in leg.path for leg in d_legs), "d goes round by the bridge"
                await until(
                    app,
                    pilot,
                    lambda: "mission complete" in log_text(app),
                    "the mission goes on to its end",
                    timeout=60,
                )
                assert app.state.done_tasks >= {"align", "scout", "reach_ridge", "stereo", "rendezvous"}
                assert "repair r1 approved" in log_text(app)
                # the fleet moved on while the operator read the proposal: solved again from then
                assert "event 1: approved" in log_text(app) and "solved again" in log_text(app)
                # and the proposal now tells what was adopted, not what was first proposed
                assert app.state.proposals[0].objective_after == pytest.approx(v2_objective)
                await pilot.press("q")
        finally:
            backend.shutdown()
        assert stub.state(3).mission_state in (mavlink.MISSION_STATE_COMPLETE, mavlink.MISSION_STATE_ACTIVE)
    assert not our_threads()


@pytest.mark.slow
@pytest.mark.timeout(60)
async def test_gcs_demo_console_plans_at_once_offers_the_papers_faults_replans_while_running_and_quits_cleanly():
    with demo_backend(SCALE, planner=CONFIG) as backend:
        app = ConsoleApp(backend, plan_on_start=True)
        async with app.run_test(size=(80, 24)) as pilot:
            await until(app, pilot, lambda: app.state.schedule is not None, "the demo's plan")
            await until(app, pilot, lambda: all(r.health == "ok" for r in app.state.vehicles), "the stub fleet heard")
            assert backend.faults() == tuple(f.label for f in FAULTS)
            assert "optimal" in log_text(app) or "feasible" in log_text(app)
            await confirmed(app, pilot, "s")  # uploads first, then starts
            await until(app, pilot, lambda: app.state.now is not None and app.state.now > 10, "the demo running")
            await pilot.press("n")
            await until(app, pilot, lambda: "plan v2 (operator replan)" in log_text(app), "the rest re-planned")
            assert "re-planning the rest of the mission" in log_text(app)
            await pilot.press("q")  # vehicles are armed: the console asks first
            await pilot.pause()
            await pilot.press("s")  # make them safe and quit
            await until(app, pilot, lambda: backend.closed and not app.is_running, "quit", timeout=30)
            assert any("leave (the console quits)" in e.text for e in backend.state.events)
        stub = backend.fault_source.stub
    assert stub._thread is None and not our_threads()


@pytest.mark.slow
@pytest.mark.timeout(90)
def test_gcs_demo_headless_plays_the_ir_camera_case_and_exits_cleanly():
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "gcs.cli",
            "demo",
            "--headless",
            "--speed",
            str(SCALE),
            "--fault",
            "ir-camera",
            "--max-seconds",
            "70",
        ],
        capture_output=True,
        text=True,
        timeout=85,
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert "Traceback" not in proc.stderr
    records = [json.loads(line) for line in proc.stdout.splitlines()]
    lost = [r for r in records if r["type"] == "event" and r.get("kind") == "service_lost"]
    assert lost and lost[0]["service"] == "cam_ir" and lost[0]["vehicle"] in ("a", "b")
    v2 = next(r for r in records if r["type"] == "plan" and r["version"] == 2)
    assert v2["tasks"]["stereo"]["recipe"] == "stereo-eo" and set(v2["uploaded"]) <= {"a", "b"}
    finished = next(r for r in records if r["type"] == "finished")
    assert finished["status"] == "complete"
    # the rovers c and d, armed in AUTO at their last item, are disarmed; the finished record is the last
    assert [r["type"] for r in records[-3:]] == ["disarmed", "disarmed", "finished"]
    assert "injected:" in proc.stderr and "gcs demo: mission complete" in proc.stderr


def test_export_svg_writes_the_timeline_and_the_team_plan(tmp_path, capsys):
    assert gcs_main(["export", str(PAPER), "--format", "svg", "--out", str(tmp_path), "--workers", "1"]) == 0
    written = capsys.readouterr().out.split()
    assert [p.rsplit("/", 1)[-1] for p in written] == ["stereo-survey.timeline.svg", "stereo-survey.hierarchy.svg"]
    ns = {"s": "http://www.w3.org/2000/svg"}
    timeline = ET.parse(tmp_path / "stereo-survey.timeline.svg").getroot()
    tasks = {r.get("data-task") for r in timeline.iterfind(".//s:rect", ns) if r.get("data-task")}
    assert tasks >= {"scout", "stereo", "rendezvous"}
    rows = {r.get("data-vehicle") for r in timeline.iterfind(".//s:rect", ns) if r.get("data-vehicle")}
    assert rows == {"a", "b", "c", "d"}
    tree = ET.parse(tmp_path / "stereo-survey.hierarchy.svg").getroot()
    labels = [t.text or "" for t in tree.iterfind(".//s:text", ns)]
    assert any(label.startswith("A ") for label in labels) and any(label.startswith("AA") for label in labels)


@pytest.mark.timeout(60)
async def test_upload_with_no_vehicle_answering_is_a_clear_error_not_a_hang(tmp_path):
    path, _ = mission_on_free_port(tmp_path, "paper-faults.yaml")
    backend = LiveBackend(path, load_mission(path), planner_config=CONFIG, wait=1.0)
    app = ConsoleApp(backend)
    async with app.run_test(size=(100, 30)) as pilot:
        await pilot.press("p")
        await until(app, pilot, lambda: app.state.schedule is not None, "a plan")
        await pilot.press("u")
        await until(app, pilot, lambda: "vehicles not found" in log_text(app), "the upload's error", timeout=30)
        assert backend.phase == "idle" and all(r.heartbeat_age is None for r in app.state.vehicles)
        await pilot.press("z")
        await until(app, pilot, lambda: "no mission is running" in log_text(app), "pause refused")
        await pilot.press("q")
        await until(app, pilot, lambda: backend.closed, "closed")
    assert not our_threads()


def _sample(cls):
    """An instance of a record class with a plain value of each field's type."""

    def value(f):
        t = str(f.type)
        for word, v in (("list", []), ("dict", {}), ("bool", True), ("int", 3), ("float", 1.5), ("str", "x")):
            if t.startswith(word) or t.startswith(f"{word}["):
                return v
        return None

    return cls(**{f.name: 1.0 if f.name == "time" else value(f) for f in dataclasses.fields(cls) if f.init})


def test_every_runner_record_reads_as_a_log_line_and_round_trips_through_its_json_line():
    classes = [c for cs in records.KINDS.values() for c in cs]
    assert len(classes) >= 39
    for cls in classes:
        r = _sample(cls)
        back = records.from_json(r.to_json())
        assert back == r and type(back) is cls, (cls, back)
        line = record_line(r)
        assert line is None or (len(line) == 3 and all(isinstance(x, str) for x in line)), (cls, line)
    # a line with fields missing (or of a type this version does not know) is kept as it was, and still worded
    for line in ({"type": "upload", "time": 1.0, "vehicle": "c"}, {"type": "something_new", "time": 1.0, "a": 1}):
        r = records.from_json(line)
        assert isinstance(r, records.OtherRecord) and r.to_json() == line
        assert record_line(r) == (
            line["type"],
            ", ".join(f"{k} {v}" for k, v in line.items() if k not in ("type", "time")),
            "info",
        )
    assert (
        record_line(
            records.Uploaded(
                time=2.0, vehicle="d", version=2, partial=True, first=4, items=3, ok=True, error=None, seconds=0.1
            )
        )[1]
        == "d: items 4–6 rewritten and verified (0.1 s)"
    )
    assert (
        record_line(records.FenceUploaded(time=0.0, vehicle="a", what="rally", items=2, ok=True, error=None))[1]
        == "a: rally points (2 items) uploaded and verified"
    )
    event = records.from_json(
        {
            "type": "event",
            "time": 2.0,
            "id": 1,
            "kind": "road_blocked",
            "vehicle": "d",
            "service": None,
            "task": None,
            "road": ["ford", "ridge"],
            "detail": "",
            "class": "unidentified",
            "event": None,
        }
    )
    assert isinstance(event, records.Detected)
    assert record_line(event)[1] == "event 1: d: road_blocked ford–ridge [unidentified]"
