"""Open the Textual operator console on a mission file and its fleet (`--offline`: plan views only)."""

from __future__ import annotations

import argparse
import sys

from gcs.arguments import add_link_argument, add_out_argument, add_signing_argument, add_solver_arguments, out_urls


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("file", help="mission.yaml")
    p.add_argument(
        "--plan",
        nargs="?",
        const=True,
        default=False,
        metavar="PLAN.json",
        help="plan as soon as the console opens; with PLAN.json (gcs plan FILE --out PLAN.json): show "
        "that saved plan instead of solving, and upload it (refused if it no longer fits FILE)",
    )
    p.add_argument("--offline", action="store_true", help="open no link: plan, replan and look only")
    p.add_argument(
        "--time-scale",
        type=float,
        default=1.0,
        metavar="K",
        help="mission seconds per wall second, for accelerated stub fleets (default 1): it scales the "
        "plan's times, windows and latencies, not the link's time-outs (wall seconds)",
    )
    p.add_argument("--auto-repair", action="store_true", help="adopt repairs at once instead of asking")
    add_signing_argument(p)
    add_out_argument(p)
    add_link_argument(p)
    add_solver_arguments(p)


def run(args: argparse.Namespace) -> int:
    from gcs.planning import config_from, load_file, plan_for
    from gcs.signing import signing_key_from

    mission = load_file(args)  # a bad file (or plan) is reported before the screen is taken over
    outs = out_urls(args)
    signing_key = None if args.offline else signing_key_from(args)  # and so is an unreadable key
    saved = plan_for(mission, args.plan) if isinstance(args.plan, str) else None
    if not (sys.stdin.isatty() and sys.stdout.isatty()):  # Textual would wait for a terminal that never comes
        print("gcs console: needs a terminal (stdin and stdout); for no terminal use gcs run", file=sys.stderr)
        return 2
    # Textual is imported here, not at module level: `gcs plan` and friends must start fast
    from gcs.console.app import ConsoleApp
    from gcs.console.live import LiveBackend
    from gcs.console.plan_only import PlanOnlyBackend

    backend: PlanOnlyBackend | LiveBackend
    if args.offline:
        backend = PlanOnlyBackend(mission, config_from(args))
    else:
        backend = LiveBackend(
            args.file,
            mission,
            time_scale=args.time_scale,
            planner_config=config_from(args),
            auto_repair=args.auto_repair,
            signing_key=signing_key,
            outs=outs,
        )
    if saved is not None:
        backend.use_plan(saved, args.plan)
    app = ConsoleApp(backend, plan_on_start=bool(args.plan))
    app.run()
    return app.return_code or 0
