"""Repair benchmark: local repair vs from-scratch replanning on generated missions with one injected failure.

Per mission (missions.benchmarks.repair_cases: regional subteams, a witness plan by construction):
a first plan (each region solved by the planner on its own, warm-started from the witness, then
put together), its team plan, then one failure at a random time (a vehicle or a service
lost, or a vehicle late for its next task). Local repair (`missions.repair.repair`) and the
baseline (`replan_from_scratch`) solve the same situation; compared: solve time, objective,
vehicles re-uploaded (MAVLink items that differ on the wire, seq-0 home aside), plan stability
(tasks whose recipe, vehicles or times changed), and re-uploads outside the repaired subtree.
"""

from __future__ import annotations

import argparse
import json
import platform
import random
import statistics
import sys
import time
from dataclasses import asdict, dataclass
from pathlib import Path

from gcs.fleetplan import prepare
from missions.benchmarks.repair_cases import first_plan, generate
from missions.errors import ElaiaError, PlanningError
from missions.model import Mission
from missions.net.build import build_net
from missions.net.hierarchy import team_plan
from missions.planner import PlannerConfig
from missions.repair import (
    ExecutionState,
    Failure,
    RepairPolicy,
    RepairResult,
    repair,
    replan_from_scratch,
    state_at,
)
from missions.repair_scope import locate
from missions.schedule import Schedule
from vehicles.items import equal_on_wire


@dataclass(frozen=True, kw_only=True)
class Row:
    size: int
    seed: int
    vehicles: int
    first_plan: str  # planner status, or "witness"
    failure: str
    at: float
    level: int | None = None
    depth: int | None = None  # the team plan's deepest level
    scope_tasks: int | None = None
    scope_vehicles: int | None = None
    local_s: float | None = None
    local_status: str | None = None
    local_objective: float | None = None
    local_changed_tasks: int | None = None
    local_uploads: int | None = None
    widened: int = 0  # wider scopes tried after the local success (RepairPolicy)
    widen_adopted: bool = False
    widen_s: float = 0.0  # of local_s
    outside_uploads: int | None = None  # re-uploaded vehicles outside the repaired subtree
    scratch_s: float | None = None
    scratch_status: str | None = None
    scratch_objective: float | None = None
    scratch_changed_tasks: int | None = None
    scratch_uploads: int | None = None
    message: str | None = None

    @property
    def time_ratio(self) -> float | None:
        if self.local_s is None or self.scratch_s is None or self.local_s <= 0:
            return None
        return self.scratch_s / self.local_s

    @property
    def objective_gap(self) -> float | None:
        """(local − scratch) / |scratch|: positive when local repair is worse (objectives are minimised)."""
        if self.local_objective is None or self.scratch_objective is None:
            return None
        return (self.local_objective - self.scratch_objective) / max(1.0, abs(self.scratch_objective))


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--sizes", default="20,50,100,200", help="task counts, comma-separated (default 20,50,100,200)")
    p.add_argument("--seeds", type=int, default=3, metavar="N", help="missions per size (default 3)")
    p.add_argument("--time-limit", type=float, default=10.0, metavar="S",
                   help="solver limit per repair attempt and for the from-scratch replan (default 10)")
    p.add_argument("--plan-time-limit", type=float, default=5.0, metavar="S",
                   help="solver limit per region for the first plan, warm-started from the witness (default 5)")
    p.add_argument("--workers", type=int, default=2, help="CP-SAT worker threads (default 2)")
    d = RepairPolicy()
    p.add_argument("--widen-levels", type=int, default=d.widen_levels, metavar="N",
                   help=f"levels a poor local repair may widen (0: the paper's policy, climb only on failure; "
                        f"default {d.widen_levels})")
    p.add_argument("--widen-if-worse", type=float, default=d.widen_if_worse, metavar="F",
                   help=f"widen when the repair is worse than the plan before the failure by more than F "
                        f"(relative; negative: widen every repair; default {d.widen_if_worse:g})")
    p.add_argument("--adopt-if-better", type=float, default=d.adopt_if_better, metavar="F",
                   help=f"adopt the wider plan when it is better by more than F (relative, default {d.adopt_if_better:g})")
    p.add_argument("--widen-time-limit", type=float, default=d.widen_time_limit, metavar="S",
                   help=f"solver limit per wider scope, model building aside (default {d.widen_time_limit:g})")
    p.add_argument("--json", metavar="FILE", help="also write every figure as JSON to FILE")


