"""The controller's seam to missions.repair (its contract: Failure, ExecutionState, RepairResult), and
the repair the controller is waiting for."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from missions.repair import (
    ExecutionState,
    Failure,
    RepairResult,
    apply_failure,
    contingencies,
    repair,
    replan_from_scratch,
)

if TYPE_CHECKING:  # diagnosis imports Failure from here
    from gcs.execution.diagnosis import Diagnosis

__all__ = [
    "ExecutionState",
    "Failure",
    "Pending",
    "RepairResult",
    "apply_failure",
    "contingencies",
    "failure_from_json",
    "repair",
    "replan_from_scratch",
]


@dataclass(frozen=True, kw_only=True)
class Pending:
    """The event being repaired: its diagnosis, whether the repair is from scratch, and its result once
    it came back (while it waits for the operator's approval); changed by `phase.Course` alone."""

    event: int
    diagnosis: Diagnosis
    scratch: bool = False
    result: RepairResult | None = None


def failure_from_json(d: Mapping[str, Any]) -> Failure:
    """A Failure as the journal wrote it: its JSON lists (road, scope) back to tuples."""
    kw: dict[str, Any] = {k: tuple(x) if k in ("road", "scope") else x for k, x in d.items()}
    return Failure(**kw)
