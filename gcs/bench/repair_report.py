"""What `gcs bench repair` measures and prints: the stability of a repaired plan against the plan before the
failure (tasks moved, start shifts, vehicles re-uploaded, items rewritten), the per-size medians, the table."""

from __future__ import annotations

import statistics
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any, TypedDict

from gcs.fleetplan import prepare
from missions.errors import ElaiaError
from missions.repair import RepairResult
from missions.schedule import Schedule
from vehicles.items import MissionItem, equal_on_wire


@dataclass(frozen=True, kw_only=True)
class Run:
    """One rival on one case."""

    status: str
    first_s: float | None = None
    final_s: float | None = None
    objective: float | None = None
    level: int | None = None
    scope_tasks: int | None = None
    scope_vehicles: int | None = None
    moved_tasks: int | None = None  # tasks whose vehicles changed (dropped or added ones included)
    shift_s: float | None = None  # Σ |start shift| over the tasks both plans hold
    uploads: int | None = None  # vehicles re-uploaded
    items: int | None = None  # mission items rewritten, over all vehicles
    widened: int = 0
    widen_adopted: bool = False
    message: str | None = None


@dataclass(frozen=True, kw_only=True)
class Case:
    size: int
    seed: int
    vehicles: int
    failure: str
    at: float
    depth: int | None = None
    largest: int | None = None  # children of the team plan's largest node
    small_share: float | None = None
    runs: dict[str, Run] = field(default_factory=dict)
    message: str | None = None

    def best(self) -> float | None:
        objectives = [r.objective for r in self.runs.values() if r.objective is not None]
        return min(objectives) if objectives else None

    def gap(self, rival: str) -> float | None:
        """(rival − best) / |best| (objectives are minimised): 0 for the best."""
        best, r = self.best(), self.runs.get(rival)
        if best is None or r is None or r.objective is None:
            return None
        return (r.objective - best) / max(1.0, abs(best))


def _rewritten(old: tuple[MissionItem, ...], new: tuple[MissionItem, ...]) -> int:
    """Items that differ on the wire between two lists (seq-0 home aside), length difference included."""
    same = sum(1 for a, b in zip(old[1:], new[1:], strict=False) if equal_on_wire(a, b))
    return max(len(old), len(new)) - min(1, len(old), len(new)) - same


class Stability(TypedDict, total=False):
    """What `stability` measures; uploads and items only where the repaired plan projects."""

    moved_tasks: int
    shift_s: float
    uploads: int
    items: int


def stability(
    before: Schedule,
    before_items: Mapping[str, tuple[MissionItem, ...]],
    r: RepairResult,
    lost: str | None,
    done: frozenset[str],
) -> Stability:
    """Distance from the plan before the failure to the repaired one (Fox et al. 2006)."""
    old = {t.task: t for t in before.tasks if t.task not in done}
    new = {t.task: t for t in r.schedule.tasks if t.task not in done}
    moved = sum(
        1
        for n in set(old) | set(new)
        if set(old[n].agents if n in old else ()) - {lost} != set(new[n].agents if n in new else ()) - {lost}
    )
    shift = sum(abs(new[n].start - old[n].start) for n in set(old) & set(new))
    out: Stability = {"moved_tasks": moved, "shift_s": round(shift, 1)}
    try:
        after = prepare(r.mission, r.schedule).items
    except ElaiaError:
        return out
    counts = {v: _rewritten(before_items.get(v, ()), items) for v, items in after.items() if v != lost}
    out["uploads"], out["items"] = sum(1 for n in counts.values() if n), sum(counts.values())
    return out


def _f(x: float | None, fmt: str = ".2f") -> str:
    return "-" if x is None else format(x, fmt)


def row_text(c: Case, rivals: list[str]) -> str:
    parts = [f"{c.size:>4} {c.seed:>2} {c.failure[:26]:<26} {c.at:>6.0f} d{c.depth}"]
    for name in rivals:
        r = c.runs[name]
        gap = c.gap(name)
        level = "" if r.level is None or name in ("warm", "scratch") else f"L{r.level}{'+' if r.widen_adopted else ''} "
        parts.append(
            f"| {level}{_f(r.first_s)}/{_f(r.final_s)}s {_f(r.objective, '.0f')} "
            f"{'-' if gap is None else f'{100 * gap:+.1f}%'} mv{_f(r.moved_tasks, 'd')} "
            f"sh{_f(r.shift_s, '.0f')} up{_f(r.uploads, 'd')} it{_f(r.items, 'd')}"
        )
    return " ".join(parts)


def _median(xs: list) -> float | None:
    xs = [x for x in xs if x is not None]
    return statistics.median(xs) if xs else None


def summarise(cases: list[Case], rivals: list[str]) -> list[dict[str, Any]]:
    """Per size and rival: medians, the share within 2 % of the best, and the time ratio to `warm`."""
    out = []
    for size in dict.fromkeys(c.size for c in cases):
        cs = [c for c in cases if c.size == size]
        for name in rivals:
            rs = [c.runs[name] for c in cs]
            gaps = [c.gap(name) for c in cs]
            ratios = [
                c.runs["warm"].final_s / r.final_s
                for c, r in zip(cs, rs, strict=True)
                if "warm" in c.runs and r.objective is not None and r.final_s and c.runs["warm"].final_s
            ]
            out.append(
                {
                    "size": size,
                    "rival": name,
                    "n": len(cs),
                    "solved": sum(r.objective is not None for r in rs),
                    "median_first_s": _median([r.first_s for r in rs]),
                    "median_final_s": _median([r.final_s for r in rs]),
                    "median_warm_over_this": _median(ratios),
                    "within_2pct": sum(1 for g in gaps if g is not None and g <= 0.02),
                    "median_gap": _median(gaps),
                    "max_gap": max((g for g in gaps if g is not None), default=None),
                    "median_moved_tasks": _median([r.moved_tasks for r in rs]),
                    "median_shift_s": _median([r.shift_s for r in rs]),
                    "median_uploads": _median([r.uploads for r in rs]),
                    "median_items": _median([r.items for r in rs]),
                    "median_level": _median([r.level for r in rs]),
                    "widen_adopted": sum(r.widen_adopted for r in rs),
                }
            )
    return out


def summary_table(summary: list[dict[str, Any]]) -> str:
    """The summary as a markdown table (what docs/benchmarks.md quotes)."""
    lines = [
        "| tasks | rival | solved | first s | final s | warm ÷ this | ≤ 2 % of best | gap median / max "
        "| tasks moved | Σ shift s | vehicles re-uploaded | items rewritten | level |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]

    def pct(x: float | None) -> str:
        return "-" if x is None else f"{100 * x:+.1f} %"

    for s in summary:
        lines.append(
            f"| {s['size']} | {s['rival']} | {s['solved']}/{s['n']} | {_f(s['median_first_s'])} | "
            f"{_f(s['median_final_s'])} | {_f(s['median_warm_over_this'], '.1f')}× | {s['within_2pct']}/{s['n']} | "
            f"{pct(s['median_gap'])} / {pct(s['max_gap'])} | {_f(s['median_moved_tasks'], '.0f')} | "
            f"{_f(s['median_shift_s'], '.0f')} | {_f(s['median_uploads'], '.0f')} | {_f(s['median_items'], '.0f')} | "
            f"{_f(s['median_level'], '.0f')} |"
        )
    return "\n".join(lines)