def _sizes(text: str) -> list[int]:
    try:
        sizes = [int(x) for x in text.split(",") if x.strip()]
    except ValueError:
        raise ElaiaError(f"--sizes: expected task counts like 20,50,100, got {text!r}") from None
    if not sizes or any(n < 4 for n in sizes):
        raise ElaiaError("--sizes: every size must be at least 4 tasks")
    return sizes


def inject(mission: Mission, schedule: Schedule, rng: random.Random) -> tuple[Failure, ExecutionState]:
    """One failure at a random time between 15 % and 60 % of the plan: a vehicle lost, a service lost, or a
    vehicle late (it is where the plan had it 30-120 s earlier) for its next task."""
    now = round(rng.uniform(0.15, 0.6) * schedule.makespan, 1)
    ahead = [t for t in schedule.tasks if t.end > now]
    kind = rng.choice(("vehicle_lost", "service_lost", "late"))
    if kind == "vehicle_lost":
        v = rng.choice(sorted({a for t in ahead for a in t.agents}))
        return Failure(kind="vehicle_lost", vehicle=v), state_at(schedule, now)
    if kind == "service_lost":
        used = sorted({(a, s) for t in ahead for a, u in t.agents.items() for s in u
                       if sum(1 for w in mission.vehicles.values() if w.services.get(s)) > 1})
        v, s = rng.choice(used)
        return Failure(kind="service_lost", vehicle=v, service=s), state_at(schedule, now)
    upcoming = sorted((t for t in schedule.tasks if t.start > now and t.at), key=lambda t: t.start)
    task = upcoming[0] if upcoming else max(schedule.tasks, key=lambda t: t.start)
    v = rng.choice(sorted(task.agents))
    when = task.start + 1.0
    earlier = max(0.0, when - rng.uniform(30.0, 120.0))
    where = locate(mission, schedule, v, earlier, at_point={}, positions={})
    xy = where.xy if where.point is None else mission.map.points[where.point]
    base = state_at(schedule, when)
    state = ExecutionState(now=when, done=base.done, running=base.running - {task.task}, positions={v: xy})
    return Failure(kind="late", vehicle=v, task=task.task), state


def _uploads(before: dict, mission: Mission, schedule: Schedule) -> set[str] | None:
    """Vehicles whose items differ on the wire (seq-0 home aside); None when the new plan has no items."""
    try:
        after = prepare(mission, schedule).items
    except ElaiaError:
        return None
    out = set()
    for v, items in after.items():
        old = before.get(v, ())
        if len(old) != len(items) or not all(equal_on_wire(a, b) for a, b in zip(old[1:], items[1:], strict=True)):
            out.add(v)
    return out


def _changed_uploads(r: RepairResult, before: dict, lost: str | None) -> set[str] | None:
    up = _uploads(before, r.mission, r.schedule)
    return None if up is None else up - {lost}


def policy(args: argparse.Namespace) -> RepairPolicy:
    """The repair policy the flags ask for."""
    if args.widen_levels < 0 or args.widen_time_limit <= 0:
        raise ElaiaError("--widen-levels must be 0 or more and --widen-time-limit more than 0")
    return RepairPolicy(widen_levels=args.widen_levels, widen_if_worse=args.widen_if_worse,
                        adopt_if_better=args.adopt_if_better, widen_time_limit=args.widen_time_limit)


