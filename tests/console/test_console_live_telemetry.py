"""The console on stub vehicles over real UDP: the telemetry columns fill in from the vehicles' own messages
(GLOBAL_POSITION_INT, GPS_RAW_INT, HOME_POSITION), their STATUSTEXTs reach the Messages tab and the log, and
a vehicle that refuses to arm says why there."""

from __future__ import annotations

import pytest

from gcs.console.app import ConsoleApp
from gcs.console.live import LiveBackend
from gcs.console.messages_view import MessagesView
from missions.loader import load_mission
from missions.planner import PlannerConfig
from sitl_stub.fleet import StubFleet
from tests.console.console_helpers import app_until as until
from tests.console.console_helpers import confirmed, log_text, screen_text
from tests.integration.conftest import mission_on_free_port
from vehicles.link import ProtocolTimeouts

SCALE = 10
CONFIG = PlannerConfig(workers=1, seed=0, time_limit=20)


@pytest.mark.slow
@pytest.mark.timeout(90)
@pytest.mark.parametrize("size", [(80, 24), (120, 40)])
async def test_the_fleet_table_fills_in_from_the_vehicles_telemetry(tmp_path, size):
    path, _ = mission_on_free_port(tmp_path, "paper.yaml")
    mission = load_mission(path)
    with StubFleet.from_mission_file(path, speedup=SCALE, ready_after=0.5).run_in_thread():
        backend = LiveBackend(path, mission, time_scale=SCALE, planner_config=CONFIG)
        app = ConsoleApp(backend)
        try:
            async with app.run_test(size=size) as pilot:

                def filled() -> bool:
                    return all(
                        r.gps_fix == "3D"
                        and r.satellites is not None
                        and r.altitude is not None
                        and r.ground_speed is not None
                        and r.home_distance is not None
                        and r.home is not None
                        for r in app.state.vehicles
                    )

                await until(app, pilot, filled, "every vehicle's telemetry")
                for r in app.state.vehicles:
                    assert r.satellites == 10 and abs(r.altitude) < 1 and r.ground_speed < 0.5
                    assert r.home_distance < 2  # on the ground where it started

                def shown() -> bool:  # the table redraws (and widens its columns) after the state changes
                    rows = [line.split() for line in screen_text(app).splitlines()]
                    return all(any(r[:1] == [n] and "3D" in r and "10" in r for r in rows) for n in mission.vehicles)

                await until(app, pilot, shown, "the fleet table showing every vehicle's fix", timeout=20)
                text = screen_text(app)
                for name in mission.vehicles:
                    row = next(line.split() for line in text.splitlines() if line.split()[:1] == [name])
                    assert "3D" in row and "10" in row and "—" not in row[row.index("3D") - 3 : row.index("3D")], row
                await pilot.press("q")
                await until(app, pilot, lambda: backend.closed, "closed", timeout=20)
        finally:
            backend.shutdown()


@pytest.mark.slow
@pytest.mark.timeout(120)
async def test_a_fleet_with_no_position_estimate_is_not_started_and_says_why_in_the_log_and_the_messages_tab(tmp_path):
    path, _ = mission_on_free_port(tmp_path, "paper.yaml")
    mission = load_mission(path)
    # no position estimate ever: ArduPilot's copter refuses to arm ("Need Position Estimate") and nags
    with StubFleet.from_mission_file(path, speedup=SCALE, ready_after=1e6).run_in_thread():
        backend = LiveBackend(
            path,
            mission,
            time_scale=SCALE,
            planner_config=CONFIG,
            timeouts=ProtocolTimeouts(arm_timeout=3.0),
            ready=5.0,
        )
        app = ConsoleApp(backend)
        try:
            async with app.run_test(size=(80, 24)) as pilot:
                await until(
                    app,
                    pilot,
                    lambda: any(m.text == "PreArm: Need Position Estimate" for m in app.state.messages),
                    "the pre-arm nag",
                )
                nag = next(m for m in app.state.messages if m.text == "PreArm: Need Position Estimate")
                assert nag.vehicle in ("a", "b") and nag.severity == "CRITICAL" and nag.level == "error"
                assert "PreArm: Need Position Estimate" in log_text(app)  # the log has every message too
                assert all(r.gps_fix == "no fix" for r in app.state.vehicles if r.gps_fix is not None)
                await pilot.press("p")
                await until(app, pilot, lambda: app.state.schedule is not None, "a plan")
                # uploads, then holds every vehicle on the ground for a position estimate: none comes, so
                # nothing is armed and the start fails saying why (a PX4 quad would otherwise take off alone)
                await confirmed(app, pilot, "s")
                await until(app, pilot, lambda: "no position estimate" in log_text(app), "the failed start", timeout=60)
                failed = next(e for e in app.events() if "no position estimate" in e.text)
                assert failed.severity == "error" and "no vehicle started" in failed.text
                await pilot.press("6")
                await pilot.pause()
                text = screen_text(app)
                assert any(m.text == "PreArm: Need Position Estimate" for m in app.query_one(MessagesView).messages)
                assert "CRITICAL  PreArm: Need Position Estimate" in text
                await pilot.press("q")
                await until(app, pilot, lambda: backend.closed, "closed", timeout=20)
        finally:
            backend.shutdown()
