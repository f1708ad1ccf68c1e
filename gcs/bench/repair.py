"""Repair benchmark: local repair against a warm-started whole-team replan and from scratch, one failure each.

Per mission (missions.benchmarks.repair_cases: regional subteams, a witness plan by construction):
a first plan (each region solved by the planner on its own, warm-started from the witness, then
put together), its team plan, then one failure of each kind at a seeded time (a vehicle lost, a
service lost, a vehicle late for its next task). On the same situation, at the same time limit:

- `local`: local repair (`missions.repair.repair`), the default policy (widening a poor repair);
- `paper`: local repair, the paper's policy (climb only on failure); both minimise the same
  distance to the current plan as `warm` inside their scope (`--no-stable`: not);
- `warm`: the whole team re-solves every unfinished task, warm-started from the current plan with
  a minimal-perturbation objective (`missions.repair.replan_warm`);
- `scratch`: the same without the plan: the planner's own greedy start (`replan_from_scratch`).

Per rival: time to the first and to the final plan, objective (the mission's, perturbation terms
aside), stability against the plan before the failure (tasks whose vehicles changed, Σ |start
shift| of the tasks both plans hold, vehicles re-uploaded and mission items rewritten, counted on
the wire, seq-0 home aside), and the level repaired.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import random
import sys
import time
from dataclasses import asdict, replace
from pathlib import Path

from gcs.bench.repair_report import Case, Run, row_text, stability, summarise, summary_table
from gcs.fleetplan import prepare
from missions.benchmarks.repair_cases import first_plan, generate
from missions.errors import ElaiaError, PlanningError
from missions.model import Mission
from missions.net.build import build_net
from missions.net.hierarchy import team_plan
from missions.net.shape import plan_shape
from missions.planner import Perturbation, PlannerConfig
from missions.repair import (
    PAPER,
    ExecutionState,
    Failure,
    RepairPolicy,
    RepairResult,
    repair,
    replan_from_scratch,
    replan_warm,
    state_at,
)
from missions.repair.subproblem import locate
from missions.schedule import Schedule

RIVALS = ("local", "paper", "warm", "scratch")
FAILURES = ("vehicle_lost", "service_lost", "late")


def add_arguments(p: argparse.ArgumentParser) -> None:
    """The options of `gcs bench repair`, in the three groups its help shows."""
    _case_arguments(p.add_argument_group("cases"))
    _solver_arguments(p.add_argument_group("solver and rivals"))
    _policy_arguments(p.add_argument_group("local repair policy (gcs run's defaults)"))


def _case_arguments(p) -> None:
    p.add_argument("--sizes", default="20,50,100,200", help="task counts, comma-separated (default 20,50,100,200)")
    p.add_argument("--seeds", type=int, default=5, metavar="N", help="missions per size (default 5)")
    p.add_argument(
        "--failures",
        default=",".join(FAILURES),
        help=f"failure kinds, one case each per mission (default {','.join(FAILURES)})",
    )


def _solver_arguments(p) -> None:
    p.add_argument("--rivals", default=",".join(RIVALS), help=f"which to run (default {','.join(RIVALS)})")
    p.add_argument(
        "--time-limit",
        type=float,
        default=10.0,
        metavar="S",
        help="solver limit of every rival: per repair attempt and for each replan (default 10)",
    )
    p.add_argument(
        "--plan-time-limit",
        type=float,
        default=5.0,
        metavar="S",
        help="solver limit per region for the first plan, warm-started from the witness (default 5)",
    )
    p.add_argument("--workers", type=int, default=2, help="CP-SAT worker threads, seed 0 (default 2)")
    p.add_argument(
        "--per-change",
        type=float,
        default=1.0,
        metavar="W",
        help="minimal perturbation: penalty per (task, vehicle) pair changed, objective units (default 1)",
    )
    p.add_argument(
        "--per-second",
        type=float,
        default=0.01,
        metavar="W",
        help="minimal perturbation: penalty per second of start shift, objective units (default 0.01)",
    )
    p.add_argument(
        "--no-stable",
        dest="stable",
        action="store_false",
        help="local repair without the minimal-perturbation terms (the warm replan keeps them)",
    )


# RepairPolicy's fields as options: (field, type, metavar, what it does); the default is the policy's own
_POLICY_OPTIONS = (
    ("widen_levels", int, "N", "levels a poor local repair may widen"),
    ("widen_if_worse", float, "F", "widen when worse than the plan before the failure by more than F"),
    ("adopt_if_better", float, "F", "adopt the wider plan when better by more than F"),
    ("widen_time_limit", float, "S", "solver limit per wider scope"),
    ("widen_max_share", float, "F", "never widen into a scope of more than F of the fleet"),
    ("borrow", int, "N", "then borrow up to N vehicles of other subteams for a still poor repair"),
)


def _policy_arguments(p) -> None:
    d = RepairPolicy()
    for name, kind, metavar, what in _POLICY_OPTIONS:
        default = getattr(d, name)
        p.add_argument(
            "--" + name.replace("_", "-"),
            type=kind,
            default=default,
            metavar=metavar,
            help=f"{what} (default {default:g})",
        )
    whole = d.whole_team_if_worse
    p.add_argument(
        "--whole-team-if-worse",
        type=float,
        default=-1.0 if whole is None else whole,
        metavar="F",
        help="last, the whole team in the time left for a repair still worse than the plan before by more than F "
        f"(default {'never' if whole is None else f'{whole:g}'}; a negative F: never)",
    )
    p.add_argument("--json", metavar="FILE", help="also write every figure as JSON to FILE")


def _sizes(text: str) -> list[int]:
    try:
        sizes = [int(x) for x in text.split(",") if x.strip()]
    except ValueError:
        raise ElaiaError(f"--sizes: expected task counts like 20,50,100, got {text!r}") from None
    if not sizes or any(n < 4 for n in sizes):
        raise ElaiaError("--sizes: every size must be at least 4 tasks")
    return sizes


def _names(text: str, known: tuple[str, ...], flag: str) -> list[str]:
    names = [x.strip() for x in text.split(",") if x.strip()]
    bad = [n for n in names if n not in known]
    if not names or bad:
        raise ElaiaError(f"{flag}: expected some of {','.join(known)}, got {text!r}")
    return names


def inject(mission: Mission, schedule: Schedule, rng: random.Random, kind: str) -> tuple[Failure, ExecutionState]:
    """One failure of `kind` at a random time between 15 % and 60 % of the plan: a vehicle lost, a service lost,
    or a vehicle late (it is where the plan had it 30-120 s earlier) for its next task."""
    now = round(rng.uniform(0.15, 0.6) * schedule.makespan, 1)
    ahead = [t for t in schedule.tasks if t.end > now]
    if kind == "vehicle_lost":
        v = rng.choice(sorted({a for t in ahead for a in t.agents}))
        return Failure(kind="vehicle_lost", vehicle=v), state_at(schedule, now)
    if kind == "service_lost":
        used = sorted(
            {
                (a, s)
                for t in ahead
                for a, u in t.agents.items()
                for s in u
                if sum(1 for w in mission.vehicles.values() if w.services.get(s)) > 1
            }
        )
        v, s = rng.choice(used)
        return Failure(kind="service_lost", vehicle=v, service=s), state_at(schedule, now)
    upcoming = sorted((t for t in schedule.tasks if t.start > now and t.at), key=lambda t: t.start)
    task = upcoming[0] if upcoming else max(schedule.tasks, key=lambda t: t.start)
    v = rng.choice(sorted(task.agents))
    when = task.start + 1.0
    earlier = max(0.0, when - rng.uniform(30.0, 120.0))
    where = locate(mission, schedule, v, earlier, at_point={}, positions={})
    xy = where.xy if where.point is None else mission.map.points[where.point]
    assert xy is not None  # locate gives a point or a position
    base = state_at(schedule, when)
    state = ExecutionState(now=when, done=base.done, running=base.running - {task.task}, positions={v: xy})
    return Failure(kind="late", vehicle=v, task=task.task), state


def _policy(args: argparse.Namespace) -> RepairPolicy:
    if args.widen_levels < 0 or args.borrow < 0 or args.widen_time_limit <= 0 or not 0 < args.widen_max_share <= 1:
        raise ElaiaError(
            "--widen-levels and --borrow must be 0 or more, --widen-time-limit more than 0 and --widen-max-share "
            "in (0, 1]"
        )
    return RepairPolicy(
        widen_levels=args.widen_levels,
        widen_if_worse=args.widen_if_worse,
        adopt_if_better=args.adopt_if_better,
        widen_time_limit=args.widen_time_limit,
        widen_max_share=args.widen_max_share,
        borrow=args.borrow,
        whole_team_if_worse=None if args.whole_team_if_worse < 0 else args.whole_team_if_worse,
    )


def _one(
    rival: str,
    args: argparse.Namespace,
    mission: Mission,
    first: Schedule,
    team,
    failure: Failure,
    state: ExecutionState,
    config: PlannerConfig,
) -> RepairResult:
    if rival in ("local", "paper"):
        near = (
            replace(
                config,
                perturbation=Perturbation(reference=first, per_change=args.per_change, per_second=args.per_second),
            )
            if args.stable
            else config
        )
        return repair(mission, first, team, failure, state, near, _policy(args) if rival == "local" else PAPER)
    if rival == "warm":
        return replan_warm(
            mission, first, failure, state, config, per_change=args.per_change, per_second=args.per_second
        )
    return replan_from_scratch(mission, first, failure, state, config)


def run_cases(size: int, seed: int, args: argparse.Namespace) -> list[Case]:
    """The first plan of one mission, then one case per failure kind, every rival on each."""
    case = generate(size, seed)
    mission = case.mission
    config = PlannerConfig(time_limit=args.time_limit, workers=args.workers, seed=0, explain=False)
    first = first_plan(
        case, PlannerConfig(time_limit=args.plan_time_limit, workers=args.workers, seed=0, explain=False)
    )
    team = team_plan(build_net(first, mission))
    shape = plan_shape(team)
    before = prepare(mission, first).items
    out = []
    for kind in _names(args.failures, FAILURES, "--failures"):
        rng = random.Random(f"inject:{seed}:{size}:{kind}")
        failure, state = inject(mission, first, rng, kind)
        words = " ".join(x for x in (failure.kind, failure.vehicle, failure.service, failure.task) if x)
        lost = failure.vehicle if failure.kind == "vehicle_lost" else None
        runs = {}
        for rival in _names(args.rivals, RIVALS, "--rivals"):
            started = time.perf_counter()
            try:
                r = _one(rival, args, mission, first, team, failure, state, config)
            except PlanningError as e:
                runs[rival] = Run(
                    status=e.status, final_s=round(time.perf_counter() - started, 3), message=str(e).splitlines()[0]
                )
                continue
            runs[rival] = Run(
                status=r.schedule.status,
                first_s=None if r.first_seconds is None else round(r.first_seconds, 3),
                final_s=round(r.seconds, 3),
                objective=round(r.schedule.objective, 3),
                level=r.level,
                scope_tasks=len(r.scope_tasks),
                scope_vehicles=len(r.scope_vehicles),
                widened=len(r.widened),
                widen_adopted=any(w[4] for w in r.widened),
                **stability(first, before, r, lost, frozenset(state.done)),
            )
        out.append(
            Case(
                size=size,
                seed=seed,
                vehicles=len(mission.vehicles),
                failure=words,
                at=state.now,
                depth=shape.depth,
                largest=shape.largest_children,
                small_share=round(shape.small_share, 3),
                runs=runs,
            )
        )
    return out


def run(args: argparse.Namespace) -> int:
    sizes = _sizes(args.sizes)
    rivals = _names(args.rivals, RIVALS, "--rivals")
    _names(args.failures, FAILURES, "--failures")
    _policy(args)
    started = time.perf_counter()
    print(
        f"gcs bench repair: sizes {','.join(map(str, sizes))}, {args.seeds} seeds, failures {args.failures}; "
        f"every rival at {args.time_limit:g} s, {args.workers} workers, seed 0; first plan {args.plan_time_limit:g} s "
        f"per region; minimal-perturbation penalties ({'warm and local' if args.stable else 'warm only'}) "
        f"{args.per_change:g} per (task, vehicle) changed, {args.per_second:g} per second of start shift",
        flush=True,
    )
    print(
        "per rival: [level] first/final s, objective, gap to the best, mv tasks whose vehicles changed, "
        "sh Σ|start shift| s, up vehicles re-uploaded, it items rewritten"
    )
    print(f"tasks sd {'failure':<26} {'at s':>6} depth | " + " | ".join(rivals))
    cases = []
    for size in sizes:
        for seed in range(1, args.seeds + 1):
            for c in run_cases(size, seed, args):
                cases.append(c)
                print(row_text(c, rivals), flush=True)
    summary = summarise(cases, rivals)
    wall = time.perf_counter() - started
    print()
    print(summary_table(summary))
    print(f"\nwall time {wall:.0f} s for {len(cases)} cases")
    if args.json:
        doc = {
            "benchmark": "repair",
            "argv": sys.argv[1:],
            "time_limit": args.time_limit,
            "plan_time_limit": args.plan_time_limit,
            "workers": args.workers,
            "per_change": args.per_change,
            "per_second": args.per_second,
            "stable_local": args.stable,
            "wall_s": round(wall, 1),
            "machine": {"python": platform.python_version(), "cpus": os.cpu_count(), "load": os.getloadavg()},
            "summary": summary,
            "cases": [{**asdict(c), "best": c.best(), "gaps": {n: c.gap(n) for n in c.runs}} for c in cases],
        }
        Path(args.json).write_text(json.dumps(doc, indent=2) + "\n", encoding="utf-8")
        print(f"figures written to {args.json}")
    return 0
