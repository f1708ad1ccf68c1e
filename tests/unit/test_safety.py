"""The safety layer's decisions (gcs.safety) and what the controller does with them: pure, no sockets."""

from __future__ import annotations

import pytest

from gcs.execution.controller import ControlConfig, Controller
from gcs.execution.resume import restore, saved_state
from gcs.execution.signals import (
    Finished,
    Heartbeat,
    PauseVehicle,
    Record,
    SetMode,
)
from gcs.fleetplan import prepare
from gcs.safety import VehicleView, decide, hold_mode, leaving_steps, parse_command
from missions.planner import PlannerConfig, plan
from tests.unit.test_exec_controller import Walker, b_camera_lost, eo_repair_at_162

COPTER_MODES = frozenset({"BRAKE", "LOITER", "RTL", "LAND"})
ROVER_MODES = frozenset({"HOLD", "RTL", "LOITER"})


# each kind's vehicle as the tests meet it: heard, armed, in AUTO; a copter flying at 30 m
_OF_KIND = {
    "copter": {"name": "a", "altitude": 30.0, "modes": COPTER_MODES},
    "rover": {"name": "c", "altitude": 0.0, "modes": ROVER_MODES},
}


def view(kind: str, **kw) -> VehicleView:
    return VehicleView(**{"kind": kind, "heard": True, "armed": True, "mode": "AUTO", **_OF_KIND[kind], **kw})


def copter(**kw) -> VehicleView:
    return view("copter", **kw)


def rover(**kw) -> VehicleView:
    return view("rover", **kw)


def modes(d) -> list[str]:
    return [str(s) for s in d.steps]


def test_hold_is_the_mission_reaction_else_brake_or_loiter_for_copters_and_hold_for_rovers():
    assert modes(decide("hold", copter(), reactions={"copter": "LOITER"})) == ["mode LOITER"]
    assert modes(decide("hold", copter(), reactions={})) == ["mode BRAKE"]
    assert hold_mode("copter", {}, {"LOITER", "RTL"}) == "LOITER"  # a firmware without BRAKE
    assert modes(decide("hold", rover(), reactions={})) == ["mode HOLD"]


def test_land_is_land_for_a_copter_and_hold_then_disarm_for_a_rover():
    assert modes(decide("land", copter(), reactions={})) == ["mode LAND"]
    d = decide("land", rover(), reactions={"rover": "HOLD"})
    assert modes(d) == ["mode HOLD", "disarm"] and "rover has no landing" in d.note


def test_a_flying_copter_is_not_disarmed_unless_forced_and_the_reason_says_so():
    d = decide("disarm", copter(altitude=12.0), reactions={})
    assert not d.steps and d.refused and "flying (12.0 m" in d.skip and "force" in d.skip
    assert modes(decide("disarm", copter(altitude=12.0), reactions={}, force=True)) == ["disarm (forced)"]
    assert modes(decide("disarm", copter(altitude=0.2), reactions={})) == ["disarm"]  # on the ground
    # an armed copter whose height is not known is taken as flying
    assert decide("disarm", copter(altitude=None), reactions={}).refused
    assert modes(decide("disarm", rover(), reactions={})) == ["disarm"]


def test_nothing_is_sent_to_a_vehicle_not_armed_or_not_heard():
    for c in ("hold", "rtl", "land", "disarm"):
        d = decide(c, copter(armed=False), reactions={})
        assert not d.steps and not d.refused and d.skip.startswith("nothing to do")
        d = decide(c, copter(heard=False, armed=None), reactions={})
        assert not d.steps and d.refused and "no heartbeat" in d.skip


def test_a_mode_the_firmware_lacks_is_refused_by_name():
    d = decide("hold", rover(modes=frozenset({"RTL"})), reactions={})
    assert d.refused and "no mode HOLD" in d.skip


