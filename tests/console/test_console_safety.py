"""The console's safety keys (hold, RTL, land, disarm of the selected vehicle or all), asking before quitting
with armed vehicles, and a rejected repair's vehicles left holding with a question, at 80x24: with a recording
backend, and on stub vehicles over real UDP in every state (running, after the mission ended)."""

from __future__ import annotations

import pytest

from gcs.console.app import ConsoleApp
from gcs.console.choice_screen import ChoiceScreen
from gcs.console.fleet_table import FleetTable
from gcs.console.help_screen import HelpScreen
from gcs.console.live import LiveBackend
from gcs.console.model import initial_state
from missions.loader import load_mission
from missions.planner import PlannerConfig
from sitl_stub.fleet import StubFleet
from tests.console.console_helpers import (
    RecordingBackend,
    confirmed,
    fixed_state,
    log_text,
    paper,
    screen_text,
)
from tests.console.console_helpers import app_until as until
from tests.integration.conftest import mission_on_free_port

SCALE = 20
CONFIG = PlannerConfig(workers=1, seed=0, time_limit=20)


async def settle(app: ConsoleApp, pilot) -> None:
    await app.workers.wait_for_complete()
    await pilot.pause()


async def test_land_and_disarm_keys_target_the_selection_or_everyone_and_are_in_help_and_palette():
    backend = RecordingBackend(fixed_state())
    app = ConsoleApp(backend)
    async with app.run_test(size=(80, 24)) as pilot:
        for key in ("l", "L", "L", "d", "D", "D"):  # L and D ask first; the same key again goes ahead
            await pilot.press(key)
            await settle(app, pilot)
        assert backend.calls == [("land", "a"), ("land", None), ("disarm", "a"), ("disarm", None)]
        titles = {c.title for c in app.get_system_commands(app.screen)}
        assert {
            "Land the selected vehicle (a rover holds, then disarms)",
            "Disarm every vehicle (not the copters flying; asks first)",
            "Hold the selected vehicle (the mission's reaction mode)",
            "RTL every vehicle (asks first)",
        } <= titles
        await pilot.press("question_mark")
        await pilot.pause()
        assert isinstance(app.screen, HelpScreen)
        assert "Land the selected vehicle" in str(app.screen.query_one("#help-text").render())


async def test_force_disarm_asks_first_and_only_d_in_the_question_sends_it():
    backend = RecordingBackend(fixed_state())
    app = ConsoleApp(backend)
    async with app.run_test(size=(80, 24)) as pilot:
        await pilot.press("K")
        await pilot.pause()
        assert isinstance(app.screen, ChoiceScreen)
        text = screen_text(app)
        assert "Force-disarm a? Its motors stop at once: a flying copter falls." in text
        assert "force-disarm a (MAV_CMD_COMPONENT_ARM_DISARM, 21196)" in text
        for cancel in ("escape", "enter", "d"):  # escape, the highlighted answer (cancel), another key
            await pilot.press(cancel)
            await settle(app, pilot)
            if isinstance(app.screen, ChoiceScreen):
                await pilot.press("escape")
                await settle(app, pilot)
            assert not isinstance(app.screen, ChoiceScreen) and backend.calls == [], cancel
            await pilot.press("K")
            await pilot.pause()
        await pilot.press("D")
        await settle(app, pilot)
        assert backend.calls == [("force-disarm", "a")]
        assert "Force-disarm the selected vehicle, even flying (asks first: D to confirm)" in {
            c.title for c in app.get_system_commands(app.screen)
        }


async def test_quit_with_armed_vehicles_asks_first_and_can_make_them_safe():
    backend = RecordingBackend(fixed_state())  # a, b, c, d armed
    app = ConsoleApp(backend)
    async with app.run_test(size=(80, 24)) as pilot:
        await pilot.press("q")
        await pilot.pause()
        assert isinstance(app.screen, ChoiceScreen)
        text = screen_text(app)
        assert "a, b, c, d are armed. Quit?" in text and "make them safe and quit" in text
        await pilot.press("escape")  # cancel: nothing happens
        await pilot.pause()
        assert not isinstance(app.screen, ChoiceScreen) and app.is_running and not backend.closed
        await pilot.press("q")
        await pilot.pause()
        await pilot.press("s")
        await settle(app, pilot)
    assert backend.calls == [("leave",)] and backend.closed


async def test_quit_without_armed_vehicles_does_not_ask():
    backend = RecordingBackend(initial_state(paper()))
    app = ConsoleApp(backend)
    async with app.run_test(size=(80, 24)) as pilot:
        await pilot.press("q")
        await settle(app, pilot)
    assert backend.closed and not backend.calls


