"""Planner benchmarks: PSPLIB multi-mode, MSPSP and generated missions, solved by the operator's `plan()`.

Each instance is converted into a Mission (missions.benchmarks) and solved by the same planner
`gcs plan` uses. Per instance: objective vs the published optimum, time to first solution and to
proof; per set: how many reach the reference, how many are proven, median times.
"""

from __future__ import annotations

import argparse
import csv
import json
import platform
import statistics
import sys
import time
from collections.abc import Callable, Collection, Iterable, Iterator
from dataclasses import asdict, dataclass
from functools import partial
from pathlib import Path
from typing import Any

from gcs.bench import data_dir
from missions.benchmarks import BenchmarkDataError, generated, mspsp, psplib
from missions.errors import PlanningError
from missions.model import Mission
from missions.planner import PlannerConfig, plan

SUITES = ("psplib", "mspsp", "generated")
PSPLIB_SETS = ("j10", "j20", "j30")
QUICK_COUNT = {"j10": 5, "j20": 3, "j30": 3, "set-2c": 4, "set-1a": 2}


@dataclass(frozen=True, kw_only=True)
class Case:
    """One instance to solve: where it comes from, how to build it, and the reference value."""

    suite: str
    set: str
    name: str
    build: Callable[[], Mission]
    reference: float | None = None
    reference_proven: bool = False


@dataclass(frozen=True, kw_only=True)
class Result:
    suite: str
    set: str
    instance: str
    tasks: int
    vehicles: int
    status: str  # optimal / feasible / infeasible / unknown / error
    objective: float | None
    bound: float | None
    reference: float | None
    first_solution_s: float | None
    seconds: float
    proven_s: float | None  # time to the proven optimum, when proven
    at_reference: bool | None
    message: str | None = None


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--suite", choices=(*SUITES, "all"), default="all", help="which instances (default all)")
    p.add_argument(
        "--time-limit",
        type=float,
        default=None,
        metavar="S",
        help="per-instance solver limit in seconds (default 60, or 10 with --quick)",
    )
    p.add_argument("--workers", type=int, default=2, help="CP-SAT worker threads (default 2)")
    p.add_argument("--seed", type=int, default=0, help="solver random seed (default 0)")
    p.add_argument("--json", metavar="FILE", help="also write every figure as JSON to FILE")
    p.add_argument("--quick", action="store_true", help="a few instances of each set (a smoke run)")
    p.add_argument(
        "--implied",
        action="store_true",
        help="add the planner's opt-in service-pair cumulatives and energetic bounds (PlannerConfig.implied)",
    )
    p.add_argument(
        "--symmetry",
        action="store_true",
        help="with --implied: also break symmetries among interchangeable vehicles (PlannerConfig.symmetry)",
    )
    p.add_argument(
        "--data",
        metavar="DIR",
        help="benchmark data folder (default ../shared/bench beside the repo, or $ELAIA_BENCH_DATA)",
    )


def _rows(path: Path) -> list[dict[str, str]]:
    try:
        with path.open(newline="") as f:
            return list(csv.DictReader(f))
    except OSError as e:
        raise BenchmarkDataError(f"{path}: {e.strerror}") from None


def _number(text: str) -> float | None:
    try:
        return float(text)
    except ValueError:
        return None


def _sample(rows: Iterable[dict[str, str]], key: str, quick: bool) -> Iterator[dict[str, str]]:
    """The rows, or when quick the first QUICK_COUNT of each set (named in column `key`; 2 if not listed)."""
    taken: dict[str, int] = {}
    for row in rows:
        if quick and taken.get(row[key], 0) >= QUICK_COUNT.get(row[key], 2):
            continue
        taken[row[key]] = taken.get(row[key], 0) + 1
        yield row


