"""Open the Textual operator console on a mission file (plan views; fleet actions come with a live link)."""

from __future__ import annotations

import argparse

from gcs.planning import add_solver_arguments, config_from
from missions.loader import load_mission


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("file", help="mission.yaml")
    p.add_argument("--plan", action="store_true", help="plan as soon as the console opens")
    add_solver_arguments(p)


def run(args: argparse.Namespace) -> int:
    mission = load_mission(args.file)  # a bad file is reported before the screen is taken over
    # Textual is imported here, not at module level: `gcs plan` and friends must start fast
    from gcs.console.app import ConsoleApp
    from gcs.console.plan_only import PlanOnlyBackend

    app = ConsoleApp(PlanOnlyBackend(mission, config_from(args)), plan_on_start=args.plan)
    app.run()
    return app.return_code or 0