async def test_a_rejected_repair_leaves_its_vehicles_holding_and_asks_what_to_do():
    backend = RecordingBackend(fixed_state())
    backend.holding = ("c", "d")
    app = ConsoleApp(backend)
    async with app.run_test(size=(80, 24)) as pilot:
        await pilot.press("x")
        await settle(app, pilot)
        assert isinstance(app.screen, ChoiceScreen)
        assert "Repair r1 rejected: c, d keep holding" in screen_text(app)
        await pilot.press("t")
        await settle(app, pilot)
        assert backend.calls == [("reject", "r1"), ("rtl", "c"), ("rtl", "d")]
        backend.calls.clear()
        await pilot.press("x")
        await settle(app, pilot)
        await pilot.press("h")  # keep holding: nothing sent, said in the log
        await settle(app, pilot)
        assert backend.calls == [("reject", "r1")] and "c, d keep holding" in log_text(app)


@pytest.mark.slow
@pytest.mark.timeout(150)
async def test_on_stub_vehicles_the_safety_keys_work_running_and_after_the_mission_ended(tmp_path):
    path, _ = mission_on_free_port(tmp_path, "paper-faults.yaml")
    mission = load_mission(path)
    with StubFleet.from_mission_file(path, speedup=SCALE, ready_after=0.5).run_in_thread() as stub:
        backend = LiveBackend(path, mission, time_scale=SCALE, planner_config=CONFIG)
        app = ConsoleApp(backend)
        try:
            async with app.run_test(size=(80, 24)) as pilot:
                await until(
                    app,
                    pilot,
                    lambda: all(r.heartbeat_age is not None for r in app.state.vehicles),
                    "every vehicle heard",
                )
                # before any plan or upload: the keys answer for each vehicle, not "not available"
                await confirmed(app, pilot, "H")
                await until(app, pilot, lambda: "hold (console):" in log_text(app), "hold before the start")
                assert "nothing to do: not armed" in log_text(app) and "not available" not in log_text(app)
                await pilot.press("p")
                await until(app, pilot, lambda: app.state.schedule is not None, "a plan")
                await confirmed(app, pilot, "s")  # uploads, then starts
                await until(
                    app,
                    pilot,
                    lambda: stub.state(1).armed and stub.state(1).position.alt > 5 and app.state.now is not None,
                    "a flying",
                    timeout=60,
                )
                assert app.selected == "a"
                # flying copter b refuses a plain disarm; the forced one (K, then D) stops its motors in the air
                await until(app, pilot, lambda: stub.state(2).armed and stub.state(2).position.alt > 5, "b flying")
                app.query_one(FleetTable).focus()
                await pilot.press("down")
                await until(app, pilot, lambda: app.selected == "b", "b selected")
                await pilot.press("d")
                await until(app, pilot, lambda: "disarm (console): b refused: flying" in log_text(app), "refused")
                assert stub.state(2).armed
                await pilot.press("K")
                await pilot.pause()
                await pilot.press("D")
                await until(app, pilot, lambda: not stub.state(2).armed, "b force-disarmed")
                await until(app, pilot, lambda: "disarm (console): b disarmed (forced)" in log_text(app), "said so")
                await pilot.press("up")
                await until(app, pilot, lambda: app.selected == "a", "a selected again")
                await pilot.press("t")  # RTL a
                await until(app, pilot, lambda: stub.state(1).mode_name == "RTL", "a in RTL")
                await pilot.press("z")  # pause: a copter in RTL is skipped, said why, not MAV_RESULT_FAILED
                await until(app, pilot, lambda: "a skipped" in log_text(app), "the pause")
                assert "MAV_RESULT_FAILED" not in log_text(app)
                await pilot.press("r")
                await confirmed(
                    app, pilot, "L"
                )  # land everyone: copters LAND, rovers hold and disarm; the mission ends
                await until(app, pilot, lambda: "mission aborted" in log_text(app), "the mission ended")
                await until(
                    app, pilot, lambda: not stub.state(3).armed and not stub.state(4).armed, "the rovers disarmed"
                )
                assert stub.state(3).mode_name == "HOLD"
                # after the mission ended, the keys still act on the vehicles
                before = log_text(app).count("rtl (console):")
                await confirmed(app, pilot, "T")
                await until(app, pilot, lambda: log_text(app).count("rtl (console):") > before, "RTL after the end")
                assert "no mission is running" not in log_text(app)
                if any(r.armed for r in app.state.vehicles):
                    await pilot.press("q")
                    await pilot.pause()
                    assert isinstance(app.screen, ChoiceScreen)
                    await pilot.press("s")
                else:
                    await pilot.press("q")
                await until(app, pilot, lambda: backend.closed, "closed", timeout=30)
        finally:
            backend.shutdown()
        copters = [stub.state(s) for s in (1, 2)]
        assert all(not c.armed or c.mode_name in ("LAND", "RTL") for c in copters)
