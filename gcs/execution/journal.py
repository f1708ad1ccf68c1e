"""The run journal in SQLite: plan versions, firings, events and uploads as they happen, and the
controller's state after each change, so that `gcs run --resume` can carry on after a GCS crash."""

from __future__ import annotations

import hashlib
import json
import math
import os
import sqlite3
import stat
from dataclasses import dataclass
from pathlib import Path
from time import time as wall_time
from typing import Any

from gcs.execution.monitor import DetectionKind
from gcs.execution.records import Record, from_json
from missions.errors import ElaiaError
from missions.model import Mission
from missions.schedule import Schedule

SCHEMA = """
CREATE TABLE IF NOT EXISTS run (id INTEGER PRIMARY KEY CHECK (id = 1), mission TEXT NOT NULL,
    epoch REAL NOT NULL, time_scale REAL NOT NULL, status TEXT NOT NULL DEFAULT 'running',
    mission_digest TEXT NOT NULL DEFAULT '', fleet TEXT NOT NULL DEFAULT '{}', clock INTEGER NOT NULL DEFAULT 0);
CREATE TABLE IF NOT EXISTS plans (version INTEGER PRIMARY KEY, time REAL NOT NULL, why TEXT NOT NULL,
    schedule TEXT NOT NULL, failures TEXT NOT NULL, digests TEXT NOT NULL);
CREATE TABLE IF NOT EXISTS firings (version INTEGER NOT NULL, transition TEXT NOT NULL, time REAL NOT NULL);
CREATE TABLE IF NOT EXISTS events (seq INTEGER PRIMARY KEY AUTOINCREMENT, time REAL NOT NULL, kind TEXT NOT NULL,
    data TEXT NOT NULL);
CREATE TABLE IF NOT EXISTS uploads (seq INTEGER PRIMARY KEY AUTOINCREMENT, time REAL NOT NULL, version INTEGER NOT NULL,
    vehicle TEXT NOT NULL, partial INTEGER NOT NULL, items INTEGER NOT NULL, digest TEXT NOT NULL, ok INTEGER NOT NULL,
    error TEXT);
CREATE TABLE IF NOT EXISTS state (id INTEGER PRIMARY KEY CHECK (id = 1), data TEXT NOT NULL);
"""
TABLES = frozenset({"run", "plans", "firings", "events", "uploads", "state"})
# A journal says what it is in its SQLite header (PRAGMA application_id, user_version): another
# program's database is never written to, and a journal of another schema is never misread.
APPLICATION_ID = 0x454C4A31  # "ELJ1"
SCHEMA_VERSION = 2  # 2: the run is bound to its mission file's digest and fleet, and knows if its clock started
SQLITE_HEADER = b"SQLite format 3\x00"
FUTURE_SLACK = 300.0  # s: a mission clock that started later than this ahead of the wall clock is damage, not skew


class JournalError(ElaiaError):
    title = "journal"


class JournalRefused(JournalError):
    """A journal that cannot be resumed (or written over): damaged, foreign, or of another mission.
    Raised before any link is opened, so nothing has been sent to a vehicle."""

    title = "journal refused"


@dataclass(frozen=True, kw_only=True)
class PlanVersion:
    version: int
    schedule: Schedule
    failures: tuple[dict[str, Any], ...]
    digests: dict[str, str]


@dataclass(frozen=True, kw_only=True)
class Binding:
    """What a journal belongs to: the mission file (its SHA-256) and the fleet (name -> sysid)."""

    mission_digest: str
    fleet: dict[str, int]

    @classmethod
    def of(cls, path: str | Path, mission: Mission) -> Binding:
        return cls(mission_digest=file_digest(path), fleet={n: v.sysid for n, v in mission.vehicles.items()})


