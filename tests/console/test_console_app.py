"""Pilot tests of the operator console: start-up sizes, planning, selection, repairs, help, quit."""

from __future__ import annotations

from dataclasses import replace

import pytest

from gcs.console.app import ConsoleApp
from gcs.console.event_log import EventLog
from gcs.console.fault_screen import FaultScreen
from gcs.console.fleet_table import MEDIUM_FROM
from gcs.console.help_screen import HelpScreen
from gcs.console.items_view import ItemsView
from gcs.console.model import ConsoleBackend, UploadProgress, initial_state
from gcs.console.plan_only import PlanOnlyBackend
from gcs.console.team_plan import TeamPlanView
from gcs.console.timeline import Timeline
from gcs.console.upload_panel import UploadPanel
from missions import parse_mission
from missions.planner import PlannerConfig
from tests.console.console_helpers import PAPER, RecordingBackend, confirmed, fixed_state, paper, screen_text

CONFIG = PlannerConfig(workers=1, seed=0, time_limit=20)


def events_text(app: ConsoleApp) -> str:
    return "\n".join(e.text for e in app.query_one(EventLog).events)


async def settle(app: ConsoleApp, pilot) -> None:
    await app.workers.wait_for_complete()
    await pilot.pause()


@pytest.mark.parametrize("size", [(80, 24), (120, 40)])
async def test_console_starts_and_shows_every_vehicle(size):
    backend = PlanOnlyBackend(paper(), CONFIG)
    assert isinstance(backend, ConsoleBackend)
    app = ConsoleApp(backend)
    async with app.run_test(size=size) as pilot:
        await pilot.pause()
        text = screen_text(app)
        lines = text.splitlines()
        assert len(lines) == size[1] and max(len(line) for line in lines) <= size[0]
        for name, sysid in (("a", 1), ("b", 2), ("c", 3), ("d", 4)):
            # sysids, kinds and link URLs are shown when there is room for them
            start = [name, str(sysid)] if size[0] >= MEDIUM_FROM else [name, "—"]
            assert any(line.split()[:2] == start for line in lines), text
        head = next(line for line in lines if "vehicle" in line).split()
        assert head[head.index("alt") : head.index("heartbeat")] == ["alt", "m", "speed", "gps", "home", "m"]
        assert "○ none" in text  # health readable without colour
        assert "Timeline" in text and "p Plan" in text
        assert "press p to plan" in text


async def test_plan_fills_the_timeline_team_plan_and_items():
    app = ConsoleApp(PlanOnlyBackend(paper(), CONFIG))
    async with app.run_test(size=(80, 24)) as pilot:
        await pilot.press("p")
        await settle(app, pilot)
        assert app.state.schedule is not None and app.state.schedule.status in ("optimal", "feasible")
        text = screen_text(app)
        assert "[scout" in text and "[stereo" in text, text
        await pilot.press("3")  # a view gets the state when its tab is shown
        await pilot.pause()
        team = app.query_one(TeamPlanView)
        assert team.root is not None and team.root.label.startswith("A ")
        assert {n.label.split()[0] for n in team.root.walk()} >= {"A", "AA", "AB"}
        assert "optimal" in events_text(app)
        await pilot.press("4")
        await pilot.pause()
        assert "a: " in screen_text(app) and "TAKEOFF" in screen_text(app)


async def test_team_plan_node_shows_its_projection():
    app = ConsoleApp(RecordingBackend(fixed_state()))
    async with app.run_test(size=(120, 40)) as pilot:
        await pilot.press("3")
        await pilot.pause()
        app.query_one("#team-tree").focus()
        for _ in range(2):
            await pilot.press("down")
        await pilot.pause()
        text = str(app.query_one("#projection").render())
        assert "plan of AA" in text, text


async def test_replan_is_hinted_and_logged():
    app = ConsoleApp(PlanOnlyBackend(paper(), CONFIG))
    async with app.run_test(size=(80, 24)) as pilot:
        await pilot.press("p")
        await settle(app, pilot)
        await pilot.press("n")
        await settle(app, pilot)
        kinds = [e.kind for e in app.state.events]
        assert kinds.count("plan") == 1 and kinds.count("replan") == 1
        assert app.state.activity is None


