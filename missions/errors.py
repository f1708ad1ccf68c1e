"""The project's error tree: one root, a subclass per layer; only `gcs` words them for operators."""

from __future__ import annotations

from dataclasses import dataclass

from elaia.errors import ElaiaError

__all__ = ["ElaiaError", "MissionFileError", "NetError", "PlanningError", "Problem"]


@dataclass(frozen=True, kw_only=True)
class Problem:
    """One mistake in a mission file: where it is and what was expected."""

    path: str  # key path, e.g. "tasks.stereo.recipes[0].needs"
    message: str
    line: int | None = None

    def render(self, source: str) -> str:
        where = f"{source}:{self.line}" if self.line else source
        return f"{where}: {self.path}: {self.message}" if self.path else f"{where}: {self.message}"


class MissionFileError(ElaiaError):
    """A mission file that did not validate; carries every problem found, not just the first."""

    title = "invalid mission file"

    def __init__(self, source: str, problems: list[Problem]) -> None:
        self.source = source
        self.problems = tuple(problems)
        super().__init__("\n".join(p.render(source) for p in self.problems))


class PlanningError(ElaiaError):
    """The planner could not produce a plan (infeasible, or no solution in time)."""

    title = "no plan"

    def __init__(self, message: str, *, status: str, conflicts: tuple[str, ...] = ()) -> None:
        self.status = status
        self.conflicts = conflicts
        text = message if not conflicts else message + "\n" + "\n".join(f"  - {c}" for c in conflicts)
        super().__init__(text)


class NetError(ElaiaError):
    """A Petri-net operation was refused (not enabled, bad structure, bad name)."""

    title = "plan net error"
