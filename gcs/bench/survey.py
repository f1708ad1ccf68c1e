"""Survey benchmark: seeded concave areas with holes shared by 2–8 copters of unequal speed and footprint.

Per case (missions.benchmarks.survey_cases): the plan (one CP-SAT solve over the survey's pieces) against
two rivals, QGroundControl's one vehicle per area and Mission Planner's pattern cut into equal waypoint
counts; covered share of the area less holes (the union of the photos' footprints), makespan over the
lower bound (planned, and as flown: each vehicle straight from its start through its runs without
waiting), and the time to plan (layout, pieces and solve).
"""

from __future__ import annotations

import argparse
import json
import statistics
import time
from pathlib import Path

from missions.benchmarks.survey_cases import equal_waypoints, flown, generate, layout, lower_bound, one_vehicle
from missions.errors import PlanningError
from missions.planner import PlannerConfig, plan

ROW = "{:>4} {:>3} {:>6} {:>9} {:>8} {:>8} {:>8} {:>8} {:>8} {:>8} {:>7}"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--cases", type=int, default=50, help="generated areas, seeds 0..N-1 (default 50)")
    p.add_argument("--time-limit", type=float, default=2.0, metavar="S", help="solver limit per case (default 2)")
    p.add_argument("--workers", type=int, default=2, help="CP-SAT worker threads (default 2)")
    p.add_argument("--seed", type=int, default=0, help="solver seed (default 0)")
    p.add_argument("--json", metavar="FILE", help="also write every figure as JSON to FILE")


def case_figures(seed: int, config: PlannerConfig) -> dict:
    """One case: our plan and the two rivals, each as covered share and makespan ÷ lower bound."""
    started = time.perf_counter()
    case = generate(seed)  # its layout and pieces are worked out here: part of the planning time
    lay = layout(case)
    try:
        s = plan(case.mission, config)
    except PlanningError as e:
        return {"seed": seed, "vehicles": len(case.mission.vehicles), "status": e.status}
    seconds = time.perf_counter() - started
    lb = lower_bound(case.mission, lay)
    qgc, mp = one_vehicle(case.mission, lay), equal_waypoints(case.mission, lay)
    return {
        "seed": seed,
        "vehicles": len(case.mission.vehicles),
        "pieces": len(lay.pieces),
        "status": s.status,
        "plan_seconds": round(seconds, 3),
        "lower_bound": round(lb, 1),
        "covered": s.surveys[0].covered,
        "planned": s.makespan / lb,
        "flown": flown(case.mission, s) / lb,
        "qgc": qgc[0] / lb,
        "qgc_covered": qgc[1],
        "mp": mp[0] / lb,
        "mp_covered": mp[1],
    }


def _row(r: dict) -> str:
    if "covered" not in r:
        return f"{r['seed']:>4} {r['vehicles']:>3}  {r['status']}"
    return ROW.format(
        r["seed"],
        r["vehicles"],
        r["pieces"],
        r["status"],
        f"{100 * r['covered']:.2f}",
        f"{r['planned']:.3f}",
        f"{r['flown']:.3f}",
        f"{r['qgc']:.3f}",
        f"{r['mp']:.3f}",
        f"{100 * min(r['qgc_covered'], r['mp_covered']):.2f}",
        f"{r['plan_seconds']:.2f}",
    )


def summarise(rows: list[dict]) -> dict:
    """Medians and extremes over the cases that planned."""
    ok = [r for r in rows if "covered" in r]
    med = lambda k: statistics.median(r[k] for r in ok) if ok else None  # noqa: E731
    eight = [r["plan_seconds"] for r in ok if r["vehicles"] == 8]
    return {
        "cases": len(rows),
        "planned": len(ok),
        "covered_min": min((r["covered"] for r in ok), default=None),
        "covered_median": med("covered"),
        "planned_over_bound_median": med("planned"),
        "flown_over_bound_median": med("flown"),
        "qgc_over_bound_median": med("qgc"),
        "mp_over_bound_median": med("mp"),
        "qgc_covered_min": min((r["qgc_covered"] for r in ok), default=None),
        "mp_covered_min": min((r["mp_covered"] for r in ok), default=None),
        "plan_seconds_median": med("plan_seconds"),
        "plan_seconds_max_8_vehicles": max(eight, default=None),
    }


def run(args: argparse.Namespace) -> int:
    config = PlannerConfig(time_limit=args.time_limit, workers=args.workers, seed=args.seed, explain=False)
    print(
        f"gcs bench survey: {args.cases} areas, time limit {args.time_limit:g} s, {args.workers} workers, "
        f"seed {args.seed}  (makespans ÷ lower bound; covered % of the area less holes)",
        flush=True,
    )
    print(
        ROW.format("case", "veh", "pieces", "status", "covered", "planned", "flown", "qgc", "mp", "riv cov", "plan s")
    )
    rows = []
    for seed in range(args.cases):
        r = case_figures(seed, config)
        rows.append(r)
        print(_row(r), flush=True)
    summary = summarise(rows)
    print()
    for k, v in summary.items():
        print(f"{k:<30} {v if not isinstance(v, float) else round(v, 4)}")
    if args.json:
        doc = {"config": vars(args) | {"_bench": None}, "cases": rows, "summary": summary}
        Path(args.json).write_text(json.dumps(doc, indent=2, default=str) + "\n", encoding="utf-8")
        print(f"\nfigures written to {args.json}")
    return 0
