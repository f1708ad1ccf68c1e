"""The run journal in SQLite: plan versions, firings, events and uploads as they happen, and the
controller's state after each change, so that `gcs run --resume` can carry on after a GCS crash."""

from __future__ import annotations

import json
import sqlite3
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from missions.errors import ElaiaError
from missions.schedule import Schedule

SCHEMA = """
CREATE TABLE IF NOT EXISTS run (id INTEGER PRIMARY KEY CHECK (id = 1), mission TEXT NOT NULL,
    epoch REAL NOT NULL, time_scale REAL NOT NULL, status TEXT NOT NULL DEFAULT 'running');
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


class JournalError(ElaiaError):
    title = "journal"


@dataclass(frozen=True, kw_only=True)
class PlanVersion:
    version: int
    schedule: Schedule
    failures: tuple[dict[str, Any], ...]
    digests: dict[str, str]


class Journal:
    """One run's journal; every write is committed at once (a crash loses nothing written)."""

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        try:
            self.db = sqlite3.connect(self.path, isolation_level=None)
            self.db.executescript(SCHEMA)
        except sqlite3.Error as e:
            raise JournalError(f"cannot open journal {self.path}: {e}") from None

    def close(self) -> None:
        self.db.close()

    # -- writing --------------------------------------------------------------------------------

    def begin(self, mission: str, epoch: float, time_scale: float) -> None:
        """A fresh run: forget any previous run in this file."""
        with self.db:
            for table in ("run", "plans", "firings", "events", "uploads", "state"):
                self.db.execute(f"DELETE FROM {table}")
            self.db.execute("INSERT INTO run (id, mission, epoch, time_scale) VALUES (1, ?, ?, ?)",
                            (mission, epoch, time_scale))

    def set_epoch(self, epoch: float) -> None:
        """The wall-clock time (seconds since 1970) of mission time 0."""
        self.db.execute("UPDATE run SET epoch = ? WHERE id = 1", (epoch,))

    def plan(self, version: int, time: float, why: str, schedule: Schedule, failures: list[dict],
             digests: dict[str, str]) -> None:
        self.db.execute("INSERT OR REPLACE INTO plans VALUES (?, ?, ?, ?, ?, ?)",
                        (version, time, why, schedule.to_json(), json.dumps(failures), json.dumps(digests)))

    def firing(self, version: int, transition: str, time: float) -> None:
        self.db.execute("INSERT INTO firings VALUES (?, ?, ?)", (version, transition, time))

    def event(self, time: float, kind: str, data: dict) -> None:
        self.db.execute("INSERT INTO events (time, kind, data) VALUES (?, ?, ?)", (time, kind, json.dumps(data)))

    def upload(self, *, time: float, version: int, vehicle: str, partial: bool, items: int, digest: str,
               ok: bool, error: str | None = None) -> None:
        self.db.execute("INSERT INTO uploads (time, version, vehicle, partial, items, digest, ok, error) "
                        "VALUES (?, ?, ?, ?, ?, ?, ?, ?)", (time, version, vehicle, int(partial), items, digest,
                                                            int(ok), error))

    def save_state(self, data: dict) -> None:
        self.db.execute("INSERT OR REPLACE INTO state (id, data) VALUES (1, ?)", (json.dumps(data),))

    def finish(self, status: str) -> None:
        self.db.execute("UPDATE run SET status = ? WHERE id = 1", (status,))

    # -- reading --------------------------------------------------------------------------------

    def run_info(self) -> dict[str, Any]:
        row = self.db.execute("SELECT mission, epoch, time_scale, status FROM run WHERE id = 1").fetchone()
        if row is None:
            raise JournalError(f"{self.path} holds no run to resume")
        return {"mission": row[0], "epoch": row[1], "time_scale": row[2], "status": row[3]}

    def last_plan(self) -> PlanVersion:
        row = self.db.execute("SELECT version, schedule, failures, digests FROM plans "
                              "ORDER BY version DESC LIMIT 1").fetchone()
        if row is None:
            raise JournalError(f"{self.path} holds no plan to resume")
        return PlanVersion(version=row[0], schedule=Schedule.from_dict(json.loads(row[1])),
                           failures=tuple(json.loads(row[2])), digests=json.loads(row[3]))

    def state(self) -> dict[str, Any]:
        row = self.db.execute("SELECT data FROM state WHERE id = 1").fetchone()
        return json.loads(row[0]) if row else {}

    def uploads(self, vehicle: str | None = None) -> list[dict[str, Any]]:
        q = "SELECT time, version, vehicle, partial, items, digest, ok FROM uploads"
        rows = self.db.execute(q + (" WHERE vehicle = ?" if vehicle else "") + " ORDER BY seq",
                               (vehicle,) if vehicle else ()).fetchall()
        keys = ("time", "version", "vehicle", "partial", "items", "digest", "ok")
        return [dict(zip(keys, r, strict=True)) for r in rows]

    def events(self, kind: str | None = None) -> list[dict[str, Any]]:
        rows = self.db.execute("SELECT time, kind, data FROM events" + (" WHERE kind = ?" if kind else "")
                               + " ORDER BY seq", (kind,) if kind else ()).fetchall()
        return [{"time": t, "type": k, **json.loads(d)} for t, k, d in rows]

    def firings(self) -> list[tuple[int, str, float]]:
        return [tuple(r) for r in self.db.execute("SELECT version, transition, time FROM firings ORDER BY rowid")]