def psplib_cases(root: Path, quick: bool) -> Iterator[Case]:
    """The MRCPSP sample (j10, j20, j30) with optima.csv's reference makespans."""
    return _published(root, "psplib", "optima.csv", "set", psplib.load, ("status", "optimal"), PSPLIB_SETS, quick=quick)


def mspsp_cases(root: Path, quick: bool) -> Iterator[Case]:
    """The MSPSP sample with the published optima of results_index.csv."""
    return _published(root, "mspsp", "results_index.csv", "subset", mspsp.load, ("optimal", "1"), quick=quick)


def _published(
    root: Path,
    suite: str,
    index: str,
    set_key: str,
    load: Callable[[Path], Mission],
    proven: tuple[str, str],
    sets: Collection[str] | None = None,
    *,
    quick: bool,
) -> Iterator[Case]:
    """The instances a suite's `index` CSV lists (of `sets` only, when given), with its reference makespans;
    proven optimal where column `proven[0]` reads `proven[1]`."""
    base = root / suite
    rows = (row for row in _rows(base / index) if sets is None or row[set_key] in sets)
    for row in _sample(rows, set_key, quick):
        path = base / row["file"]
        yield Case(
            suite=suite,
            set=row[set_key],
            name=path.stem,
            build=partial(load, path),
            reference=_number(row["makespan"]),
            reference_proven=row[proven[0]] == proven[1],
        )


def generated_cases(quick: bool) -> Iterator[Case]:
    for spec in generated.suite(seed=1, quick=quick):
        yield Case(suite="generated", set="generated", name=spec.name, build=partial(generated.generate, spec))


def solve(case: Case, config: PlannerConfig) -> Result:
    """Convert and plan one instance; a solver that finds nothing in time is a result, not an error."""
    mission = case.build()
    started = time.perf_counter()
    result = partial(
        Result,
        suite=case.suite,
        set=case.set,
        instance=case.name,
        tasks=len(mission.tasks),
        vehicles=len(mission.vehicles),
        reference=case.reference,
    )
    try:
        s = plan(mission, config)
    except PlanningError as e:
        return result(
            status=e.status,
            objective=None,
            bound=None,
            first_solution_s=None,
            seconds=time.perf_counter() - started,
            proven_s=None,
            at_reference=None if case.reference is None else False,
            message=str(e).splitlines()[0],
        )
    objective = round(s.objective, 6)
    at_ref = None if case.reference is None else abs(objective - case.reference) < 1e-6
    return result(
        status=s.status,
        objective=objective,
        bound=round(s.stats["best_bound"], 6),
        first_solution_s=s.stats.get("first_solution_seconds"),
        seconds=s.solve_seconds,
        proven_s=s.solve_seconds if s.status == "optimal" else None,
        at_reference=at_ref,
    )


def _fmt(x: float | None, digits: int = 2) -> str:
    return "-" if x is None else f"{x:.{digits}f}"


def _value(x: float | None) -> str:
    return "-" if x is None else f"{x:g}"


ROW = "{:<10} {:<36} {:>9} {:<9} {:>10} {:>9} {:>9} {:>8} {:>8}"


def _row(r: Result) -> str:
    flag = "" if r.at_reference is None else ("=" if r.at_reference else "≠")
    return ROW.format(
        r.set,
        r.instance[:36],
        f"{r.tasks}×{r.vehicles}",
        r.status,
        _value(r.objective) + flag,
        _value(r.reference),
        _value(r.bound),
        _fmt(r.first_solution_s),
        _fmt(r.seconds),
    )


def summarise(results: list[Result]) -> list[dict[str, Any]]:
    """Per set: count, at reference, proven, median/max time, median first-solution time."""
    out = []
    for key in dict.fromkeys((r.suite, r.set) for r in results):
        rs = [r for r in results if (r.suite, r.set) == key]
        times = [r.seconds for r in rs]
        firsts = [r.first_solution_s for r in rs if r.first_solution_s is not None]
        out.append(
            {
                "suite": key[0],
                "set": key[1],
                "n": len(rs),
                "solved": sum(r.objective is not None for r in rs),
                "at_reference": sum(bool(r.at_reference) for r in rs) if rs[0].reference is not None else None,
                "proven": sum(r.status == "optimal" for r in rs),
                "median_s": statistics.median(times),
                "max_s": max(times),
                "median_first_s": statistics.median(firsts) if firsts else None,
                "max_tasks": max(r.tasks for r in rs),
            }
        )
    return out