def file_digest(path: str | Path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


@dataclass(frozen=True, kw_only=True)
class ResumePoint:
    """A journal's run, checked and parsed: what `--resume` carries on from."""

    info: dict[str, Any]
    plan: PlanVersion
    state: dict[str, Any]
    clock_started: bool


def _fleet_text(fleet: dict[str, int]) -> str:
    return ", ".join(f"{n}:{s}" for n, s in sorted(fleet.items())) or "none"


class Journal:
    """One run's journal; every write is committed at once (a crash loses nothing written).

    `binding` is written by `begin` (a fresh run); `open_for_resume` checks a journal against it.
    """

    def __init__(self, path: str | Path, *, binding: Binding | None = None) -> None:
        self.path = Path(path)
        self.binding = binding
        # why the journal stopped being written (a full disk, a file-size limit, an I/O error); from then
        # on every write is skipped, so that a run carries on (and can still stop cleanly) without it
        self.stopped: str | None = None
        _refuse_foreign(self.path)
        try:
            self.db = sqlite3.connect(self.path, isolation_level=None)
            version = self.db.execute("PRAGMA user_version").fetchone()[0]
            if version != SCHEMA_VERSION:  # empty, or a journal of the old schema: a fresh one
                for table in TABLES:
                    self.db.execute(f"DROP TABLE IF EXISTS {table}")
            self.db.executescript(SCHEMA)
            self.db.execute(f"PRAGMA application_id = {APPLICATION_ID}")
            self.db.execute(f"PRAGMA user_version = {SCHEMA_VERSION}")
        except sqlite3.Error as e:
            raise JournalRefused(f"cannot open journal {self.path}: {e}") from None

    @classmethod
    def open_for_resume(cls, path: str | Path, binding: Binding) -> tuple[Journal, ResumePoint]:
        """The journal at `path` and the run it holds, after checking, read-only, that it is an
        undamaged journal of this schema, bound to this mission file and fleet, with every plan and
        state readable; else JournalRefused saying why in one line."""
        path = Path(path)
        point = check_resumable(path, binding)
        return cls(path, binding=binding), point

    def close(self) -> None:
        self.db.close()

    # -- writing --------------------------------------------------------------------------------

    def begin(self, mission: str, epoch: float, time_scale: float) -> None:
        """A fresh run: forget any previous run in this file; the run is bound to `self.binding`."""
        b = self.binding or Binding(mission_digest="", fleet={})
        self._write(
            *[(f"DELETE FROM {table}", ()) for table in sorted(TABLES)],
            (
                "INSERT INTO run (id, mission, epoch, time_scale, mission_digest, fleet) VALUES (1, ?, ?, ?, ?, ?)",
                (mission, epoch, time_scale, b.mission_digest, json.dumps(b.fleet, sort_keys=True)),
            ),
        )

    def _write(self, *statements: tuple[str, tuple]) -> None:
        """Run `statements` in one transaction; a failure stops the journal (see `stopped`), never the run."""
        if self.stopped is not None:
            return
        try:
            with self.db:
                for sql, params in statements:
                    self.db.execute(sql, params)
        except (sqlite3.Error, OSError) as e:
            self.stopped = f"{type(e).__name__}: {e}"

    def set_epoch(self, epoch: float) -> None:
        """The wall-clock time (seconds since 1970) of mission time 0: the mission clock has started."""
        self._write(("UPDATE run SET epoch = ?, clock = 1 WHERE id = 1", (epoch,)))

    def plan(
        self, version: int, time: float, why: str, schedule: Schedule, failures: list[dict], digests: dict[str, str]
    ) -> None:
        self._write(
            (
                "INSERT OR REPLACE INTO plans VALUES (?, ?, ?, ?, ?, ?)",
                (version, time, why, schedule.to_json(), json.dumps(failures), json.dumps(digests)),
            )
        )

    def firing(self, version: int, transition: str, time: float) -> None:
        self._write(("INSERT INTO firings VALUES (?, ?, ?)", (version, transition, time)))

    def record(self, r: Record) -> None:
        """One record of the run, as its JSON line has it (read back by `records`)."""
        self.event(r.time, r.kind, r.data)

    def event(self, time: float, kind: str, data: dict) -> None:
        self._write(("INSERT INTO events (time, kind, data) VALUES (?, ?, ?)", (time, kind, json.dumps(data))))

    def upload(
        self,
        *,
        time: float,
        version: int,
        vehicle: str,
        partial: bool,
        items: int,
        digest: str,
        ok: bool,
        error: str | None = None,
    ) -> None:
        self._write(
            (
                "INSERT INTO uploads (time, version, vehicle, partial, items, digest, ok, error) "
                "VALUES (?, ?, ?, ?, ?, ?, ?, ?)",
                (time, version, vehicle, int(partial), items, digest, int(ok), error),
            )
        )

    def save_state(self, data: dict) -> None:
        self._write(("INSERT OR REPLACE INTO state (id, data) VALUES (1, ?)", (json.dumps(data),)))

    def finish(self, status: str) -> None:
        self._write(("UPDATE run SET status = ? WHERE id = 1", (status,)))

    # -- reading --------------------------------------------------------------------------------

    def run_info(self) -> dict[str, Any]:
        row = self.db.execute("SELECT mission, epoch, time_scale, status, clock FROM run WHERE id = 1").fetchone()
        if row is None:
            raise JournalError(f"{self.path} holds no run to resume")
        # clock: whether mission time 0 was set (every vehicle at its start); until then the epoch is
        # only when that run began, and a resume starts the clock afresh
        return {"mission": row[0], "epoch": row[1], "time_scale": row[2], "status": row[3], "clock": bool(row[4])}

    def last_plan(self) -> PlanVersion:
        row = self.db.execute(
            "SELECT version, schedule, failures, digests FROM plans ORDER BY version DESC LIMIT 1"
        ).fetchone()
        if row is None:
            raise JournalError(f"{self.path} holds no plan to resume")
        return PlanVersion(
            version=row[0],
            schedule=Schedule.from_dict(json.loads(row[1])),
            failures=tuple(json.loads(row[2])),
            digests=json.loads(row[3]),
        )

    def state(self) -> dict[str, Any]:
        row = self.db.execute("SELECT data FROM state WHERE id = 1").fetchone()
        return json.loads(row[0]) if row else {}

    def uploads(self, vehicle: str | None = None) -> list[dict[str, Any]]:
        q = "SELECT time, version, vehicle, partial, items, digest, ok FROM uploads"
        rows = self.db.execute(
            q + (" WHERE vehicle = ?" if vehicle else "") + " ORDER BY seq", (vehicle,) if vehicle else ()
        ).fetchall()
        keys = ("time", "version", "vehicle", "partial", "items", "digest", "ok")
        return [dict(zip(keys, r, strict=True)) for r in rows]

    def events(self, kind: str | None = None) -> list[dict[str, Any]]:
        rows = self.db.execute(
            "SELECT time, kind, data FROM events" + (" WHERE kind = ?" if kind else "") + " ORDER BY seq",
            (kind,) if kind else (),
        ).fetchall()
        return [{"time": t, "type": k, **json.loads(d)} for t, k, d in rows]

    def records(self, kind: str | None = None) -> list[Record]:
        """The run's records, typed (gcs.execution.records.from_json: by type, as any journal has them)."""
        return [from_json(e) for e in self.events(kind)]

    def firings(self) -> list[tuple[int, str, float]]:
        return [tuple(r) for r in self.db.execute("SELECT version, transition, time FROM firings ORDER BY rowid")]


def refuse_special(path: Path) -> bool:
    """Refuse a journal path that is a symlink or not a regular file (a FIFO hung `--resume` in its
    open); checked with lstat, so nothing is opened. Whether the file exists."""
    try:
        st = os.lstat(path)
    except FileNotFoundError:
        return False
    except OSError as e:
        raise JournalRefused(f"cannot read journal {path}: {e.strerror}") from None
    if stat.S_ISLNK(st.st_mode):
        # written through, a link puts the run where the operator did not name it
        raise JournalRefused(f"{path} is a symbolic link (to {os.readlink(path)}); name the journal file itself")
    if not stat.S_ISREG(st.st_mode):
        raise JournalRefused(f"{path} is not a regular file ({_file_kind(st.st_mode)}); a journal is a plain file")
    return True


def _file_kind(mode: int) -> str:
    kinds = (
        (stat.S_ISDIR, "a directory"),
        (stat.S_ISFIFO, "a FIFO"),
        (stat.S_ISSOCK, "a socket"),
        (stat.S_ISCHR, "a character device"),
        (stat.S_ISBLK, "a block device"),
    )
    return next((name for test, name in kinds if test(mode)), "a special file")


def _refuse_foreign(path: Path) -> None:
    """Never write into a file that is not a journal: another program's SQLite database, or not SQLite."""
    try:
        if not refuse_special(path) or path.stat().st_size == 0:
            return
        with path.open("rb") as f:
            head = f.read(len(SQLITE_HEADER))
    except OSError as e:
        raise JournalRefused(f"cannot read journal {path}: {e.strerror}") from None
    if head != SQLITE_HEADER:
        raise JournalRefused(f"{path} is not a gcs journal (not an SQLite file); refusing to write over it")
    try:
        with _read_only(path) as db:
            app = db.execute("PRAGMA application_id").fetchone()[0]
            tables = {r[0] for r in db.execute("SELECT name FROM sqlite_master WHERE type = 'table'")}
    except sqlite3.Error as e:
        raise JournalRefused(f"{path} is damaged ({e}); refusing to write over it") from None
    tables.discard("sqlite_sequence")
    if app != APPLICATION_ID and not (app == 0 and tables <= TABLES):  # 0 and our tables: an older journal
        raise JournalRefused(
            f"{path} is not a gcs journal (another program's SQLite database: tables "
            f"{', '.join(sorted(tables)) or 'none'}); refusing to write over it"
        )


class _read_only:
    """A read-only connection that is closed on exit (sqlite3's own context manager only commits)."""

    def __init__(self, path: Path) -> None:
        self.db = sqlite3.connect(f"{path.resolve().as_uri()}?mode=ro", uri=True)

    def __enter__(self) -> sqlite3.Connection:
        return self.db

    def __exit__(self, *exc) -> None:
        self.db.close()


def _loads(text: Any, what: str, path: Path) -> Any:
    if not isinstance(text, str):
        raise JournalRefused(f"{path}: {what} is not JSON text (got {type(text).__name__}); the journal is damaged")
    try:
        return json.loads(text)
    except ValueError as e:
        raise JournalRefused(f"{path}: {what} is malformed JSON ({e}); the journal is damaged") from None


def _is_int(x: Any) -> bool:
    return isinstance(x, int) and not isinstance(x, bool)


def _names(x: Any) -> bool:
    return isinstance(x, list) and all(isinstance(n, str) for n in x)


def _failure_problem(f: Any) -> str | None:
    if not isinstance(f, dict) or not isinstance(f.get("kind"), str):
        return "its failure is not an object with a kind"
    if f["kind"] not in {k.value for k in DetectionKind}:
        return f"its failure kind {f['kind']!r} is unknown"
    if set(f) - {"kind", "vehicle", "service", "task", "road"}:
        return f"its failure has unknown fields {sorted(set(f) - {'kind', 'vehicle', 'service', 'task', 'road'})}"
    if any(k in f and not isinstance(f[k], str) for k in ("vehicle", "service", "task")):
        return "its failure's vehicle, service or task is not a name"
    if "road" in f and not (_names(f["road"]) and len(f["road"]) == 2):
        return "its failure's road is not two point names"
    return None


# Each field of the saved state (resume.saved_state) and whether a value of it is well-typed: a journal
# whose state passed the file checks but held a wrong type crashed `--resume` 88 datagrams into the run.
_STATE_FIELDS: dict[str, Any] = {
    "version": _is_int,
    "fired": lambda x: (
        isinstance(x, dict)
        and all(isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v) for v in x.values())
    ),
    "done": _names,
    "lost": _names,
    "halted": _names,
    "held": _names,
    "aborted": _names,
    "current": lambda x: isinstance(x, dict) and all(_is_int(v) and v >= 0 for v in x.values()),
    "events": lambda x: _is_int(x) and x >= 0,
    "visited": lambda x: (
        isinstance(x, dict)
        and all(
            isinstance(xs, list) and all(isinstance(p, list) and len(p) == 2 and all(map(_is_int, p)) for p in xs)
            for xs in x.values()
        )
    ),
}


