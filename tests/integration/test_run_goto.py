"""Guided go-to from `gcs run`'s stdin (issue 22) over real UDP on 127.0.0.1 against stub vehicles: the
vehicle is switched to GUIDED and sent to the point, the team plan holds it and a repair is proposed, a
record for each; an altitude change; bad targets refused in one line."""

from __future__ import annotations

import math

import pytest

from missions.loader import load_mission
from tests.conftest import wait
from tests.integration.conftest import mission_on_free_port
from tests.integration.test_run_safety import SYSID, Run, stub
from vehicles.geo import to_latlon, to_local

pytestmark = [pytest.mark.slow, pytest.mark.timeout(150)]


def metres(state, lat: float, lon: float) -> float:
    """The stub vehicle's distance to a point (m, in the mission's local frame)."""
    e1, n1 = to_local(lat, lon, state.position.lat, state.position.lon)
    return math.hypot(e1, n1)


def test_goto_a_map_point_then_an_altitude_holds_the_copter_and_proposes_a_repair(tmp_path):
    path, _ = mission_on_free_port(tmp_path, "paper-faults.yaml")
    mission = load_mission(path)
    with stub(path) as fleet:
        run = Run(path, tmp_path)
        run.wait_for(lambda r: r["type"] == "firing" and "scout" in r["started"])
        run.say("goto a nowhere 30")  # refused in one line: no record, nothing sent
        run.say("alt c 10")  # a rover has no altitude
        run.say("goto a hill 30")
        went = run.wait_for(lambda r: r["type"] == "goto" and r["vehicle"] == "a")
        held = run.wait_for(lambda r: r["type"] == "operator" and r["command"] == "goto")
        asked = run.wait_for(lambda r: r["type"] == "replan_request" and "go-to a" in r["why"])
        lat, lon = to_latlon(mission.origin.lat, mission.origin.lon, *mission.map.points["hill"])
        wait(lambda: fleet.state(SYSID["a"]).mode_name == "GUIDED", what="a in GUIDED")
        wait(lambda: metres(fleet.state(SYSID["a"]), lat, lon) < 3.0, timeout=60, what="a at the hill")
        wait(lambda: abs(fleet.state(SYSID["a"]).position.alt - 30.0) < 1.0, timeout=30, what="a at 30 m")
        run.say("alt a 45")
        climbed = run.wait_for(lambda r: r["type"] == "goto" and r["vehicle"] == "a" and r["alt"] == 45.0)
        wait(lambda: abs(fleet.state(SYSID["a"]).position.alt - 45.0) < 1.0, timeout=30, what="a at 45 m")
        still = metres(fleet.state(SYSID["a"]), lat, lon)
        repaired = run.wait_for(lambda r: r["type"] == "plan" and r["version"] >= 2 and "go-to a" in r["why"])
        kept = fleet.state(SYSID["a"]).mode_name  # adopting the repair does not take a back from the operator
        run.say("rtl all")
        run.wait_for(lambda r: r["type"] == "finished")
        run.finish()
    assert went["ok"] and went["how"] == "GUIDED + SET_POSITION_TARGET_GLOBAL_INT", went
    assert (round(went["lat"], 7), round(went["lon"], 7), went["alt"]) == (round(lat, 7), round(lon, 7), 30.0)
    assert held["vehicles"] == ["a"] and held["modes"] == {"a": "GUIDED"}, held
    first = run.of("plan")[0]
    assert set(asked["scope"]) == {t for t, x in first["tasks"].items() if "a" in x["agents"]}, asked
    assert repaired["version"] >= 2 and kept == "GUIDED", (repaired, kept)
    assert climbed["ok"] and still < 3.0, "an altitude change stays where it is"
    assert [r for r in run.of("goto")] == [went, climbed], "the refused targets sent nothing"
    err = run.stderr()
    assert "not a point: 'nowhere'" in err and "c is a rover" in err and "Traceback" not in err, err


def test_a_px4_go_to_is_a_do_reposition_and_the_stub_s_refusal_is_recorded(tmp_path):
    """PX4 takes MAV_CMD_DO_REPOSITION; the stub's PX4 mode has no handler for it (its common one needs a
    GUIDED mode PX4 lacks): the refusal is the record's, the plan holds the copter all the same."""
    from sitl_stub.fleet import StubFleet
    from tests.harness import free_port
    from tests.integration.test_stub_px4_run import MISSION

    path = tmp_path / "mixed.yaml"
    path.write_text(MISSION.replace("URL", f"udpin://127.0.0.1:{free_port()}"))
    with StubFleet.from_mission_file(path, speedup=20, ready_after=0.5):
        run = Run(path, tmp_path)
        run.wait_for(lambda r: r["type"] == "firing" and "photo" in r["started"])
        run.say("goto q goal 12")
        went = run.wait_for(lambda r: r["type"] == "goto" and r["vehicle"] == "q")
        held = run.wait_for(lambda r: r["type"] == "operator" and r["command"] == "goto")
        run.say("rtl all")
        run.wait_for(lambda r: r["type"] == "finished")
        run.finish()
    assert went["how"] == "MAV_CMD_DO_REPOSITION" and not went["ok"], went
    assert "DO_REPOSITION" in went["error"] or "192" in went["error"], went
    assert held["vehicles"] == ["q"] and held["modes"] == {"q": "LOITER"}, held
    assert "Traceback" not in run.stderr()
