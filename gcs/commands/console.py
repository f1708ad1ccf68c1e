"""Open the Textual operator console on a mission file and its fleet (`--offline`: plan views only)."""

from __future__ import annotations

import argparse

from gcs.planning import add_solver_arguments, config_from
from missions.loader import load_mission


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("file", help="mission.yaml")
    p.add_argument("--plan", action="store_true", help="plan as soon as the console opens")
    p.add_argument("--offline", action="store_true", help="open no link: plan, replan and look only")
    p.add_argument("--time-scale", type=float, default=1.0, metavar="K",
                   help="mission seconds per wall second, for accelerated stub fleets (default 1)")
    p.add_argument("--auto-repair", action="store_true", help="adopt repairs at once instead of asking")
    add_solver_arguments(p)


def run(args: argparse.Namespace) -> int:
    mission = load_mission(args.file)  # a bad file is reported before the screen is taken over
    # Textual is imported here, not at module level: `gcs plan` and friends must start fast
    from gcs.console.app import ConsoleApp

    if args.offline:
        from gcs.console.plan_only import PlanOnlyBackend

        backend = PlanOnlyBackend(mission, config_from(args))
    else:
        from gcs.console.live import LiveBackend

        backend = LiveBackend(args.file, mission, time_scale=args.time_scale, planner_config=config_from(args),
                              auto_repair=args.auto_repair)
    app = ConsoleApp(backend, plan_on_start=args.plan)
    app.run()
    return app.return_code or 0