def state_problem(state: dict[str, Any]) -> str | None:
    """What is wrong with a saved state's fields (None if each has its type), in a few words."""
    for key, ok in _STATE_FIELDS.items():
        if key in state and not ok(state[key]):
            return f"{key} is {type(state[key]).__name__} {str(state[key])[:40]!r}, not of its type"
    pending = state.get("pending")
    if pending is not None:
        if not isinstance(pending, dict) or not _is_int(pending.get("event")):
            return "pending is not an object with an event number"
        bad = _failure_problem(pending.get("failure"))
        if bad:
            return f"pending: {bad}"
    return None


def check_resumable(path: Path, binding: Binding) -> ResumePoint:
    """See Journal.open_for_resume. Reads only; every refusal is one line naming the journal. Over 80 lines:
    the refusals in the order a journal is read (file, schema, binding, run, plan), each next to its check."""
    refuse_special(path)
    try:
        with path.open("rb") as f:
            head = f.read(len(SQLITE_HEADER))
    except OSError as e:
        raise JournalRefused(f"cannot read journal {path}: {e.strerror}") from None
    if head != SQLITE_HEADER:
        raise JournalRefused(f"{path} is not a gcs journal (not an SQLite file, or its header is damaged)")
    try:
        with _read_only(path) as db:
            check = db.execute("PRAGMA quick_check").fetchone()[0]
            if check != "ok":
                raise JournalRefused(f"{path} is damaged (SQLite quick_check: {check})")
            app = db.execute("PRAGMA application_id").fetchone()[0]
            version = db.execute("PRAGMA user_version").fetchone()[0]
            if app != APPLICATION_ID:
                tables = sorted(r[0] for r in db.execute("SELECT name FROM sqlite_master WHERE type = 'table'"))
                old = app == 0 and bool(tables) and set(tables) - {"sqlite_sequence"} <= TABLES
                raise JournalRefused(
                    f"{path} was written by an older gcs, which did not bind a journal to its mission; it cannot "
                    f"be resumed safely"
                    if old
                    else f"{path} is not a gcs journal (a foreign SQLite schema: tables {', '.join(tables) or 'none'})"
                )
            if version != SCHEMA_VERSION:
                raise JournalRefused(f"{path} has journal schema {version}; this gcs reads schema {SCHEMA_VERSION}")
            run = db.execute(
                "SELECT mission, epoch, time_scale, status, mission_digest, fleet, clock FROM run WHERE id = 1"
            ).fetchone()
            if run is None:
                raise JournalRefused(f"{path} holds no run to resume")
            plan = db.execute(
                "SELECT version, schedule, failures, digests FROM plans ORDER BY version DESC LIMIT 1"
            ).fetchone()
            versions = {r[0] for r in db.execute("SELECT version FROM plans")}
            state_row = db.execute("SELECT data FROM state WHERE id = 1").fetchone()
    except sqlite3.Error as e:
        # "file is not a database", "database disk image is malformed", "no such column"
        raise JournalRefused(f"{path} is damaged or not a journal of this gcs ({e})") from None
    mission, epoch, time_scale, status, digest, fleet_text, clock = run
    fleet = _loads(fleet_text, "the run's fleet", path)
    theirs = _fleet_text(fleet) if isinstance(fleet, dict) else repr(fleet)
    if digest != binding.mission_digest:
        also = "" if fleet == binding.fleet else f"; its fleet was {theirs}, this one is {_fleet_text(binding.fleet)}"
        raise JournalRefused(
            f"{path} is the journal of another mission file ({mission}, sha256 {str(digest)[:12]}, "
            f"not {binding.mission_digest[:12]}){also}; nothing was sent"
        )
    if fleet != binding.fleet:
        raise JournalRefused(
            f"{path} was written for the fleet {theirs}, not {_fleet_text(binding.fleet)}; nothing was sent"
        )
    if not isinstance(epoch, int | float) or not isinstance(time_scale, int | float) or time_scale <= 0:
        raise JournalRefused(f"{path}: the run's clock (epoch {epoch!r}, time scale {time_scale!r}) is damaged")
    if plan is None:
        raise JournalRefused(f"{path} holds no plan to resume")
    version = plan[0]
    try:
        schedule = Schedule.from_dict(_loads(plan[1], f"plan version {version}", path))
    except (KeyError, TypeError, ValueError, AttributeError) as e:
        raise JournalRefused(
            f"{path}: plan version {version} is not a plan ({type(e).__name__}: {e}); the journal is damaged"
        ) from None
    failures = _loads(plan[2], f"the failures of plan version {version}", path)
    digests = _loads(plan[3], f"the digests of plan version {version}", path)
    if (
        not isinstance(failures, list)
        or not all(isinstance(f, dict) for f in failures)
        or not isinstance(digests, dict)
    ):
        raise JournalRefused(f"{path}: plan version {version} has malformed failures or digests")
    state = _loads(state_row[0], "the saved state", path) if state_row else {}
    if not isinstance(state, dict):
        raise JournalRefused(f"{path}: the saved state is not a JSON object; the journal is damaged")
    bad = state_problem(state)
    if bad:
        raise JournalRefused(f"{path}: the saved state is damaged ({bad}); nothing was sent")
    if "version" in state and state["version"] not in versions:
        raise JournalRefused(
            f"{path}: the saved state is of plan version {state['version']!r}, which the journal "
            f"does not hold (versions {', '.join(map(str, sorted(versions)))})"
        )
    unknown = {a for t in schedule.tasks for a in t.agents} - set(binding.fleet)
    if unknown:
        raise JournalRefused(
            f"{path}: plan version {version} names vehicles not in the fleet: {', '.join(sorted(unknown))}"
        )
    # an epoch of inf put "time": -Infinity in every record; one a day ahead held every firing for a day
    if not math.isfinite(epoch):
        raise JournalRefused(f"{path}: the run's epoch is {epoch!r}, not a time; the journal is damaged")
    if epoch > wall_time() + FUTURE_SLACK:
        raise JournalRefused(
            f"{path}: the run's epoch is {epoch - wall_time():,.0f} s in the future (a clock set wrong, "
            f"or a damaged journal); nothing was sent"
        )
    info = {"mission": mission, "epoch": float(epoch), "time_scale": float(time_scale), "status": status}
    return ResumePoint(
        info=info,
        plan=PlanVersion(version=version, schedule=schedule, failures=tuple(failures), digests=digests),
        state=state,
        clock_started=bool(clock),
    )
