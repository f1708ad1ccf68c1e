"""Local plan repair (paper: "Replanning"): `scope` climbs the team plan from the lowest node holding the
failure (`failure`), each `attempt` rebuilds and solves the scope's sub-problem (`subproblem`), `result`
merges it into the schedule; `borrow` lends vehicles of other subteams; `rivals` are the baselines;
`contingencies` the ready repairs per identified event."""

from missions.repair.contingencies import contingencies
from missions.repair.failure import apply_failure
from missions.repair.result import RepairResult, past_legs
from missions.repair.rivals import replan_from_scratch, replan_warm
from missions.repair.scope import repair
from missions.repair.values import (
    KINDS,
    PAPER,
    ExecutionState,
    Failure,
    FailureKind,
    RepairError,
    RepairPolicy,
    state_at,
)

__all__ = [
    "KINDS",
    "PAPER",
    "ExecutionState",
    "Failure",
    "FailureKind",
    "RepairError",
    "RepairPolicy",
    "RepairResult",
    "apply_failure",
    "contingencies",
    "past_legs",
    "repair",
    "replan_from_scratch",
    "replan_warm",
    "state_at",
]
