"""Issue 13, findings 2 and 3: `gcs run --resume` trusts only a journal of its own mission.

Stub vehicles over real UDP on 127.0.0.1 hold a mission uploaded by `gcs upload`. A journal of another
mission, a damaged one, a foreign SQLite schema, malformed JSON inside: each is refused with one line
(exit 2) before any link is opened, so the stubs receive not one datagram and keep their mission. A
resume of a run that died before the mission clock started starts the clock afresh.
"""

from __future__ import annotations

import os
import sqlite3
import time
from pathlib import Path

import pytest

from gcs.execution.active import digest
from gcs.execution.journal import APPLICATION_ID, SCHEMA_VERSION, Binding, Journal
from gcs.fleetplan import prepare
from missions import load_mission
from missions.planner import PlannerConfig, plan
from sitl_stub.fleet import StubFleet
from tests.harness import GcsRun, gcs
from tests.integration.conftest import mission_on_free_port

pytestmark = [pytest.mark.slow, pytest.mark.timeout(120)]
SCALE = GcsRun.time_scale  # the stubs' speed-up and the journal's, the GCS's mission clock
SOLVER = PlannerConfig(workers=1, seed=0, time_limit=10)


def write_journal(path: Path, mission_file: Path, *, epoch: float, clock: bool) -> None:
    """A journal as `gcs run` writes it up to its first plan (and, with `clock`, its mission time 0)."""
    mission = load_mission(mission_file)
    schedule = plan(mission, SOLVER)
    fleet = prepare(mission, schedule)
    j = Journal(path, binding=Binding.of(mission_file, mission))
    j.begin(str(mission_file), epoch, SCALE)
    j.plan(1, 0.0, "initial plan", schedule, [], {v: digest(fleet.items[v]) for v in mission.vehicles})
    j.save_state(
        {
            "version": 1,
            "fired": {},
            "done": [],
            "lost": [],
            "current": {},
            "events": 0,
            "halted": [],
            "pending": None,
            "visited": {},
        }
    )
    if clock:
        j.set_epoch(epoch)
    j.close()


@pytest.fixture(scope="module")
def fleet_holding_a_mission(tmp_path_factory):
    """Stub vehicles holding the aggregate example's plan (a real upload), and that mission file."""
    tmp = tmp_path_factory.mktemp("bound")
    path, _ = mission_on_free_port(tmp, "aggregate.yaml")
    with StubFleet.from_mission_file(path, speedup=SCALE, ready_after=0.5) as fleet:
        r = gcs("upload", str(path), "--workers", "1", "--quiet")
        assert r.returncode == 0, r.stderr
        yield fleet, path


def _another_mission(tmp: Path, mission_file: Path) -> Path:
    other = tmp / "other.yaml"  # the same fleet, another task time: another mission
    other.write_text(mission_file.read_text().replace("duration: [20, 30]", "duration: [20, 35]"))
    return other


def _damage_pages(p: Path) -> None:
    data = bytearray(p.read_bytes())
    page = 4096
    for i in range(page, len(data) - 8, 97):  # every page past the header page, in many places
        data[i : i + 8] = b"\xde\xad\xbe\xef\xde\xad\xbe\xef"
    p.write_bytes(bytes(data))


def _sql(p: Path, statement: str) -> None:
    with sqlite3.connect(p) as db:
        db.execute(statement)
    db.close()


def _foreign(p: Path) -> None:
    with sqlite3.connect(p) as db:
        db.execute("CREATE TABLE customers (id INTEGER PRIMARY KEY, name TEXT)")
        db.execute("INSERT INTO customers VALUES (1, 'ada')")
    db.close()


def _old_schema(p: Path) -> None:
    _sql(p, "PRAGMA application_id = 0")
    _sql(p, "PRAGMA user_version = 0")


def _fifo(p: Path) -> None:
    p.unlink()
    os.mkfifo(p)  # opened for reading, a FIFO with no writer blocks for ever


