"""What a front end may read of a running mission: a frozen view of the controller, taken on the runner's
loop, so that the console never holds the controller's own (changing) sets and dicts."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

from gcs.execution.active import ActivePlan
from gcs.execution.phase import Phase
from gcs.execution.repairing import RepairResult


@dataclass(frozen=True, kw_only=True)
class RunSnapshot:
    plan: ActivePlan  # the version being executed (itself immutable)
    phase: Phase
    current: Mapping[str, int]  # vehicle -> its current item, as the controller counts it
    fired: frozenset[str]  # transitions fired
    done: frozenset[str]  # tasks done
    paused: frozenset[str]
    halted: frozenset[str]  # in their reaction, waiting for a repaired plan
    proposal: RepairResult | None  # the repair that came back and waits (or waited) for approval
    now: float | None  # mission time, once the mission clock runs

    def marking(self) -> dict[str, frozenset[str]]:
        """Place -> the vehicles whose token is in it."""
        out: dict[str, set[str]] = {}
        for v in self.plan.net.colours:
            for place in self.plan.token_places(v, tuple(self.fired)):
                out.setdefault(place, set()).add(v)
        return {k: frozenset(vs) for k, vs in out.items()}
