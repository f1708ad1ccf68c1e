"""Headless execution: plan (or fly the saved plan of --plan), upload, start, monitor, diagnose and repair until
the mission ends; events as JSON lines."""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import json
import os
import signal
import sys
from pathlib import Path
from typing import TYPE_CHECKING, Any

from gcs.arguments import (
    add_link_argument,
    add_out_argument,
    add_plan_argument,
    add_signing_argument,
    add_solver_arguments,
    out_urls,
)

# what a run needs is imported when it runs: `gcs run --help` and its argument errors load no solver or link
if TYPE_CHECKING:
    from gcs.execution.journal import ResumePoint
    from gcs.execution.runner import RunConfig, Runner
    from gcs.execution.signals import RunStatus
    from gcs.fleetplan import FleetPlan
    from gcs.stdin_operator import Operator
    from missions.model import Mission


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("file", help="mission.yaml")
    add_plan_argument(p)
    p.add_argument("--events", metavar="FILE", help="also write the JSON lines to FILE")
    p.add_argument(
        "--time-scale",
        type=float,
        default=1.0,
        metavar="K",
        help="mission seconds per wall second (for a stub fleet run with --speedup K): it scales the "
        "plan's times, windows, latencies and the heartbeat time-out",
    )
    mode = p.add_mutually_exclusive_group()
    mode.add_argument("--approve", action="store_true", help="ask on stdin before adopting each repair")
    mode.add_argument("--auto", action="store_true", help="adopt repairs at once (the default)")
    p.add_argument("--journal", metavar="PATH", help="SQLite journal (default: <mission>.journal.sqlite here)")
    p.add_argument("--resume", action="store_true", help="carry on from the journal after a GCS crash")
    p.add_argument(
        "--heartbeat-timeout",
        type=float,
        default=5.0,
        metavar="S",
        help="mission seconds without a heartbeat before a vehicle is lost (default 5), never fewer "
        "than 1 wall second (20 mission seconds at --time-scale 20); a vehicle not heard for 2 wall "
        "seconds (or the time-out, if less) gets no transition fired until it is heard again or lost",
    )
    p.add_argument(
        "--grace",
        type=float,
        default=2.0,
        metavar="S",
        help="mission seconds past a window before it counts as missed (default 2)",
    )
    p.add_argument(
        "--late-after",
        type=float,
        default=None,
        metavar="S",
        help="a vehicle not at a task's start S mission seconds after the initial plan's time is late "
        "(default, and after a repair: only the mission's windows and latencies)",
    )
    p.add_argument(
        "--wait",
        type=float,
        default=15.0,
        metavar="S",
        help="wall seconds to wait for each vehicle's first heartbeat (default 15)",
    )
    p.add_argument(
        "--max-seconds", type=float, default=None, metavar="S", help="wall seconds after which every vehicle is aborted"
    )
    p.add_argument(
        "--arm-timeout",
        type=float,
        default=60.0,
        metavar="S",
        help="wall seconds a vehicle's refusals to arm are retried at the start (default 60: ArduPilot "
        "refuses for tens of seconds after boot); then the start fails and the fleet is made safe",
    )
    p.add_argument("--tlog", metavar="DIR", help="record a .tlog per link in DIR (made if missing)")
    add_signing_argument(p)
    add_link_argument(p)
    add_out_argument(p)
    p.add_argument(
        "--reupload",
        action="store_true",
        help="--resume even though another GCS (through --out) changed a vehicle's mission: the resume reads "
        "it back and uploads the plan's mission again",
    )
    p.add_argument("--no-verify", action="store_true", help="do not read uploads back")
    p.add_argument(
        "--repair-policy",
        choices=("widen", "paper"),
        default="widen",
        help="widen (default): a local repair much worse than the plan also tries up to two wider "
        "scopes, adopted only if better; paper: climb the hierarchy only when a scope fails",
    )
    add_solver_arguments(p)


