"""Shared CLI plumbing for commands that load and solve a mission file."""

from __future__ import annotations

import argparse
import sys
import time

from missions.loader import load_mission
from missions.model import Mission
from missions.planner import PlannerConfig, plan
from missions.schedule import Schedule


def add_solver_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--time-limit", type=float, default=10.0, metavar="S", help="solver time limit in wall seconds (default 10)")
    p.add_argument("--workers", type=int, default=2, help="CP-SAT worker threads (default 2)")
    p.add_argument("--seed", type=int, default=0, help="solver random seed (default 0)")
    p.add_argument("--quiet", action="store_true", help="no solver progress on stderr")


def config_from(args: argparse.Namespace) -> PlannerConfig:
    """Planner settings from the CLI; improving solutions go to stderr once a solve takes a while."""
    started = time.perf_counter()
    quiet = getattr(args, "quiet", False)

    def progress(seconds: float, objective: float) -> None:
        if not quiet and time.perf_counter() - started > 1.0:
            print(f"  solving… {seconds:6.2f} s  objective {objective:g}", file=sys.stderr, flush=True)

    return PlannerConfig(time_limit=args.time_limit, workers=args.workers, seed=args.seed, on_solution=progress)


def solve_file(args: argparse.Namespace) -> tuple[Mission, Schedule]:
    """Load `args.file` and plan it; errors propagate as ElaiaError for cli.py to word."""
    mission = load_mission(args.file)
    return mission, plan(mission, config_from(args))
