"""The console map shows the geofence (inclusion + , exclusion #) and rally points (⊕), at 80×24 too; a mission
without them keeps the map it had."""

from __future__ import annotations

from dataclasses import replace

import pytest

from gcs.console.app import ConsoleApp
from gcs.console.map_view import KEEP_IN, KEEP_OUT, RALLY, draw_map, fence_outlines, rally_spots
from missions import load_mission
from tests.conftest import EXAMPLES
from tests.console.console_helpers import RecordingBackend, check_snapshot, fixed_state, screen_text


@pytest.fixture(scope="module")
def fenced():
    state = fixed_state()
    # the fenced example: b went round the village by the bridge
    return replace(
        state,
        mission=load_mission(EXAMPLES / "fence.yaml"),
        tracks={**state.tracks, "b": ((0.0, 0.0), (200.0, 250.0), (420.0, 260.0))},
    )


def test_the_map_draws_inclusion_and_exclusion_zones_and_rally_points(fenced):
    outlines = fence_outlines(fenced.mission)
    assert [inclusion for inclusion, _ in outlines] == [True, False] and len(outlines[1][1]) == 48
    assert len(rally_spots(fenced.mission)) == 2
    text = draw_map(fenced, 78, 18).plain
    lines = text.splitlines()
    assert lines[0].count(KEEP_IN) > 30 and lines[-3].count(KEEP_IN) > 30  # the survey area's north and south edges
    assert text.count(KEEP_OUT) >= 6  # the village
    assert text.count(RALLY) == 3  # two on the map, one in the legend
    assert f"{KEEP_IN}{KEEP_OUT} fence {RALLY} rally" in lines[-1]
    # the village lies between base and ridge, left of the bridge-ridge road's east end
    village = [(r, c) for r, line in enumerate(lines[:-2]) for c, ch in enumerate(line) if ch == KEEP_OUT]
    ridge_row = next(r for r, line in enumerate(lines) if "ridge" in line)
    base_row = next(r for r, line in enumerate(lines) if "base" in line)
    assert all(ridge_row < r < base_row for r, _ in village)
    # without a fence: no zone, no rally, the legend as before
    plain = draw_map(fixed_state(), 78, 18).plain
    assert KEEP_OUT not in plain and RALLY not in plain and "fence" not in plain


async def test_the_map_tab_at_80x24_shows_the_fence(fenced):
    app = ConsoleApp(RecordingBackend(fenced))
    app.animation_level = "none"
    async with app.run_test(size=(80, 24)) as pilot:
        await pilot.press("2")
        await pilot.pause()
        app.clear_notifications()
        await pilot.pause()
        text = screen_text(app)
    check_snapshot("screen_80x24_map_fence", text)
    assert text.count(KEEP_OUT) >= 3 and text.count(RALLY) == 3 and text.count(KEEP_IN) > 20