def _refused_options(args: argparse.Namespace) -> str | None:
    """Why the options cannot run together, or None."""
    if args.time_scale <= 0:
        return "--time-scale must be > 0"
    if args.resume and args.plan:
        return "--resume carries on with the plan in the journal (the one flown, repairs included); drop --plan"
    return None


def _refused_files(args: argparse.Namespace, journal_path: Path) -> str | None:
    """Why the run cannot start with these values and files (before anything is planned or sent), or None."""
    if args.arm_timeout <= 0:
        return "--arm-timeout must be > 0"
    if args.tlog:
        try:
            Path(args.tlog).mkdir(parents=True, exist_ok=True)
        except OSError as e:
            return f"cannot make --tlog {args.tlog}: {e.strerror}"
    if args.resume and not journal_path.exists():
        return f"no journal {journal_path} to resume"
    return None


def journal_of(args: argparse.Namespace) -> Path:
    """The run's journal: --journal, else <mission>.journal.sqlite here."""
    return Path(args.journal or f"{Path(args.file).stem}.journal.sqlite")


def signing_times_path(args: argparse.Namespace) -> str:
    """Where a signed run keeps its signing timestamps across restarts: beside its journal."""
    return f"{journal_of(args)}.signing.json"


def run_config(args: argparse.Namespace, signing_key) -> RunConfig:
    """The run's configuration from `gcs run`'s options."""
    from gcs.execution.controller import ControlConfig
    from gcs.execution.monitor import MonitorConfig
    from gcs.execution.runner import RunConfig
    from gcs.planning import config_from
    from missions.repair import PAPER, RepairPolicy
    from vehicles.link import ProtocolTimeouts

    return RunConfig(
        time_scale=args.time_scale,
        planner=config_from(args),
        wait=args.wait,
        tlog_dir=args.tlog,
        max_seconds=args.max_seconds,
        verify=not args.no_verify,
        timeouts=ProtocolTimeouts(arm_timeout=args.arm_timeout),
        repair_policy=PAPER if args.repair_policy == "paper" else RepairPolicy(),
        signing_key=signing_key,
        signing_times=signing_times_path(args) if signing_key is not None else None,
        outs=out_urls(args),
        control=ControlConfig(
            monitor=MonitorConfig(
                heartbeat_timeout=args.heartbeat_timeout, grace=args.grace, late_after=args.late_after
            ),
            approve=args.approve,
        ),
    )