def test_leaving_rtls_flying_copters_and_disarms_the_others():
    assert modes(leaving_steps(copter(), {})) == ["mode RTL"]
    assert modes(leaving_steps(copter(altitude=0.0), {})) == ["disarm"]
    assert modes(leaving_steps(rover(), {"rover": "HOLD"})) == ["mode HOLD", "disarm"]
    assert not leaving_steps(rover(armed=False), {}).steps
    # a vehicle just asked to arm whose heartbeat does not say so yet: disarmed all the same
    assert modes(leaving_steps(copter(armed=None, altitude=0.0), {})) == ["disarm"]
    landing = leaving_steps(copter(mode="LAND"), {})  # the operator's land stands
    assert not landing.steps and not landing.refused and "in LAND" in landing.skip


def test_typed_commands():
    assert parse_command("hold") == ("hold", None, False)
    assert parse_command("  RTL b ") == ("rtl", "b", False)
    assert parse_command("land all") == ("land", None, False)
    assert parse_command("disarm a force") == ("disarm", "a", True)
    assert parse_command("fly a") is None and parse_command("hold a b") is None and parse_command("") is None


# -- the controller ------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def paper_plan(paper_mission):
    return prepare(paper_mission, plan(paper_mission, PlannerConfig(workers=1, seed=0)))


def recs(actions, kind):
    return [a for a in actions if isinstance(a, Record) and a.kind == kind]


def test_a_rejected_repair_keeps_the_halted_vehicles_holding_instead_of_rtl(paper_plan):
    ctrl, _ = b_camera_lost(paper_plan, ControlConfig(approve=True))
    eo_repair_at_162(ctrl, paper_plan)
    halted = sorted(ctrl.stops.halted)
    assert halted
    out = ctrl.repairs.reject(170.0)
    assert not [a for a in out if isinstance(a, SetMode)], "no RTL behind the operator's back"
    rej = recs(out, "rejected")[0].data
    assert rej["holding"] == halted and set(rej["modes"].values()) == {"BRAKE"}
    assert ctrl.stops.halted == set(halted) and not ctrl.stops.aborted and ctrl.phase == "executing"
    # nobody left to ask: as before, they are aborted
    ctrl2, _ = b_camera_lost(paper_plan, ControlConfig(approve=True))
    eo_repair_at_162(ctrl2, paper_plan)
    out = ctrl2.repairs.reject(170.0, abort=True)
    assert {a.mode for a in out if isinstance(a, SetMode)} == {"RTL"}


def test_pause_skips_a_copter_in_rtl_with_the_reason(paper_plan):
    ctrl = Controller(paper_plan)
    ctrl.observe(Heartbeat(vehicle="a", wall=1.0, mode="AUTO", armed=True), 1.0)
    ctrl.operator.abort("b", 2.0)
    ctrl.observe(Heartbeat(vehicle="b", wall=2.0, mode="RTL", armed=True), 2.0)
    out = ctrl.operator.pause(None, 3.0)
    paused = sorted(p.vehicle for p in out if isinstance(p, PauseVehicle))
    assert "b" not in paused and "a" in paused
    assert "aborted (RTL)" in recs(out, "pause")[0].data["skipped"]["b"]


def test_an_operator_hold_stops_the_plan_for_it_and_resume_puts_it_back_in_auto(paper_plan):
    ctrl = Controller(paper_plan)
    out = ctrl.operator.operator_safety(["c"], "hold", {"c": "HOLD"}, 5.0)
    assert recs(out, "operator") and "c" in ctrl.stops.paused and ctrl.progress.expected["c"] == "HOLD"
    assert not [a for a in out if isinstance(a, Finished)]
    out = ctrl.operator.resume("c", 6.0)
    assert [(a.vehicle, a.mode) for a in out if isinstance(a, SetMode)] == [("c", "AUTO")]
    assert not [a for a in out if isinstance(a, PauseVehicle)]  # a mode hold is not a DO_PAUSE_CONTINUE