def run_case(size: int, seed: int, args: argparse.Namespace) -> Row:
    case = generate(size, seed)
    mission = case.mission
    config = PlannerConfig(time_limit=args.time_limit, workers=args.workers, seed=0, explain=False)
    first = first_plan(case, PlannerConfig(time_limit=args.plan_time_limit, workers=args.workers, seed=0,
                                           explain=False))
    first_status = "witness" if "witness" in first.stats.get("regions", ()) else first.status
    rng = random.Random(f"inject:{seed}:{size}")
    failure, state = inject(mission, first, rng)
    words = f"{failure.kind} {failure.vehicle or ''}{' ' + failure.service if failure.service else ''}" \
            f"{' ' + failure.task if failure.task else ''}".strip()
    common = dict(size=size, seed=seed, vehicles=len(mission.vehicles), first_plan=first_status, failure=words,
                  at=state.now)
    try:
        team = team_plan(build_net(first, mission))
        before = prepare(mission, first).items
    except ElaiaError as e:
        return Row(**common, message=f"no team plan: {e}")
    lost = failure.vehicle if failure.kind == "vehicle_lost" else None
    fields: dict[str, object] = {"depth": len(team.levels()) - 1}
    messages = []
    started = time.perf_counter()
    try:
        local = repair(mission, first, team, failure, state, config, policy(args))
        ups = _changed_uploads(local, before, lost)
        fields.update(widened=len(local.widened), widen_adopted=any(w[4] for w in local.widened),
                      widen_s=round(sum(w[2] for w in local.widened), 3), level=local.level, scope_tasks=len(local.scope_tasks), scope_vehicles=len(local.scope_vehicles),
                      local_s=local.seconds, local_status=local.schedule.status,
                      local_objective=round(local.schedule.objective, 3), local_changed_tasks=len(local.changed_tasks),
                      local_uploads=None if ups is None else len(ups),
                      outside_uploads=None if ups is None else len(ups - set(local.scope_vehicles)))
    except PlanningError as e:
        fields.update(local_s=time.perf_counter() - started, local_status=e.status)
        messages.append(f"local: {str(e).splitlines()[0]}")
    started = time.perf_counter()
    try:
        scratch = replan_from_scratch(mission, first, failure, state, config)
        ups = _changed_uploads(scratch, before, lost)
        fields.update(scratch_s=scratch.seconds, scratch_status=scratch.schedule.status,
                      scratch_objective=round(scratch.schedule.objective, 3),
                      scratch_changed_tasks=len(scratch.changed_tasks), scratch_uploads=None if ups is None else len(ups))
    except PlanningError as e:
        fields.update(scratch_s=time.perf_counter() - started, scratch_status=e.status)
        messages.append(f"scratch: {str(e).splitlines()[0]}")
    return Row(**common, **fields, message="; ".join(messages) or None)


def _f(x: float | None, fmt: str = ".2f") -> str:
    return "-" if x is None else format(x, fmt)


ROW = "{:>5} {:>4} {:>4} {:<9} {:<30} {:>7} {:>6} {:>9} {:>8} {:>8} {:>9} {:>7} {:>6} {:>6} {:>5}"
HEAD = ROW.format("tasks", "seed", "veh", "1st plan", "failure", "at s", "level", "scope t/v", "local s", "scratch",
                  "ratio", "gap %", "up l/s", "chg l/s", "out")


def _row(r: Row) -> str:
    scope = "-" if r.scope_tasks is None else f"{r.scope_tasks}/{r.scope_vehicles}"
    level = "-" if r.level is None else f"{r.level}/{r.depth}" + ("+" if r.widen_adopted else "~" if r.widened else "")
    gap = None if r.objective_gap is None else 100 * r.objective_gap
    scratch = _f(r.scratch_s) + ("" if r.scratch_status in ("optimal", "feasible") else "!")
    local = _f(r.local_s) + ("" if r.local_status in ("optimal", "feasible") else "!")
    return ROW.format(r.size, r.seed, r.vehicles, r.first_plan, r.failure[:30], _f(r.at, ".0f"), level, scope, local,
                      scratch, _f(r.time_ratio, ".1f"), _f(gap, ".1f"),
                      f"{_f(r.local_uploads, 'd')}/{_f(r.scratch_uploads, 'd')}",
                      f"{_f(r.local_changed_tasks, 'd')}/{_f(r.scratch_changed_tasks, 'd')}",
                      _f(r.outside_uploads, "d"))


def _median(xs: list[float]) -> float | None:
    return statistics.median(xs) if xs else None


