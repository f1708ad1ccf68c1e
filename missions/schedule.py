"""The planner's output: an immutable schedule with service allocation, and its plan JSON."""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from typing import Any, Literal

Status = Literal["optimal", "feasible", "infeasible", "unknown"]


@dataclass(frozen=True, kw_only=True)
class ScheduledTask:
    task: str
    recipe: str
    start: float
    end: float
    agents: dict[str, dict[str, int]]  # vehicle -> service units it provides
    at: str | None = None


@dataclass(frozen=True, kw_only=True)
class TravelLeg:
    agent: str
    origin: str
    to: str
    start: float
    end: float
    path: tuple[str, ...]


@dataclass(frozen=True, kw_only=True)
class GoalMet:
    """A goal of the mission in a plan: whether it holds, and the scheduled tasks that count toward it
    (for `all`, those under every child; for `any`, those under the children that hold)."""

    goal: str
    op: str  # all | any
    met: bool
    tasks: tuple[str, ...] = ()


@dataclass(frozen=True, kw_only=True)
class SurveyRun:
    """Adjacent pieces of a survey one vehicle flies one after the other, as one back-and-forth."""

    vehicle: str
    pieces: tuple[int, ...]  # in flight order
    start: float
    end: float
    lanes: tuple[tuple[tuple[float, float], tuple[float, float]], ...]  # (start, end) E/N, camera on between
    photos: int
    trigger: float  # metres between photos
    path: tuple[tuple[float, float], ...] = ()  # every point flown E/N: lanes, turns, and round the holes


@dataclass(frozen=True, kw_only=True)
class SurveyPlan:
    """A survey task in a plan: its runs and the share of its area less holes that their photos cover."""

    task: str
    area: str
    covered: float
    runs: tuple[SurveyRun, ...]

    def to_dict(self) -> dict[str, Any]:
        return {
            "task": self.task,
            "area": self.area,
            "covered": round(self.covered, 6),
            "runs": [
                {
                    "vehicle": r.vehicle,
                    "pieces": list(r.pieces),
                    "start": r.start,
                    "end": r.end,
                    "photos": r.photos,
                    "trigger": round(r.trigger, 3),
                    "lanes": [[[round(c, 3) for c in a], [round(c, 3) for c in b]] for a, b in r.lanes],
                    "path": [[round(c, 3) for c in p] for p in r.path],
                }
                for r in self.runs
            ],
        }

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> SurveyPlan:
        runs = tuple(
            SurveyRun(
                vehicle=r["vehicle"],
                pieces=tuple(int(k) for k in r["pieces"]),
                start=float(r["start"]),
                end=float(r["end"]),
                lanes=tuple((tuple(a), tuple(b)) for a, b in r["lanes"]),
                photos=int(r["photos"]),
                trigger=float(r["trigger"]),
                path=tuple((float(p[0]), float(p[1])) for p in r.get("path", ())),
            )
            for r in d.get("runs", ())
        )
        return cls(task=d["task"], area=d["area"], covered=float(d["covered"]), runs=runs)


@dataclass(frozen=True, kw_only=True)
class Schedule:
    mission: str
    status: Status
    objective: float
    makespan: float
    solve_seconds: float
    tasks: tuple[ScheduledTask, ...]
    dropped: tuple[str, ...] = ()
    travel: tuple[TravelLeg, ...] = ()
    stats: dict[str, Any] = field(default_factory=dict)  # solver figures (bound, first solution time)
    goals: tuple[GoalMet, ...] = ()  # the mission's goals, in the file's order (older plan files: none)
    surveys: tuple[SurveyPlan, ...] = ()  # who flies which pieces of each survey, and their lanes

    def task(self, name: str) -> ScheduledTask:
        for t in self.tasks:
            if t.task == name:
                return t
        raise KeyError(name)

    def agents(self) -> tuple[str, ...]:
        """Every vehicle that takes part in a task or travels, sorted."""
        names = {a for t in self.tasks for a in t.agents} | {leg.agent for leg in self.travel}
        return tuple(sorted(names))

    def to_dict(self) -> dict[str, Any]:
        return {
            "mission": self.mission,
            "status": self.status,
            "objective": round(self.objective, 6),
            "makespan": self.makespan,
            "solve_seconds": round(self.solve_seconds, 3),
            "tasks": [
                {
                    "task": t.task,
                    "recipe": t.recipe,
                    "start": t.start,
                    "end": t.end,
                    "agents": {a: dict(u) for a, u in t.agents.items()},
                    "at": t.at,
                }
                for t in self.tasks
            ],
            "dropped": list(self.dropped),
            "travel": [
                {
                    "agent": leg.agent,
                    "from": leg.origin,
                    "to": leg.to,
                    "start": leg.start,
                    "end": leg.end,
                    "path": list(leg.path),
                }
                for leg in self.travel
            ],
            "goals": [{"goal": g.goal, "op": g.op, "met": g.met, "tasks": list(g.tasks)} for g in self.goals],
        } | ({"surveys": [s.to_dict() for s in self.surveys]} if self.surveys else {})

    def to_json(self, **kw: Any) -> str:
        return json.dumps(self.to_dict(), **kw)

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> Schedule:
        return cls(
            mission=d["mission"],
            status=d["status"],
            objective=float(d["objective"]),
            makespan=float(d["makespan"]),
            solve_seconds=float(d.get("solve_seconds", 0.0)),
            tasks=tuple(
                ScheduledTask(
                    task=t["task"],
                    recipe=t["recipe"],
                    start=float(t["start"]),
                    end=float(t["end"]),
                    at=t.get("at"),
                    agents={a: {s: int(n) for s, n in u.items()} for a, u in t["agents"].items()},
                )
                for t in d["tasks"]
            ),
            dropped=tuple(d.get("dropped", ())),
            travel=tuple(
                TravelLeg(
                    agent=leg["agent"],
                    origin=leg["from"],
                    to=leg["to"],
                    start=float(leg["start"]),
                    end=float(leg["end"]),
                    path=tuple(leg["path"]),
                )
                for leg in d.get("travel", ())
            ),
            goals=tuple(
                GoalMet(goal=g["goal"], op=g["op"], met=bool(g["met"]), tasks=tuple(g.get("tasks", ())))
                for g in d.get("goals", ())
            ),
            surveys=tuple(SurveyPlan.from_dict(s) for s in d.get("surveys", ())),
        )