def run(args: argparse.Namespace) -> int:
    from gcs.execution.journal import Binding, Journal, JournalRefused
    from gcs.execution.outs import changed_since_upload
    from gcs.execution.records import Record
    from gcs.execution.runner import Runner
    from gcs.execution.signals import RunStatus
    from gcs.fleetplan import prepare
    from gcs.links import telemetry_warnings
    from gcs.planning import load_file, plan_or_solve
    from gcs.signing import signing_key_from
    from gcs.stdin_operator import Operator, reads_stdin, safety_lines

    journal_path = journal_of(args)
    out_urls(args)  # a bad --out is named before anything is planned or sent
    refused = _refused_options(args)
    if refused is None:
        signing_key = signing_key_from(args)  # an unreadable key fails here, before anything is planned or sent
        refused = _refused_files(args, journal_path)
    if refused is not None:
        print(f"gcs run: {refused}", file=sys.stderr)
        return 2
    if args.resume:
        mission = load_file(args)
        fleet = None
    else:
        mission, schedule = plan_or_solve(args)
        fleet = prepare(mission, schedule)
    config = run_config(args, signing_key)
    for text in telemetry_warnings(mission, signed=signing_key is not None):
        print(f"gcs run: warning: {text}", file=sys.stderr)
    try:
        out = open(args.events, "a", encoding="utf-8") if args.events else None  # noqa: SIM115 (closed below)
    except OSError as e:
        print(f"gcs run: cannot write events to {args.events}: {e.strerror}", file=sys.stderr)
        return 2

    def emit(record: Record) -> None:
        line = json.dumps(record.to_json(), separators=(",", ":"))
        print(line, flush=True)
        for text in safety_lines(record):
            print(text, file=sys.stderr, flush=True)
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
        print(
            f"gcs run: the run in {journal_path} already ended ({point.info['status']}); nothing to resume",
            file=sys.stderr,
        )
        journal.close()
        return 0
    if point is not None and not args.reupload and (changed := changed_since_upload(journal)):
        print(
            "gcs run: not resuming: another GCS changed the mission on board since this GCS uploaded it ("
            + "; ".join(f"{v}: {what}" for v, what in changed.items())
            + "); pass --reupload to upload the plan's mission again, or fly it from that GCS",
            file=sys.stderr,
        )
        journal.close()
        return 2
    try:
        if point is not None:
            try:
                fleet = resumable_fleet(mission, point)
            except JournalRefused as e:
                print(f"gcs run: {e}", file=sys.stderr)
                return 2
        assert fleet is not None  # planned above, or on --resume the journal's plan (open_for_resume has one)
        operator = Operator(reads_stdin(), approve=args.approve)
        runner = Runner(
            mission,
            fleet,
            config,
            emit=emit,
            journal=journal,
            mission_path=str(args.file),
            approve=operator.approve if args.approve else None,
        )
        operator.runner = runner
        status = asyncio.run(_run(runner, operator, resume=args.resume))
    finally:
        journal.close()
        if out is not None:
            out.close()
    print(f"gcs run: mission {status}", file=sys.stderr)
    return 0 if status == RunStatus.COMPLETE else EXIT_INTERRUPTED if status == RunStatus.INTERRUPTED else 1


def resumable_fleet(mission: Mission, point: ResumePoint) -> FleetPlan:
    """The journal's last plan made ready for the vehicles, as the runner's resume will make it (its
    failures applied to the mission first), or JournalRefused when it does not fit this mission."""
    from elaia.errors import ElaiaError
    from gcs.execution.journal import JournalRefused
    from gcs.execution.repairing import Failure, apply_failure
    from gcs.fleetplan import prepare

    version = point.plan.version
    try:
        m = mission
        for f in point.plan.failures:
            fields: dict[str, Any] = {k: tuple(v) if k == "road" else v for k, v in f.items()}  # Failure checks them
            m = apply_failure(m, Failure(**fields))
        return prepare(m, point.plan.schedule)
    except (KeyError, TypeError, ValueError, ElaiaError) as e:
        raise JournalRefused(
            f"plan version {version} of the journal does not fit {mission.source} "
            f"({type(e).__name__}: {e}); nothing was sent"
        ) from None


EXIT_INTERRUPTED = 130  # the shell's 128 + SIGINT


async def _run(runner: Runner, operator: Operator, *, resume: bool) -> RunStatus:
    """The run, with SIGINT/SIGTERM making the fleet safe (a second one exits at once) and stdin commands."""
    loop = asyncio.get_running_loop()
    signals = 0

    def on_signal(name: str) -> None:
        nonlocal signals
        signals += 1
        if signals == 1:
            print(
                f"gcs run: {name}: stopping; armed vehicles are made safe (flying copters RTL, the others "
                f"hold and disarm), then gcs run exits; {name} again exits at once",
                file=sys.stderr,
                flush=True,
            )
            runner.interrupt(name)
            return
        print(f"gcs run: {name} again: exiting at once, the vehicles are left as they are", file=sys.stderr, flush=True)
        os._exit(EXIT_INTERRUPTED)

    for sig in (signal.SIGINT, signal.SIGTERM):
        loop.add_signal_handler(sig, on_signal, sig.name)
    commands = loop.create_task(operator.serve()) if operator.reading else None
    try:
        return await runner.run(resume=resume)
    finally:
        for sig in (signal.SIGINT, signal.SIGTERM):
            loop.remove_signal_handler(sig)
        if commands is not None:
            commands.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await commands