async def test_fleet_actions_without_a_fleet_are_logged_not_crashing():
    app = ConsoleApp(PlanOnlyBackend(paper(), CONFIG))
    async with app.run_test(size=(80, 24)) as pilot:
        for key in ("s", "s", "u", "z", "r", "h", "H", "H", "t", "T", "T", "a", "x", "f"):  # s, H, T ask first
            await pilot.press(key)
            await settle(app, pilot)
        log = events_text(app)
        for what in ("upload", "start", "pause", "resume", "hold a", "hold all", "RTL a", "RTL all"):
            assert f"{what}: needs a live fleet" in log, log
        assert "no repair proposal is waiting" in log
        assert "faults are injected in `gcs demo`" in log
        assert app.is_running


async def test_infeasible_mission_is_an_error_line_not_a_crash():
    text = PAPER.read_text().replace("duration: [10, 20], reward: 5", "duration: [2000, 2000], reward: 5")
    text = text.replace("window: {start: [0, 900], end: [0, 1200]}", "window: {start: [0, 100], end: [0, 150]}")
    mission = parse_mission(
        text.replace("rendezvous:\n    at: goal", "rendezvous:\n    at: goal\n    window: {end: [0, 300]}")
    )
    app = ConsoleApp(PlanOnlyBackend(mission, CONFIG))
    async with app.run_test(size=(80, 24)) as pilot:
        await pilot.press("p")
        await settle(app, pilot)
        errors = [e for e in app.state.events if e.severity == "error"]
        assert errors and "no plan" in errors[0].text
        assert app.state.schedule is None and app.state.activity is None


async def test_selecting_a_vehicle_shows_its_items_with_the_current_one_marked():
    backend = RecordingBackend(fixed_state())
    app = ConsoleApp(backend)
    async with app.run_test(size=(120, 40)) as pilot:
        await pilot.press("4")
        await pilot.pause()
        items = app.query_one(ItemsView)
        assert items.vehicle == "a" and items.current == 8
        assert "▶ 8" in screen_text(app).replace("▶  ", "▶ ")
        app.query_one("#fleet").focus()
        await pilot.press("down")  # to b: its current item comes from its telemetry
        await pilot.pause()
        assert app.selected == "b"
        assert items.vehicle == "b" and items.current == 3
        assert items.items == backend.state.items["b"]
        assert "b: " in screen_text(app)


async def test_approve_and_reject_a_proposal_call_the_backend():
    backend = RecordingBackend(fixed_state())
    app = ConsoleApp(backend)
    async with app.run_test(size=(120, 40)) as pilot:
        await pilot.pause()
        assert "d: heartbeat late" in screen_text(app)  # a tall terminal keeps recent events in view
        await pilot.press("a")
        await settle(app, pilot)
        await pilot.press("x")
        await settle(app, pilot)
        await pilot.press("5")
        await pilot.pause()
        assert "objective -19.45 → -12.3" in screen_text(app)
        await pilot.click("#approve")
        await settle(app, pilot)
        await pilot.click("#reject")
        await settle(app, pilot)
        assert backend.calls == [("approve", "r1"), ("reject", "r1"), ("approve", "r1"), ("reject", "r1")]


async def test_a_decided_proposal_has_no_buttons_and_a_new_one_is_announced():
    backend = RecordingBackend(fixed_state())
    app = ConsoleApp(backend)
    async with app.run_test(size=(120, 40)) as pilot:
        await pilot.press("5")
        decided = replace(backend.state.proposals[0], status="approved")
        backend.publish(replace(backend.state, proposals=(decided,)))
        await pilot.pause()
        assert not app.query("#approve") and "APPROVED" in screen_text(app)
        fresh = replace(decided, id="r2", status="pending", summary="stereo by a and d")
        backend.publish(replace(backend.state, proposals=(decided, fresh)))
        await pilot.pause()
        assert len(app.query("#approve")) == 1
        assert "repair r2: stereo by a and d" in screen_text(app)  # the toast


async def test_vehicle_and_fleet_actions_target_the_selection_or_everyone():
    backend = RecordingBackend(fixed_state(), faults=("camera-loss", "link-loss"))
    app = ConsoleApp(backend)
    async with app.run_test(size=(120, 40)) as pilot:
        for key in ("p", "u", "s", "s", "z", "r", "h", "H", "H", "t", "T", "T", "n", "m"):  # s, H, T: asked, again
            await pilot.press(key)
            await settle(app, pilot)
        await pilot.press("f")
        await pilot.pause()
        assert isinstance(app.screen, FaultScreen)
        await pilot.press("down", "enter")
        await settle(app, pilot)
        assert backend.calls == [
            ("plan",),
            ("upload",),
            ("start",),
            ("pause",),
            ("resume",),
            ("hold", "a"),
            ("hold", None),
            ("rtl", "a"),
            ("rtl", None),
            ("replan",),
            ("auto", True),
            ("fault", "link-loss"),
        ]
        panel = app.query_one(UploadPanel)
        assert panel.has_class("-active") and len(panel.children) == 2