def _symlink_to_empty(p: Path) -> None:
    p.unlink()
    (p.parent / "empty").touch()
    p.symlink_to(p.parent / "empty")


CASES = {
    "a FIFO": (_fifo, "is not a regular file (a FIFO); a journal is a plain file"),
    "a symlink": (_symlink_to_empty, "is a symbolic link (to "),
    "an infinite epoch": (lambda p: _sql(p, "UPDATE run SET epoch = 1e999"), "the run's epoch is inf, not a time"),
    "an epoch a day ahead": (lambda p: _sql(p, "UPDATE run SET epoch = epoch + 86400"), "s in the future"),
    "a wrong-typed state field": (
        lambda p: _sql(p, """UPDATE state SET data = json_set(data, '$.current', json('{"a": "7"}'))"""),
        "the saved state is damaged (current is dict",
    ),
    "a wrong-typed pending repair": (
        lambda p: _sql(
            p, """UPDATE state SET data = json_set(data, '$.pending', json('{"event": 1, "failure": 3}'))"""
        ),
        "the saved state is damaged (pending: its failure is not an object with a kind)",
    ),
    "another mission": (None, "is the journal of another mission file"),
    "another fleet": (None, "its fleet was a:1, b:2, c:3, d:4, this one is a:1, c:3"),
    "damaged pages": (_damage_pages, "is damaged"),
    "not SQLite": (lambda p: p.write_bytes(b"PK\x03\x04 a zip, not a journal" * 100), "not an SQLite file"),
    "foreign schema": (None, "is not a gcs journal (a foreign SQLite schema: tables customers)"),
    "malformed state JSON": (
        lambda p: _sql(p, "UPDATE state SET data = '{\"fired\": [1, 2'"),
        "the saved state is malformed JSON",
    ),
    "malformed plan JSON": (
        lambda p: _sql(p, "UPDATE plans SET schedule = '{\"tasks\": 3}'"),
        "plan version 1 is not a plan (KeyError",
    ),
    "a plan of unknown vehicles": (
        lambda p: _sql(p, "UPDATE plans SET schedule = replace(schedule, '\"c\"', '\"zz\"')"),
        "names vehicles not in the fleet: zz",
    ),
    "state of a plan it lacks": (
        lambda p: _sql(p, "UPDATE state SET data = '{\"version\": 7}'"),
        "the saved state is of plan version 7, which the journal does not hold",
    ),
    "truncated": (lambda p: p.write_bytes(p.read_bytes()[: p.stat().st_size // 2]), "is damaged"),
    "malformed failures": (
        lambda p: _sql(p, 'UPDATE plans SET failures = \'[{"kind": "late", "why": 1}]\''),
        "plan version 1 of the journal does not fit",
    ),
    "older schema": (_old_schema, "was written by an older gcs, which did not bind a journal to its mission"),
    "foreign application id": (
        lambda p: _sql(p, f"PRAGMA application_id = {APPLICATION_ID + 1}"),
        "is not a gcs journal",
    ),
    "newer schema": (
        lambda p: _sql(p, f"PRAGMA user_version = {SCHEMA_VERSION + 1}"),
        f"has journal schema {SCHEMA_VERSION + 1}; this gcs reads schema {SCHEMA_VERSION}",
    ),
}


@pytest.mark.parametrize("case", sorted(CASES))
def test_a_journal_that_is_not_this_missions_is_refused_and_nothing_is_sent(fleet_holding_a_mission, tmp_path, case):
    fleet, path = fleet_holding_a_mission
    journal = tmp_path / "j.sqlite"
    if case == "another mission":
        write_journal(journal, _another_mission(tmp_path, path), epoch=time.time(), clock=True)
    elif case == "another fleet":
        other, _ = mission_on_free_port(tmp_path, "paper-faults.yaml")
        write_journal(journal, other, epoch=time.time(), clock=True)
    elif case == "foreign schema":
        _foreign(journal)
    else:
        write_journal(journal, path, epoch=time.time(), clock=True)
    damage, expected = CASES[case]
    if damage is not None:
        damage(journal)
    before = {s: (st.mission, st.armed, st.mode) for s, st in fleet.states().items()}
    received = fleet.stats["received"]
    tlog = tmp_path / "tlog"
    tlog.mkdir()
    r = gcs(
        "run",
        str(path),
        "--resume",
        "--journal",
        str(journal),
        "--tlog",
        str(tlog),
        "--workers",
        "1",
        "--quiet",
        "--time-scale",
        str(SCALE),
        "--wait",
        "5",
    )
    assert r.returncode == 2, r.stderr
    assert "Traceback" not in r.stderr
    (line,) = r.stderr.splitlines()  # one line, naming the journal and why
    assert line.startswith(f"gcs run: {journal}") or line.startswith("gcs run: plan version"), line
    assert expected in line, line
    assert r.stdout == ""  # no JSON line: the run never began
    assert list(tlog.iterdir()) == []  # no link was opened
    assert fleet.stats["received"] == received  # not one datagram reached a vehicle
    after = {s: (st.mission, st.armed, st.mode) for s, st in fleet.states().items()}
    assert after == before and all(len(m) > 1 for m, _, _ in after.values())  # still the uploaded mission


def test_a_fresh_run_does_not_write_over_another_programs_database(fleet_holding_a_mission, tmp_path):
    fleet, path = fleet_holding_a_mission
    db = tmp_path / "app.sqlite"
    _foreign(db)
    data = db.read_bytes()
    received = fleet.stats["received"]
    r = gcs("run", str(path), "--journal", str(db), "--workers", "1", "--quiet", "--time-scale", str(SCALE))
    assert r.returncode == 2, r.stderr
    assert r.stderr.strip().endswith(
        "is not a gcs journal (another program's SQLite database: tables customers); refusing to write over it"
    )
    assert db.read_bytes() == data
    assert fleet.stats["received"] == received


def test_a_resume_before_the_mission_clock_started_starts_it_afresh(tmp_path):
    # The crashed run began 60 wall seconds ago (1,200 mission seconds at 20x) and died during its first
    # upload: mission time 0 was never set. Resumed on that epoch, photo (window.start [30, 30]) was
    # "late" at once and repaired; the clock now starts when every vehicle is at its start, as it does fresh.
    path, _ = mission_on_free_port(tmp_path, "aggregate.yaml")
    write_journal(tmp_path / "journal.sqlite", path, epoch=time.time() - 60, clock=False)
    with StubFleet.from_mission_file(path, speedup=SCALE, ready_after=0.5):
        run = GcsRun(path, tmp_path, "--resume", name="resumed")
        rc = run.finish(timeout=100)
    assert rc == 0, run.stderr()
    (resumed,) = run.of("resumed")
    assert resumed["time"] < 600, resumed  # the upload at 20x; it was 1,200 s more: the crashed run's epoch
    (photo,) = [r for r in run.of("firing") if "photo" in r.get("started", ())]
    # at its window's start on a clock that started with the vehicles at their start (slack: a loaded
    # machine may tick late; the old clock stood at 1,200 s here)
    assert 30 <= photo["time"] < 60, photo
    assert run.of("finished")[-1]["status"] == "complete"
    with sqlite3.connect(tmp_path / "journal.sqlite") as db:
        assert db.execute("SELECT clock FROM run").fetchone() == (1,)
    db.close()


def test_a_fresh_run_refuses_a_symlink_or_a_fifo_as_its_journal(tmp_path):
    from gcs.execution.journal import JournalRefused

    empty = tmp_path / "empty"
    empty.touch()
    link = tmp_path / "link.sqlite"
    link.symlink_to(empty)
    with pytest.raises(JournalRefused, match="is a symbolic link"):
        Journal(link)
    assert empty.stat().st_size == 0  # not written through
    fifo = tmp_path / "fifo.sqlite"
    os.mkfifo(fifo)
    with pytest.raises(JournalRefused, match="a FIFO"):
        Journal(fifo)
