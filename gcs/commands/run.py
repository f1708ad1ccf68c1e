"""Headless execution: plan (or fly the saved plan of --plan), upload, start, monitor, diagnose and repair until
the mission ends; events as JSON lines."""

from __future__ import annotations

import argparse
import asyncio
import json
import sys
from pathlib import Path

from gcs.execution.controller import ControlConfig
from gcs.execution.journal import Binding, Journal, JournalRefused, ResumePoint
from gcs.execution.monitor import MonitorConfig
from gcs.execution.repairing import Failure, apply_failure
from gcs.execution.runner import RunConfig, Runner
from gcs.fleetplan import FleetPlan, prepare
from gcs.planning import (
    add_plan_argument,
    add_solver_arguments,
    config_from,
    load_file,
    plan_or_solve,
)
from gcs.signing import add_signing_argument, signing_key_from
from missions.errors import ElaiaError
from missions.model import Mission
from missions.repair import PAPER, RepairPolicy
from vehicles.link import ProtocolTimeouts


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("file", help="mission.yaml")
    add_plan_argument(p)
    p.add_argument("--events", metavar="FILE", help="also write the JSON lines to FILE")
    p.add_argument("--time-scale", type=float, default=1.0, metavar="K",
                   help="mission seconds per wall second (for a stub fleet run with --speedup K): it scales the "
                        "plan's times, windows and latencies, never the link's time-outs")
    mode = p.add_mutually_exclusive_group()
    mode.add_argument("--approve", action="store_true", help="ask on stdin before adopting each repair")
    mode.add_argument("--auto", action="store_true", help="adopt repairs at once (the default)")
    p.add_argument("--journal", metavar="PATH", help="SQLite journal (default: <mission>.journal.sqlite here)")
    p.add_argument("--resume", action="store_true", help="carry on from the journal after a GCS crash")
    p.add_argument("--heartbeat-timeout", type=float, default=5.0, metavar="S",
                   help="wall seconds without a heartbeat before a vehicle is lost (default 5; the link's clock, "
                        "not scaled by --time-scale: 100 mission seconds at 20x); a vehicle not heard for 2 wall "
                        "seconds (or S, if less) gets no transition fired until it is heard again or lost")
    p.add_argument("--grace", type=float, default=2.0, metavar="S",
                   help="mission seconds past a window before it counts as missed (default 2)")
    p.add_argument("--late-after", type=float, default=None, metavar="S",
                   help="a vehicle not at a task's start S mission seconds after the initial plan's time is late "
                        "(default, and after a repair: only the mission's windows and latencies)")
    p.add_argument("--wait", type=float, default=15.0, metavar="S",
                   help="wall seconds to wait for each vehicle's first heartbeat (default 15)")
    p.add_argument("--max-seconds", type=float, default=None, metavar="S",
                   help="wall seconds after which every vehicle is aborted")
    p.add_argument("--tlog", metavar="DIR", help="record a .tlog per link in DIR")
    add_signing_argument(p)
    p.add_argument("--no-verify", action="store_true", help="do not read uploads back")
    p.add_argument("--repair-policy", choices=("widen", "paper"), default="widen",
                   help="widen (default): a local repair much worse than the plan also tries up to two wider "
                        "scopes, adopted only if better; paper: climb the hierarchy only when a scope fails")
    add_solver_arguments(p)


def run(args: argparse.Namespace) -> int:
    if args.time_scale <= 0:
        print("gcs run: --time-scale must be > 0", file=sys.stderr)
        return 2
    if args.resume and args.plan:
        print("gcs run: --resume carries on with the plan in the journal (the one flown, repairs included); "
              "drop --plan", file=sys.stderr)
        return 2
    signing_key = signing_key_from(args)  # an unreadable key fails here, before anything is planned or sent
    journal_path = Path(args.journal or f"{Path(args.file).stem}.journal.sqlite")
    if args.resume and not journal_path.exists():
        print(f"gcs run: no journal {journal_path} to resume", file=sys.stderr)
        return 2
    if args.resume:
        mission = load_file(args)
        fleet = None
    else:
        mission, schedule = plan_or_solve(args)
        fleet = prepare(mission, schedule)
    planner = config_from(args)
    config = RunConfig(
        time_scale=args.time_scale, planner=planner, wait=args.wait, tlog_dir=args.tlog,
        max_seconds=args.max_seconds, verify=not args.no_verify, timeouts=ProtocolTimeouts(),
        repair_policy=PAPER if args.repair_policy == "paper" else RepairPolicy(), signing_key=signing_key,
        control=ControlConfig(monitor=MonitorConfig(heartbeat_timeout=args.heartbeat_timeout, grace=args.grace,
                                                    late_after=args.late_after),
                              approve=args.approve))
    try:
        out = open(args.events, "a", encoding="utf-8") if args.events else None  # noqa: SIM115 (closed below)
    except OSError as e:
        print(f"gcs run: cannot write events to {args.events}: {e.strerror}", file=sys.stderr)
        return 2

    def emit(record: dict) -> None:
        line = json.dumps(record, separators=(",", ":"))
        print(line, flush=True)
        if out is not None:
            out.write(line + "\n")
            out.flush()

    # Every check of the journal comes before any link is opened: a refused journal sends nothing.
    try:
        binding = Binding.of(args.file, mission)
        if args.resume:
            journal, point = Journal.open_for_resume(journal_path, binding)
        else:
            journal, point = Journal(journal_path, binding=binding), None
    except JournalRefused as e:
        print(f"gcs run: {e}", file=sys.stderr)
        if out is not None:
            out.close()
        return 2
    except OSError as e:
        print(f"gcs run: cannot read {args.file}: {e.strerror}", file=sys.stderr)
        if out is not None:
            out.close()
        return 2
    if point is not None and point.info["status"] != "running":
        print(f"gcs run: the run in {journal_path} already ended ({point.info['status']}); "
              "nothing to resume", file=sys.stderr)
        journal.close()
        return 0
    try:
        if point is not None:
            try:
                fleet = resumable_fleet(mission, point)
            except JournalRefused as e:
                print(f"gcs run: {e}", file=sys.stderr)
                return 2
        runner = Runner(mission, fleet, config, emit=emit, journal=journal, mission_path=str(args.file))
        status = asyncio.run(runner.run(resume=args.resume))
    finally:
        journal.close()
        if out is not None:
            out.close()
    print(f"gcs run: mission {status}", file=sys.stderr)
    return 0 if status == "complete" else 1


def resumable_fleet(mission: Mission, point: ResumePoint) -> FleetPlan:
    """The journal's last plan made ready for the vehicles, as the runner's resume will make it (its
    failures applied to the mission first), or JournalRefused when it does not fit this mission."""
    version = point.plan.version
    try:
        m = mission
        for f in point.plan.failures:
            m = apply_failure(m, Failure(**{k: tuple(v) if k == "road" else v for k, v in f.items()}))
        return prepare(m, point.plan.schedule)
    except (KeyError, TypeError, ValueError, ElaiaError) as e:
        raise JournalRefused(f"plan version {version} of the journal does not fit {mission.source} "
                             f"({type(e).__name__}: {e}); nothing was sent") from None
