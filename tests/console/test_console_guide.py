"""The console's go-to key (g: a target for the selected vehicle) and its answer to a peer conflict (c: the
addresses claiming a vehicle before its first upload, the one picked accepted): Pilot against a recording
backend, then c on a live fleet over real UDP with an impostor bound first (issue 24, 2)."""

from __future__ import annotations

import pytest

from gcs.console.app import ConsoleApp
from gcs.console.choice_screen import ChoiceScreen
from gcs.console.live import LiveBackend
from gcs.console.target_screen import TargetScreen
from gcs.execution.guided import GotoTarget
from missions.loader import load_mission
from missions.planner import PlannerConfig
from sitl_stub.fleet import StubFleet
from tests.conftest import until
from tests.console.console_helpers import RecordingBackend, app_until, fixed_state, log_text, screen_text
from tests.integration.conftest import mission_on_free_port
from tests.integration.test_run_impostor import Impostor
from vehicles.geo import to_latlon

SCALE = 20


async def test_g_asks_for_a_target_and_guides_the_selected_vehicle_there():
    backend = RecordingBackend(fixed_state())
    mission = backend.state.mission
    app = ConsoleApp(backend)
    async with app.run_test(size=(120, 40)) as pilot:
        await pilot.pause()
        point = sorted(mission.map.points)[-1]
        await pilot.press("g")
        await pilot.pause()
        assert isinstance(app.screen, TargetScreen) and "Guide a to" in screen_text(app)
        await pilot.press(*point, "space", "3", "0", "enter")
        await until(lambda: backend.calls, 10, "the go-to sent")
        await pilot.press("g")
        await pilot.pause()
        await pilot.press(*"alt 45", "enter")
        await until(lambda: len(backend.calls) == 2, 10, "the altitude change sent")
        await pilot.press("g")
        await pilot.pause()
        await pilot.press(*"nowhere", "enter")
        await pilot.pause()
        await pilot.press("g")
        await pilot.pause()
        await pilot.press("escape")
        await pilot.pause()
    lat, lon = to_latlon(mission.origin.lat, mission.origin.lon, *mission.map.points[point])
    assert backend.calls == [
        ("goto", "a", GotoTarget(lat=lat, lon=lon, alt=30.0)),
        ("goto", "a", GotoTarget(alt=45.0)),
    ], "a bad target and escape send nothing"
    assert "not a point: 'nowhere'" in log_text(app)


async def test_c_lists_the_claimants_and_accepts_the_one_picked():
    backend = RecordingBackend(fixed_state())
    app = ConsoleApp(backend)
    async with app.run_test(size=(120, 40)) as pilot:
        await pilot.press("c")
        await pilot.pause()
        assert not isinstance(app.screen, ChoiceScreen) and "no address claims" in log_text(app)
        backend.claims = [("a", "127.0.0.1:5001", "127.0.0.1:5002")]
        await pilot.press("c")
        await pilot.pause()
        assert isinstance(app.screen, ChoiceScreen)
        text = screen_text(app)
        assert "a is at 127.0.0.1:5001 (heard first)" in text and "a is at 127.0.0.1:5002 (the other" in text
        await pilot.press("2")
        await until(lambda: backend.calls, 10, "the answer sent")
    assert backend.calls == [("accept", "a", "127.0.0.1:5002")]


@pytest.mark.slow
@pytest.mark.timeout(150)
async def test_c_answers_a_peer_conflict_on_a_live_fleet_and_the_upload_goes_to_the_real_vehicle(tmp_path):
    path, port = mission_on_free_port(tmp_path, "paper.yaml")
    mission = load_mission(path)
    backend = LiveBackend(path, mission, time_scale=SCALE, planner_config=PlannerConfig(workers=1, seed=0))
    app = ConsoleApp(backend)
    impostor = Impostor(port)
    try:
        async with app.run_test(size=(120, 40)) as pilot:
            await app_until(app, pilot, lambda: "HEARTBEAT" in impostor.kinds(), "the impostor bound first", 60)
            with StubFleet.from_mission_file(path, speedup=SCALE, ready_after=0.5).run_in_thread() as stub:
                await pilot.press("p")
                await app_until(app, pilot, lambda: app.state.schedule is not None, "a plan", 60)
                await pilot.press("u")
                await app_until(app, pilot, lambda: backend.claimants(), "a's upload held for the operator", 60)
                [(vehicle, bound, real)] = backend.claimants()
                assert (vehicle, bound) == ("a", impostor.address)
                await pilot.press("c")
                await pilot.pause()
                assert isinstance(app.screen, ChoiceScreen)
                assert f"a is at {real} (the other claimant)" in screen_text(app)
                await pilot.press("2")
                await app_until(app, pilot, lambda: backend.phase == "on_board", "every plan on board", 60)
                assert len(stub.state(1).mission) == len(app.state.items["a"]), "the real a holds its items"
                assert "now heard at" in log_text(app)
    finally:
        impostor.close()
    sent = impostor.kinds()
    assert not sent & {"MISSION_COUNT", "MISSION_ITEM_INT", "MISSION_WRITE_PARTIAL_LIST", "SET_MODE"}, sent