def summarise(rows: list[Row]) -> list[dict[str, object]]:
    out = []
    for size in dict.fromkeys(r.size for r in rows):
        rs = [r for r in rows if r.size == size]
        both = [r for r in rs if r.objective_gap is not None]
        out.append({
            "size": size, "n": len(rs),
            "local_solved": sum(r.local_objective is not None for r in rs),
            "scratch_solved": sum(r.scratch_objective is not None for r in rs),
            "median_local_s": _median([r.local_s for r in rs if r.local_objective is not None]),
            "median_scratch_s": _median([r.scratch_s for r in rs if r.scratch_s is not None]),
            "median_time_ratio": _median([r.time_ratio for r in rs if r.time_ratio is not None
                                          and r.local_objective is not None]),
            "median_objective_gap": _median([r.objective_gap for r in both]),
            "max_objective_gap": max((r.objective_gap for r in both), default=None),
            "median_local_uploads": _median([r.local_uploads for r in rs if r.local_uploads is not None]),
            "median_scratch_uploads": _median([r.scratch_uploads for r in rs if r.scratch_uploads is not None]),
            "median_local_changed_tasks": _median([r.local_changed_tasks for r in rs
                                                   if r.local_changed_tasks is not None]),
            "median_scratch_changed_tasks": _median([r.scratch_changed_tasks for r in rs
                                                     if r.scratch_changed_tasks is not None]),
            "outside_uploads": sum(r.outside_uploads or 0 for r in rs),
            "widened": sum(r.widened > 0 for r in rs), "widen_adopted": sum(r.widen_adopted for r in rs),
        })
    return out


def _summary_table(summary: list[dict[str, object]]) -> str:
    fmt = "{:>5} {:>3} {:>9} {:>9} {:>9} {:>10} {:>9} {:>9} {:>10} {:>11} {:>8} {:>9}"
    lines = [fmt.format("tasks", "n", "solved l/s", "local s", "scratch s", "time ×", "gap %", "max gap %",
                        "uploads l/s", "changed l/s", "outside", "widened")]
    for s in summary:
        def pct(x: object) -> str:
            return "-" if x is None else f"{100 * x:.1f}"

        lines.append(fmt.format(
            s["size"], s["n"], f"{s['local_solved']}/{s['scratch_solved']}", _f(s["median_local_s"]),
            _f(s["median_scratch_s"]), _f(s["median_time_ratio"], ".1f"), pct(s["median_objective_gap"]),
            pct(s["max_objective_gap"]), f"{_f(s['median_local_uploads'], '.0f')}/{_f(s['median_scratch_uploads'], '.0f')}",
            f"{_f(s['median_local_changed_tasks'], '.0f')}/{_f(s['median_scratch_changed_tasks'], '.0f')}",
            s["outside_uploads"], f"{s['widened']}/{s['widen_adopted']}"))
    return "\n".join(lines)


def run(args: argparse.Namespace) -> int:
    sizes = _sizes(args.sizes)
    policy(args)
    print(f"gcs bench repair: sizes {','.join(map(str, sizes))}, {args.seeds} seeds, repair/replan limit "
          f"{args.time_limit:g} s, first plan limit {args.plan_time_limit:g} s per region, {args.workers} workers"
          f"; widen {args.widen_levels} level(s) when worse than the plan by > {args.widen_if_worse:g}, adopt when "
          f"better by > {args.adopt_if_better:g}, {args.widen_time_limit:g} s each "
          "('!' no plan in time; level = repaired depth/deepest, ~ widened, + wider adopted; up = vehicles re-uploaded; "
          "chg = tasks changed; out = re-uploaded outside the repaired subtree)", flush=True)
    print(HEAD)
    rows = []
    for size in sizes:
        for seed in range(1, args.seeds + 1):
            r = run_case(size, seed, args)
            rows.append(r)
            print(_row(r) + (f"  ({r.message})" if r.message else ""), flush=True)
    summary = summarise(rows)
    print()
    print(_summary_table(summary))
    outside = sum(r.outside_uploads or 0 for r in rows)
    if outside:
        print(f"gcs bench repair: {outside} vehicle(s) outside the repaired subtree were re-uploaded", file=sys.stderr)
    if args.json:
        doc = {"benchmark": "repair", "argv": sys.argv[1:], "time_limit": args.time_limit,
               "plan_time_limit": args.plan_time_limit, "workers": args.workers,
               "machine": {"python": platform.python_version(), "cpus": _cpus()}, "summary": summary,
               "results": [{**asdict(r), "time_ratio": r.time_ratio, "objective_gap": r.objective_gap} for r in rows]}
        Path(args.json).write_text(json.dumps(doc, indent=2) + "\n", encoding="utf-8")
        print(f"\nfigures written to {args.json}")
    return 1 if outside else 0


def _cpus() -> int | None:
    import os
    return os.cpu_count()
