"""The vehicles the plan does not move on right now, and why: halted in their reaction, paused, held by
the operator, aborted. Owned by the controller, shared with its parts (sans-IO)."""

from __future__ import annotations

from dataclasses import dataclass, field


@dataclass
class Stops:
    halted: set[str] = field(default_factory=set)  # in their reaction mode, waiting for the repaired plan
    paused: set[str] = field(default_factory=set)
    held: set[str] = field(default_factory=set)  # paused by the operator's hold (a mode), resumed in AUTO
    aborted: set[str] = field(default_factory=set)

    def stopped(self, v: str) -> bool:
        """Whether `v` waits (or is out): no transition fires for it."""
        return v in self.halted or v in self.paused or v in self.aborted
