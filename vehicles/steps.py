"""What one vehicle does, step by step, in the plan's own terms: the input of the item builder."""

from __future__ import annotations

from dataclasses import dataclass, field


@dataclass(frozen=True, kw_only=True)
class Waypoint:
    name: str
    east: float
    north: float


@dataclass(frozen=True, kw_only=True)
class Goto:
    """Move through `way` (every point after the current one, the destination last)."""

    ref: str
    way: tuple[Waypoint, ...]


@dataclass(frozen=True, kw_only=True)
class Hold:
    """Wait where it is until the GCS fires synchronisation transition `ref` and releases it."""

    ref: str


@dataclass(frozen=True, kw_only=True)
class Work:
    """Use services for `duration` seconds for plan place `ref` (a task's recipe)."""

    ref: str
    services: dict[str, int] = field(default_factory=dict)
    duration: float = 0.0
    label: str = ""


@dataclass(frozen=True, kw_only=True)
class Sweep:
    """Fly `way` in order for survey place `ref`; after reaching a point, set the camera's trigger distance
    to its `trigger` (metres; 0 stops it; None leaves it): lanes with the camera on, turns with it off."""

    ref: str
    way: tuple[tuple[Waypoint, float | None], ...]
    label: str = ""


Step = Goto | Hold | Work | Sweep
