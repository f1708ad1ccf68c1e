"""The typed records write the JSON lines the run wrote before they were typed, and read back any journal,
one written before this change included (its rows are looked up by type)."""

from __future__ import annotations

import json
import sqlite3

from gcs.execution import records as R
from gcs.execution.controller import Controller
from gcs.execution.journal import Journal
from gcs.execution.signals import Heartbeat, SensorsHealth
from gcs.fleetplan import prepare
from missions.planner import PlannerConfig, plan


def test_the_lines_are_the_ones_written_before_the_records_were_typed(paper_mission):
    ctrl = Controller(prepare(paper_mission, plan(paper_mission, PlannerConfig(workers=1, seed=0))))
    out = ctrl.observe(SensorsHealth(vehicle="a", healthy=False), 1.23456)
    [notice] = [r for r in out if isinstance(r, R.Record)]
    # key for key and in order, as the dict the controller built before
    assert json.dumps(notice.to_json()) == json.dumps(
        {
            "type": "event",
            "time": 1.235,
            "id": None,
            "kind": "sensors_unhealthy",
            "vehicle": "a",
            "class": "info",
            "detail": "SYS_STATUS: an enabled sensor is unhealthy",
        }
    )
    for v in "abcd":
        ctrl.observe(Heartbeat(vehicle=v, wall=0.0), 0.0, 0.0)
    lost = [r for r in ctrl.tick(10.0, 100.0) if isinstance(r, R.Detected)]
    assert lost and list(lost[0].to_json()) == [
        *("type", "time", "id", "kind", "vehicle", "service", "task", "road", "detail", "class", "event")
    ]
    assert R.RunFinished(time=2, status="aborted").to_json() == {"type": "finished", "time": 2, "status": "aborted"}
    assert R.Paused(time=0, vehicles=["a"]).to_json() == {"type": "pause", "time": 0, "vehicles": ["a"]}


def test_a_journal_written_before_the_typed_records_reads_back_typed(tmp_path):
    path = tmp_path / "old.sqlite"
    j = Journal(path)
    j.record(R.Started(time=1.0, vehicle="a"))
    j.close()
    # rows as the untyped runner wrote them: (time, kind, data without type and time)
    db = sqlite3.connect(path)
    rows = [
        (
            2.0,
            "firing",
            {
                "version": 1,
                "transition": "t:5",
                "planned": 49.0,
                "vehicles": ["a"],
                "finished": [],
                "started": ["scout"],
            },
        ),
        (3.0, "event", {"id": 1, "kind": "outcome", "event": "fog", "class": "predicted"}),
        (4.0, "event", {"id": None, "kind": "late", "vehicle": "c", "detail": "x", "queued": True}),
        (5.0, "resume", {"vehicles": ["a"]}),
        (6.0, "a_kind_of_the_future", {"x": 1}),
    ]
    db.executemany(
        "INSERT INTO events (time, kind, data) VALUES (?, ?, ?)", [(t, k, json.dumps(d)) for t, k, d in rows]
    )
    db.commit()
    db.close()
    got = Journal(path).records()
    assert [type(r) for r in got] == [R.Started, R.Fired, R.OutcomeEvent, R.Queued, R.Continued, R.OtherRecord]
    assert got[1].started == ["scout"] and got[2].event_class == "predicted" and got[3].what == "late"
    assert got[5].kind == "a_kind_of_the_future" and got[5].data == {"x": 1}
    for (t, kind, data), r in zip(rows, got[1:], strict=True):
        assert r.to_json() == {"type": kind, "time": t, **data}  # and writes back the same line


def test_a_record_class_registers_itself_by_its_kind_and_reads_back():
    from dataclasses import dataclass

    from gcs.execution.records import KINDS, Record, from_json

    @dataclass(frozen=True, kw_only=True)
    class Waved(Record, kind="test_waved"):
        vehicle: str

    try:
        assert KINDS["test_waved"] == (Waved,)
        assert from_json({"type": "test_waved", "time": 1.0, "vehicle": "a"}) == Waved(time=1.0, vehicle="a")
    finally:
        del KINDS["test_waved"]
    # where a kind has several shapes, the refined one is tried first
    assert [c.__name__ for c in KINDS["plan"]] == ["AdoptedPlan", "PlanRecord"]


def test_the_vocabularies_take_their_plain_words_and_refuse_others():
    import json

    import pytest

    from gcs.execution.monitor import Detection, DetectionKind
    from gcs.execution.records import RunFinished
    from gcs.execution.signals import RunStatus
    from vehicles.link.protocol import Failed, FailedKind

    assert Detection(kind="late").kind is DetectionKind.LATE
    with pytest.raises(ValueError, match="'lat'"):
        Detection(kind="lat")
    assert Failed(op="arm", kind="timeout", message="").kind is FailedKind.TIMEOUT
    with pytest.raises(ValueError):
        Failed(op="arm", kind="refused", message="")
    line = RunFinished(time=1.0, status=RunStatus.START_FAILED).to_json()
    assert json.dumps(line) == '{"type": "finished", "time": 1.0, "status": "start_failed"}'
