"""Planner settings and the inputs beside the mission: solver config, minimal perturbation, the repair boundary."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

from missions.schedule import Schedule, ScheduledTask

SCALE = 1000  # objective coefficients are weights × values on a 1/1000 grid
CONSUMABLE_SCALE = 100
LARGE_MODEL = 20_000  # constraints; beyond this presolve is kept light (see plan())
# CP-SAT keeps integers within ±2^62 and sums the objective's terms in them: the horizon (in time
# steps) stays far below, so that makespan × the time weight (× 10^6) cannot overflow either
MAX_STEPS = 2**40
LAZY_ROUNDS = 2  # rounds of lazily added travel pairs before the rest is added at once (see plan())
# The one-worker re-solve that makes a parallel optimum reproducible (see _canonical) gets this much
# deterministic time (CP-SAT's machine-independent work count, about a second of one core), and at
# least CANONICAL_SECONDS of wall time even when the search used the whole time limit.
CANONICAL_DTIME = 0.1
CANONICAL_SECONDS = 1.0


@dataclass(frozen=True, kw_only=True)
class PlannerConfig:
    """Solver settings; tests pin `workers` and `seed`."""

    time_limit: float = 10.0
    workers: int = 2
    seed: int = 0
    redundant: bool = True  # per-service and fleet-wide cumulatives (they matter on MSPSP)
    # shared-provider service-pair cumulatives and energetic makespan bounds (implied.py); off: on
    # MSPSP they proved no more optima and slowed some proofs (docs/benchmarks-planner.md)
    implied: bool = False
    # lex symmetry breaking among interchangeable vehicles (implied.py; with `implied` only): off, it
    # slowed MSPSP proofs (docs/benchmarks-planner.md)
    symmetry: bool = False
    explain: bool = True  # on infeasibility, find which constraints conflict
    on_solution: Callable[[float, float], None] | None = None  # (seconds, objective) per improvement
    lazy_pairs: int = 5_000  # travel pairs beyond which they enter the model only when a solution breaks them
    # the same plan for the same mission, limits and seed, however the threads ran (see _canonical)
    reproducible: bool = True
    perturbation: Perturbation | None = None  # minimal perturbation: also minimise the distance to a plan


@dataclass(frozen=True, kw_only=True)
class Perturbation:
    """Penalties, in objective units, for departing from `reference` (plan stability, Fox et al. 2006).

    `per_change` for each (task, vehicle) pair added to or removed from the reference's staffing, a
    task the plan drops counting as all its vehicles removed; `per_second` for each second a task's
    start moves from the reference's. Tasks the reference does not schedule cost nothing.
    """

    reference: Schedule
    per_change: float = 1.0
    per_second: float = 0.01


@dataclass(frozen=True, kw_only=True)
class Boundary:
    """What repair fixes: tasks already decided, and when and where each vehicle becomes free."""

    fixed: tuple[ScheduledTask, ...] = ()
    not_before: float = 0.0  # no unfixed task starts earlier
    vehicle_at: dict[str, tuple[str | None, float]] = field(default_factory=dict)  # name -> (point, time)
    # The fixed tasks came before `vehicle_at` (a branch at a choice point: they are the plan so far,
    # and `vehicle_at` is where each vehicle is after them), so only the unfixed tasks start from it.
    # Otherwise (repair) the fixed tasks are still ahead of the vehicles and must be reachable too.
    fixed_are_past: bool = False
