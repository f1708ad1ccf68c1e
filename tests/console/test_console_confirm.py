"""Issue 22, the operator's part: `s` and the fleet-wide H / T / L / D ask first, saying what will happen and
to whom; only the same key again (or enter on that answer) goes ahead; escape, enter on cancel or another key
does nothing. The one-vehicle keys act at once, as before."""

from __future__ import annotations

from dataclasses import replace

import pytest

from gcs.console.app import ConsoleApp
from gcs.console.choice_screen import ChoiceScreen
from gcs.console.confirmations import fleet_question, start_question
from gcs.console.model import initial_state
from tests.console.console_helpers import RecordingBackend, fixed_state, paper, screen_text

# key -> (the backend call it makes for every vehicle, words the question must hold at 100x30)
FLEET = {
    "H": (
        ("hold", None),
        ("Hold every vehicle (a, b, c, d)?", "Copters a, b switch to BRAKE", "rovers c, d switch to HOLD"),
    ),
    "T": (("rtl", None), ("RTL every vehicle (a, b, c, d)?", "goes back to its home", "copters a, b fly back")),
    "L": (("land", None), ("Land every vehicle (a, b, c, d)?", "Copters a, b land where", "rovers c, d hold, then")),
    "D": (
        ("disarm", None),
        (
            "Disarm every vehicle (a, b, c, d)?",
            "except copters a, b, which are flying",
        ),
    ),
}


async def settle(app: ConsoleApp, pilot) -> None:
    await app.workers.wait_for_complete()
    await pilot.pause()


def question(app: ConsoleApp) -> str:
    """The question on screen and its answers."""
    screen = app.screen
    assert isinstance(screen, ChoiceScreen)
    shown = " ".join(screen_text(app).split())
    assert screen.question.split()[0] in shown and "cancel" in shown
    return " ".join([screen.question, *(c.label for c in screen.choices)])


async def test_start_says_what_it_will_do_to_whom_and_waits_for_s_again():
    backend = RecordingBackend(fixed_state())
    app = ConsoleApp(backend)
    async with app.run_test(size=(100, 30)) as pilot:
        for cancel in ("escape", "enter", "x"):  # escape, enter on the highlighted answer (cancel), another key
            await pilot.press("s")
            await pilot.pause()
            text = question(app)
            assert "Start the mission with a, b, c, d?" in text
            assert "armed and switched to AUTO: copters a, b take off" in text
            await pilot.press(cancel)
            await settle(app, pilot)
            if isinstance(app.screen, ChoiceScreen):
                await pilot.press("escape")
                await settle(app, pilot)
            assert backend.calls == [], cancel
        await pilot.press("s")
        await pilot.pause()
        await pilot.press("s")
        await settle(app, pilot)
        assert backend.calls == [("start",)] and not isinstance(app.screen, ChoiceScreen)


async def test_start_before_any_plan_says_so_in_the_question():
    app = ConsoleApp(RecordingBackend(initial_state(paper())))
    async with app.run_test(size=(100, 30)) as pilot:
        await pilot.press("s")
        await pilot.pause()
        assert "(none yet: plan first, p)" in question(app)


@pytest.mark.parametrize("key", sorted(FLEET))
async def test_a_fleet_wide_key_says_what_each_vehicle_will_do_and_waits_for_the_same_key(key):
    call, words = FLEET[key]
    backend = RecordingBackend(fixed_state())
    app = ConsoleApp(backend)
    async with app.run_test(size=(100, 30)) as pilot:
        await pilot.press(key)
        await pilot.pause()
        text = question(app)
        for w in words:
            assert w in text, text
        await pilot.press("escape")
        await settle(app, pilot)
        assert backend.calls == []
        await pilot.press(key)
        await pilot.pause()
        await pilot.press("down", "enter")  # the highlighted answer moved to the one that goes ahead
        await settle(app, pilot)
        assert backend.calls == [call]


async def test_one_vehicle_keys_do_not_ask():
    backend = RecordingBackend(fixed_state())
    app = ConsoleApp(backend)
    async with app.run_test(size=(80, 24)) as pilot:
        for key in "htld":
            await pilot.press(key)
            await settle(app, pilot)
            assert not isinstance(app.screen, ChoiceScreen)
        assert backend.calls == [("hold", "a"), ("rtl", "a"), ("land", "a"), ("disarm", "a")]


def test_the_questions_follow_the_fleet_not_fixed_words():
    state = fixed_state()
    mission = state.mission
    rovers_only = [r for r in state.vehicles if mission.vehicles[r.name].kind == "rover"]
    narrowed = replace(state, vehicles=tuple(rovers_only), items={r.name: state.items[r.name] for r in rovers_only})
    assert "take off" not in start_question(narrowed).text and "with c, d?" in start_question(narrowed).text
    land = fleet_question(narrowed, "land").text
    assert "copters" not in land and "Rovers c, d hold, then disarm" in land
    grounded = replace(state, vehicles=tuple(replace(r, altitude=0.2) for r in state.vehicles))
    assert "except" not in fleet_question(grounded, "disarm").text
