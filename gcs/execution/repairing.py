"""The controller's seam to missions.repair (its contract: Failure, ExecutionState, RepairResult)."""

from __future__ import annotations

from missions.repair import (
    ExecutionState,
    Failure,
    RepairResult,
    apply_failure,
    contingencies,
    repair,
    replan_from_scratch,
)

__all__ = ["ExecutionState", "Failure", "RepairResult", "apply_failure", "contingencies", "repair",
           "replan_from_scratch"]