async def test_a_refused_action_is_an_error_line():
    backend = RecordingBackend(initial_state(paper()), fail=frozenset({"start"}))
    app = ConsoleApp(backend)
    async with app.run_test(size=(80, 24)) as pilot:
        await confirmed(app, pilot, "s")
        await settle(app, pilot)
        rows = app.query_one(EventLog).events
        assert rows[-1].severity == "error" and "refused by the test backend" in rows[-1].text
        assert app.is_running


async def test_command_palette_offers_every_action_and_the_faults():
    app = ConsoleApp(RecordingBackend(fixed_state(), faults=("camera-loss",)))
    async with app.run_test(size=(80, 24)):
        titles = {c.title for c in app.get_system_commands(app.screen)}
        for title in (
            "Plan the mission",
            "Upload every vehicle's items",
            "Start the mission (asks first)",
            "Pause the mission",
            "Resume the mission",
            "Hold every vehicle (asks first)",
            "RTL the selected vehicle",
            "Replan the remaining mission",
            "Approve the oldest pending repair",
            "Reject the oldest pending repair",
            "Toggle automatic repair",
            "Inject fault: camera-loss",
        ):
            assert title in titles


async def test_help_screen_lists_the_keys_and_closes():
    app = ConsoleApp(RecordingBackend(fixed_state()))
    async with app.run_test(size=(80, 24)) as pilot:
        await pilot.press("question_mark")
        await pilot.pause()
        assert isinstance(app.screen, HelpScreen)
        text = screen_text(app)
        assert "Hold every vehicle" in text and "Plan the mission" in text
        await pilot.press("escape")
        await pilot.pause()
        assert not isinstance(app.screen, HelpScreen)


async def test_now_line_follows_the_state_not_the_clock():
    backend = RecordingBackend(fixed_state())
    app = ConsoleApp(backend)
    async with app.run_test(size=(80, 24)) as pilot:
        await pilot.pause()
        before = str(app.query_one(Timeline).render())
        assert "now 120 s" in before
        backend.publish(replace(backend.state, now=180.0))
        await pilot.pause()
        after = str(app.query_one(Timeline).render())
        assert "now 180 s" in after and after != before


async def test_quit_is_clean_and_closes_the_backend():
    backend = RecordingBackend(fixed_state())
    app = ConsoleApp(backend)
    async with app.run_test(size=(80, 24)) as pilot:
        await pilot.press("q")
        await pilot.pause()
        await pilot.press("l")  # the vehicles are armed: quit leaving them as they are
        await settle(app, pilot)
    assert backend.closed and ("leave",) not in backend.calls
    assert app.return_code == 0


async def test_uploads_in_the_state_show_a_bar_per_vehicle_and_failures():
    backend = RecordingBackend(fixed_state())
    app = ConsoleApp(backend)
    async with app.run_test(size=(100, 30)) as pilot:
        uploads = {"c": UploadProgress(done=4, total=9), "d": UploadProgress(done=2, total=9, failed="no reply")}
        backend.publish(replace(backend.state, uploads=uploads))
        await pilot.pause()
        text = screen_text(app)
        assert "upload c" in text and "44%" in text
        assert "✗ d: no reply" in text


async def test_a_px4_vehicle_shows_the_plans_home_item_as_not_sent():
    # PX4 takes item 0 as the first waypoint, so the plan's home is never uploaded to it (vehicles.firmware.px4)
    state = fixed_state()
    rows = tuple(replace(r, firmware="PX4", items_from=1) if r.name == "b" else r for r in state.vehicles)
    app = ConsoleApp(RecordingBackend(replace(state, vehicles=rows)))
    async with app.run_test(size=(200, 40)) as pilot:
        await pilot.press("4")
        app.query_one("#fleet").focus()
        await pilot.press("down")
        await pilot.pause()
        items = app.query_one(ItemsView)
        assert items.vehicle == "b" and items.items_from == 1
        text = screen_text(app)
        held = len(state.items["b"]) - 1
        assert f"b: {held} items (item 0, the plan's home, not sent)" in text
        home_row = next(line for line in text.splitlines() if "not sent: the plan's home" in line)
        assert home_row.split()[0] == "0"
        await pilot.press("up")  # an ArduPilot vehicle keeps its home in item 0: nothing is said
        await pilot.pause()
        assert "not sent" not in screen_text(app)
