"""Monitor, diagnosis, the journal and the plan indexes of execution, each on its own."""

from __future__ import annotations

import itertools
from dataclasses import replace

import pytest

from gcs.execution.active import activate, digest, first_difference, without_waypoints_of_the_moment
from gcs.execution.diagnosis import diagnose
from gcs.execution.journal import Journal, JournalError
from gcs.execution.monitor import Detection, Monitor, MonitorConfig, Progress, road_of
from gcs.execution.signals import ComponentStatus, Heartbeat, StatusText
from gcs.fleetplan import prepare
from missions.planner import PlannerConfig, plan
from missions.schedule import TravelLeg


@pytest.fixture(scope="module")
def active(paper_mission):
    return activate(prepare(paper_mission, plan(paper_mission, PlannerConfig(workers=1, seed=0))), 1)


def test_every_hold_item_indexes_its_transition(active):
    for v, holds in active.holds.items():
        assert set(holds) == set(active.transitions_of(v)), v
        for t, seq in holds.items():
            assert active.items[v][seq].ref == t


def test_digest_ignores_home_and_sees_any_wire_change(active):
    items = active.items["c"]
    assert digest(items) == digest((replace(items[0], x=1.0), *items[1:]))
    moved = (*items[:3], replace(items[3], y=items[3].y + 1e-5), *items[4:])
    assert digest(moved) != digest(items)
    assert first_difference(items, moved) == (3, 3)
    assert first_difference(items, items) is None


def test_heartbeat_silence_then_return(active):
    mon, prog = Monitor(MonitorConfig(heartbeat_timeout=5.0)), Progress()
    mon.observe(Heartbeat(vehicle="a", wall=100.0), active, prog)
    assert mon.tick(0.0, 104.9, active, prog) == []
    lost = mon.tick(0.0, 105.5, active, prog)
    assert [(d.kind, d.vehicle) for d in lost] == [("vehicle_lost", "a")]
    assert mon.tick(0.0, 110.0, active, prog) == [], "reported once"
    prog.lost.add("a")
    back = mon.observe(Heartbeat(vehicle="a", wall=111.0), active, prog)
    assert [d.kind for d in back] == ["vehicle_back"]


def test_a_payload_critical_or_silent_is_a_lost_service(active):
    mon, prog = Monitor(MonitorConfig(heartbeat_timeout=2.0)), Progress()
    mon.observe(Heartbeat(vehicle="b", wall=0.0), active, prog)
    assert mon.observe(ComponentStatus(vehicle="b", service="cam_eo", ok=True, wall=0.0), active, prog) == []
    got = mon.observe(ComponentStatus(vehicle="b", service="cam_ir", ok=False, wall=0.0), active, prog)
    assert [(d.kind, d.service) for d in got] == [("service_lost", "cam_ir")]
    mon.observe(Heartbeat(vehicle="b", wall=2.5), active, prog)
    silent = mon.tick(0.0, 3.0, active, prog)
    assert [(d.kind, d.service) for d in silent] == [("service_lost", "cam_eo")]


def test_a_blocked_way_text_names_the_road_of_that_item(active):
    items = active.items["d"]
    seqs = [i for i, it in enumerate(items) if it.ref and it.ref.startswith("p:transit:d:1")]
    path = active.net.place("p:transit:d:1").path
    assert [road_of(active, "d", s) for s in seqs] == list(itertools.pairwise(path))
    det = Monitor().observe(
        StatusText(vehicle="d", text=f"Way blocked: stopped 12m short of #{seqs[-1]}"), active, Progress()
    )
    assert det[0].road == (path[-2], path[-1])
    assert Monitor().observe(StatusText(vehicle="d", text="Reached command #3"), active, Progress()) == []


def test_diagnosis_names_impacted_tasks_downstream_and_where_everyone_is(active):
    prog = Progress(
        done={"scout", "reach_ridge"},
        running={"stereo": 151.0, "relay": 151.0},
        positions={"a": (420.0, 260.0), "b": (421.0, 259.0)},
    )
    prog.current = {
        v: max(active.holds[v][t] for t in active.transitions_of(v) if active.net.transition(t).time <= 151) + 1
        for v in "abcd"
    }
    prog.fired = {
        t: active.net.transition(t).time for t in active.net.transitions if active.net.transition(t).time <= 151
    }
    d = diagnose(active, prog, Detection(kind="service_lost", vehicle="b", service="cam_ir"))
    assert d.direct == ("stereo",) and d.downstream == ("rendezvous",)
    assert d.halted == ("a", "b") and d.failure.task == "stereo"
    assert d.where["a"]["point"] == "ridge" and d.where["c"]["point"] is None
    assert (d.event_class, d.event_name) == ("identified", "camera-loss")
    lost = diagnose(active, prog, Detection(kind="vehicle_lost", vehicle="b"))
    assert lost.event_class == "unidentified" and "b" not in lost.halted


def test_temporary_repair_points_leave_the_middle_of_paths(active):
    s = active.fleet.schedule
    legs = (
        TravelLeg(agent="c", origin="base", to="@c:90", start=0, end=90, path=("base", "@c:90")),
        TravelLeg(agent="c", origin="@c:90", to="ridge", start=90, end=140, path=("@c:90", "bridge", "ridge")),
        TravelLeg(agent="d", origin="@d:90", to="goal", start=90, end=140, path=("@d:90", "goal")),
    )
    out = without_waypoints_of_the_moment(replace(s, travel=legs))
    assert [(leg.agent, leg.path) for leg in out.travel] == [
        ("c", ("base", "bridge", "ridge")),
        ("d", ("@d:90", "goal")),
    ]


def test_journal_round_trip(tmp_path, active):
    j = Journal(tmp_path / "j.sqlite")
    with pytest.raises(JournalError):
        j.run_info()
    j.begin("m.yaml", 1000.0, 20.0)
    j.plan(1, 0.0, "initial plan", active.fleet.schedule, [], dict(active.digests))
    j.plan(
        2,
        50.0,
        "repair",
        active.fleet.schedule,
        [{"kind": "service_lost", "vehicle": "b", "service": "cam_ir"}],
        dict(active.digests),
    )
    j.firing(1, "t:1", 0.0)
    j.upload(time=1.0, version=1, vehicle="a", partial=False, items=18, digest="x", ok=True)
    j.save_state({"fired": {"t:1": 0.0}})
    j.close()
    j = Journal(tmp_path / "j.sqlite")
    assert j.run_info()["time_scale"] == 20.0
    last = j.last_plan()
    assert last.version == 2 and last.failures[0]["service"] == "cam_ir"
    assert last.schedule.tasks == active.fleet.schedule.tasks
    assert j.state() == {"fired": {"t:1": 0.0}}
    assert j.uploads("a")[0]["items"] == 18 and j.firings() == [(1, "t:1", 0.0)]


def test_unhealthy_sensors_are_reported_once_per_change_without_a_repair(active):
    from gcs.execution.controller import Controller
    from gcs.execution.signals import Record, RequestRepair, SensorsHealth

    ctrl = Controller(active.fleet)
    assert ctrl.observe(SensorsHealth(vehicle="a", healthy=True), 1.0) == []
    out = ctrl.observe(SensorsHealth(vehicle="a", healthy=False), 2.0)
    assert [r.data["kind"] for r in out if isinstance(r, Record)] == ["sensors_unhealthy"]
    assert not [a for a in out if isinstance(a, RequestRepair)]
    assert ctrl.observe(SensorsHealth(vehicle="a", healthy=False), 3.0) == []