def _summary_table(summary: list[dict[str, Any]]) -> str:
    fmt = "{:<10} {:<8} {:>4} {:>7} {:>12} {:>7} {:>9} {:>9} {:>11}"
    lines = [fmt.format("suite", "set", "n", "solved", "at reference", "proven", "median s", "max s", "median 1st s")]
    for s in summary:
        ref = "-" if s["at_reference"] is None else f"{s['at_reference']}/{s['n']}"
        lines.append(
            fmt.format(
                s["suite"],
                s["set"],
                s["n"],
                s["solved"],
                ref,
                f"{s['proven']}/{s['n']}",
                _fmt(s["median_s"]),
                _fmt(s["max_s"]),
                _fmt(s["median_first_s"]),
            )
        )
    return "\n".join(lines)


def run(args: argparse.Namespace) -> int:
    suites = SUITES if args.suite == "all" else (args.suite,)
    limit = args.time_limit if args.time_limit is not None else (10.0 if args.quick else 60.0)
    config = PlannerConfig(
        time_limit=limit,
        workers=args.workers,
        seed=args.seed,
        explain=False,
        implied=args.implied,
        symmetry=args.symmetry,
    )
    root = data_dir(args.data) if {"psplib", "mspsp"} & set(suites) else None
    cases: list[Case] = []
    for suite in suites:
        if suite == "psplib":
            assert root is not None  # data_dir was found above for this suite
            cases += psplib_cases(root, args.quick)
        elif suite == "mspsp":
            assert root is not None  # data_dir was found above for this suite
            cases += mspsp_cases(root, args.quick)
        else:
            cases += generated_cases(args.quick)
    print(
        f"gcs bench planner: {len(cases)} instances, time limit {limit:g} s, {args.workers} workers, "
        f"seed {args.seed}  ('=' objective equals the reference, '≠' it does not)",
        flush=True,
    )
    print(ROW.format("set", "instance", "size", "status", "objective", "reference", "bound", "first s", "time s"))
    results = []
    for case in cases:
        r = solve(case, config)
        results.append(r)
        print(_row(r), flush=True)  # one line per instance as it goes: long runs are not silent
    summary = summarise(results)
    print()
    print(_summary_table(summary))
    wrong = [
        r
        for r in results
        if r.status == "optimal"
        and r.reference is not None
        and r.objective is not None
        and r.objective < r.reference - 1e-6
        and _proven_reference(cases, r)
    ]
    for r in wrong:
        print(
            f"gcs bench planner: {r.instance}: 'optimal' {r.objective:g} is below the proven optimum "
            f"{r.reference:g}: the conversion or the planner is wrong",
            file=sys.stderr,
        )
    if args.json:
        doc = {
            "benchmark": "planner",
            "argv": sys.argv[1:],
            "time_limit": limit,
            "workers": args.workers,
            "seed": args.seed,
            "machine": {"python": platform.python_version(), "cpus": _cpus()},
            "summary": summary,
            "results": [asdict(r) for r in results],
        }
        Path(args.json).write_text(json.dumps(doc, indent=2) + "\n", encoding="utf-8")
        print(f"\nfigures written to {args.json}")
    return 1 if wrong else 0


def _proven_reference(cases: list[Case], r: Result) -> bool:
    return any(c.reference_proven for c in cases if c.suite == r.suite and c.name == r.instance)


def _cpus() -> int | None:
    import os

    return os.cpu_count()
