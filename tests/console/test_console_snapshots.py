"""Snapshot tests: the main screens and widgets rendered from one fixed ConsoleState, as plain text.

The texts under tests/console/snapshots/ were written once and reviewed; UPDATE_SNAPSHOTS=1 rewrites
them after an intended change. Plain text is also the "readable without colour" check.
"""

from __future__ import annotations

import pytest

from gcs.console.app import TABS, ConsoleApp
from gcs.console.map_view import draw_map
from gcs.console.timeline import draw_timeline
from tests.console.console_helpers import RecordingBackend, check_snapshot, fixed_state, screen_text


@pytest.fixture(scope="module")
def state():
    return fixed_state()


async def test_main_screens_at_100x30(state):
    app = ConsoleApp(RecordingBackend(state))
    app.animation_level = "none"
    async with app.run_test(size=(100, 30)) as pilot:
        for i, (tab, _name) in enumerate(TABS):
            await pilot.press(str(i + 1))
            await pilot.pause()
            app.clear_notifications()
            await pilot.pause()
            check_snapshot(f"screen_100x30_{tab.removeprefix('tab-')}", screen_text(app))


async def test_timeline_screen_at_80x24(state):
    app = ConsoleApp(RecordingBackend(state))
    app.animation_level = "none"
    async with app.run_test(size=(80, 24)) as pilot:
        app.clear_notifications()
        await pilot.pause()
        check_snapshot("screen_80x24_timeline", screen_text(app))


def test_map_canvas(state):
    text = draw_map(state, 60, 16, selected="d").plain
    check_snapshot("map_60x16", text + "\n")
    assert "x" in text  # the blocked ford-ridge road
    for marker in "ABCD":  # live positions: upper case
        assert marker in text


def test_map_before_any_plan_shows_vehicles_at_their_start(state):
    from gcs.console.model import initial_state

    text = draw_map(initial_state(state.mission), 60, 12).plain
    assert text.count("o") >= len(state.mission.map.points)
    assert all(v in text for v in "abcd")  # planned (lower case) at base


def test_timeline_chart(state):
    text = draw_timeline(state, 90).plain
    check_snapshot("timeline_90", text + "\n")
    lines = text.splitlines()
    assert any(line.startswith("c ") and "!" in line for line in lines)  # reach_ridge late
    assert "now 120 s" in lines[-1]
    assert all("│" in line or "!" in line or "[" in line for line in lines[1:-1])  # the now-line crosses every lane


def test_a_road_found_blocked_during_execution_is_marked(state):
    from dataclasses import replace

    before = draw_map(state, 60, 16).plain.count("x")
    after = draw_map(replace(state, blocked=(("goal", "ridge"),)), 60, 16).plain.count("x")
    assert after > before + 3