def test_the_operators_holds_and_aborts_outlive_a_gcs_crash(paper_plan):
    ctrl = Controller(paper_plan)
    w = Walker(ctrl)
    w.run(60.0)
    ctrl.operator.operator_safety(["c"], "hold", {"c": "HOLD"}, 61.0)
    ctrl.operator.operator_safety(["a"], "rtl", {"a": "RTL"}, 61.0)
    state = saved_state(ctrl)
    again = Controller(paper_plan)
    # c held at a transition that had fired: not released behind the operator's back
    fired = dict.fromkeys(state["fired"], 0.0)
    hold_c = next(seq for t, seq in paper_plan_holds(again, "c") if t in fired)
    out = restore(
        again,
        fired=fired,
        done=state["done"],
        current={**state["current"], "c": hold_c},
        held=state["held"],
        aborted=state["aborted"],
    )
    assert not [a for a in out if getattr(a, "vehicle", None) == "c"]
    assert again.stops.held == {"c"} and "c" in again.stops.paused and again.stops.aborted == {"a"}


def paper_plan_holds(ctrl, v):
    return sorted(ctrl.plan.holds[v].items(), key=lambda kv: kv[1])


def test_rtl_land_or_disarm_of_everyone_ends_the_mission_aborted(paper_plan):
    ctrl = Controller(paper_plan)
    ctrl.operator.operator_safety(["a", "b"], "rtl", {"a": "RTL", "b": "RTL"}, 5.0)
    assert ctrl.phase == "executing"
    assert not ctrl.operator.finish_if_all_out("operator rtl", 5.5)
    out = ctrl.operator.operator_safety(["c", "d"], "land", {"c": "HOLD", "d": "HOLD"}, 6.0)
    assert not [a for a in out if isinstance(a, Finished)], "not before the command is carried out"
    # while it is carried out, the controller's clock goes on: everyone out is no "mission complete"
    assert not [a for a in ctrl.tick(6.5, 6.5) if isinstance(a, Finished)]
    out = ctrl.operator.finish_if_all_out("operator land", 7.0)
    assert [a.status for a in out if isinstance(a, Finished)] == ["aborted"] and ctrl.phase == "aborted"


def test_a_vehicle_whose_mission_is_not_on_board_is_an_event_repaired_without_it(paper_plan):
    ctrl = Controller(paper_plan)
    out = ctrl.operator.out_of_plan("a", "not started: upload failed: MAV_MISSION_DENIED", 0.0)
    ev = recs(out, "event")[0].data
    assert (ev["kind"], ev["vehicle"]) == ("vehicle_lost", "a") and "MISSION_DENIED" in ev["detail"]
    assert "a" in ctrl.progress.lost and ctrl.phase == "repairing"
    assert not ctrl.operator.out_of_plan("a", "again", 1.0)


# -- gcs run's stdin -------------------------------------------------------------------------------


def test_gcs_run_reads_commands_from_a_pipe_or_a_terminal_not_from_dev_null(tmp_path):
    import subprocess
    import sys

    code = "from gcs.stdin_operator import reads_stdin; print(reads_stdin())"
    for stdin, want in ((subprocess.DEVNULL, "False"), (subprocess.PIPE, "True")):
        out = subprocess.run([sys.executable, "-c", code], stdin=stdin, capture_output=True, text=True, timeout=60)
        assert out.stdout.strip() == want, (stdin, out.stderr)


async def test_a_y_or_n_answers_the_waiting_repair_and_every_other_line_is_a_command(capsys):
    import asyncio

    from gcs.stdin_operator import Operator

    class FakeRunner:
        live = True

        def __init__(self) -> None:
            self.calls: list = []

        def snapshot(self):
            return object()  # a mission under way

        async def safety_command(self, command, who, *, force=False, why=""):
            self.calls.append((command, who, force))

        def resume(self, who):
            self.calls.append(("resume", who))

    op = Operator(True, approve=True)
    op.runner = runner = FakeRunner()
    answer = asyncio.ensure_future(op.approve({"event": 3}))
    await asyncio.sleep(0)
    await op.handle("rtl b")  # a command, even while a question waits
    await op.handle("n")
    assert await answer is False
    await op.handle("y")  # no question waits: not a command either
    await op.handle("disarm all force")
    await op.handle("resume c")
    assert runner.calls == [("rtl", "b", False), ("disarm", None, True), ("resume", "c")]
    err = capsys.readouterr().err
    assert "repair for event 3 ready" in err and "not a command: 'y'" in err
    op.eof = True
    assert await op.approve({"event": 4}) == "abort"  # nobody left to answer
