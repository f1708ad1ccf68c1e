"""The values of a repair request: the failure, the execution state, the policy, and the error of a bad request."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Literal

from missions.errors import ElaiaError
from missions.repair.subproblem import EPS
from missions.schedule import Schedule

FailureKind = Literal[
    "vehicle_lost", "service_lost", "late", "road_blocked", "battery_low", "task_failed", "operator_replan"
]


KINDS: tuple[str, ...] = (
    "vehicle_lost",
    "service_lost",
    "late",
    "road_blocked",
    "battery_low",
    "task_failed",
    "operator_replan",
)


class RepairError(ElaiaError):
    """A repair request that does not fit the mission (unknown vehicle, task or road)."""

    title = "bad repair request"


@dataclass(frozen=True, kw_only=True)
class Failure:
    kind: FailureKind
    vehicle: str | None = None  # the vehicle in trouble
    service: str | None = None  # service_lost: the failed service (e.g. "cam_ir")
    task: str | None = None  # the task impacted directly (late, task_failed, service_lost during it)
    road: tuple[str, str] | None = None  # road_blocked: the closed road (two point names)
    scope: tuple[str, ...] = ()  # operator_replan: the tasks the operator asks to re-plan (empty: all unfinished)


@dataclass(frozen=True, kw_only=True)
class ExecutionState:
    now: float  # mission time, seconds since start
    done: frozenset[str] = frozenset()
    running: frozenset[str] = frozenset()
    positions: Mapping[str, tuple[float, float]] = field(default_factory=dict)  # vehicle -> (east, north) m
    at_point: Mapping[str, str] = field(default_factory=dict)  # vehicle -> point name when at one
    consumed: Mapping[str, Mapping[str, float]] = field(default_factory=dict)  # vehicle -> consumable -> used


@dataclass(frozen=True, kw_only=True)
class RepairPolicy:
    """When a successful local repair also tries wider scopes (the paper climbs only on failure).

    After the lowest scope succeeds, if its objective is worse than the plan's before the failure by
    more than `widen_if_worse` (relative), the parent scope is re-solved, warm-started from the
    repaired plan, within `widen_time_limit` s; the wider plan is adopted only if it beats the
    adopted one by more than `adopt_if_better` (relative), so that locality wins ties. Up to
    `widen_levels` levels, and never past the planner's time limit in all. `widen_levels=0` is the
    paper's policy. A scope with more than `widen_max_share` of the fleet is not tried: that is a
    whole-team replan, which on 200 tasks spent the whole widening time building its model and found
    nothing better (generated 200 tasks, 60 vehicles: 6.6 s for no gain). Last, a repair still poor
    borrows up to `borrow` vehicles from other subteams (paper, example 4: a subteam asks the others
    for an agent): the nearest that offer a service the scope needs, their own tasks kept fixed;
    and if that is still poor, with the lenders' subteams, their tasks free to move as well
    (`borrow_teams`; generated 100 tasks, a copter lost: 332 alone, 332 with lenders, 262 with
    their subteams, 254 from scratch over the whole team). A repair still worse than the plan before
    by more than `whole_team_if_worse` after all that tries the whole team, warm-started from it, in
    the time left (`widen_max_share` aside): the failure was too large for any bounded scope.
    """

    widen_levels: int = 2
    widen_if_worse: float = 0.02
    adopt_if_better: float = 0.02
    widen_time_limit: float = 5.0
    widen_max_share: float = 0.5
    borrow: int = 3  # then, if still poor: the scope with up to this many vehicles lent by other subteams
    borrow_teams: bool = True  # and then with the lenders' subteams and their tasks as well
    # and last, the whole team in the time left (None: never). Off by default: it gained one case of 30 in
    # `gcs bench repair` and let the slowest repairs overrun the time limit (docs/benchmarks.md)
    whole_team_if_worse: float | None = None


# climb only when a scope finds no repair
PAPER = RepairPolicy(widen_levels=0, borrow=0, borrow_teams=False, whole_team_if_worse=None)


def state_at(schedule: Schedule, now: float) -> ExecutionState:
    """The execution state if everything went to plan until `now` (positions left to the schedule)."""
    done = frozenset(t.task for t in schedule.tasks if t.end <= now + EPS)
    running = frozenset(t.task for t in schedule.tasks if t.start <= now + EPS and t.task not in done)
    return ExecutionState(now=now, done=done, running=running)
