"""Headless execution: plan (or fly the saved plan of --plan), upload, start, monitor, diagnose and repair until
the mission ends; events as JSON lines."""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import json
import os
import signal
import stat
import sys
import threading
from pathlib import Path

from gcs.execution.controller import ControlConfig
from gcs.execution.journal import Binding, Journal, JournalRefused, ResumePoint
from gcs.execution.monitor import MonitorConfig
from gcs.execution.records import Record, Rejected, SafetyDone
from gcs.execution.repairing import Failure, apply_failure
from gcs.execution.runner import RunConfig, Runner
from gcs.fleetplan import FleetPlan, prepare
from gcs.planning import (
    add_link_argument,
    add_plan_argument,
    add_solver_arguments,
    config_from,
    load_file,
    plan_or_solve,
)
from gcs.safety import Outcome as SafetyOutcome
from gcs.safety import parse_command
from gcs.signing import add_signing_argument, signing_key_from
from missions.errors import ElaiaError
from missions.model import Mission
from missions.repair import PAPER, RepairPolicy
from vehicles.link import LinkError, ProtocolTimeouts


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
        "plan's times, windows and latencies, never the link's time-outs",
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
        help="wall seconds without a heartbeat before a vehicle is lost (default 5; the link's clock, "
        "not scaled by --time-scale: 100 mission seconds at 20x); a vehicle not heard for 2 wall "
        "seconds (or S, if less) gets no transition fired until it is heard again or lost",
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
    p.add_argument("--no-verify", action="store_true", help="do not read uploads back")
    p.add_argument(
        "--repair-policy",
        choices=("widen", "paper"),
        default="widen",
        help="widen (default): a local repair much worse than the plan also tries up to two wider "
        "scopes, adopted only if better; paper: climb the hierarchy only when a scope fails",
    )
    add_solver_arguments(p)


def run(args: argparse.Namespace) -> int:
    if args.time_scale <= 0:
        print("gcs run: --time-scale must be > 0", file=sys.stderr)
        return 2
    if args.resume and args.plan:
        print(
            "gcs run: --resume carries on with the plan in the journal (the one flown, repairs included); drop --plan",
            file=sys.stderr,
        )
        return 2
    signing_key = signing_key_from(args)  # an unreadable key fails here, before anything is planned or sent
    if args.arm_timeout <= 0:
        print("gcs run: --arm-timeout must be > 0", file=sys.stderr)
        return 2
    if args.tlog:
        try:
            Path(args.tlog).mkdir(parents=True, exist_ok=True)
        except OSError as e:
            print(f"gcs run: cannot make --tlog {args.tlog}: {e.strerror}", file=sys.stderr)
            return 2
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
        time_scale=args.time_scale,
        planner=planner,
        wait=args.wait,
        tlog_dir=args.tlog,
        max_seconds=args.max_seconds,
        verify=not args.no_verify,
        timeouts=ProtocolTimeouts(arm_timeout=args.arm_timeout),
        repair_policy=PAPER if args.repair_policy == "paper" else RepairPolicy(),
        signing_key=signing_key,
        control=ControlConfig(
            monitor=MonitorConfig(
                heartbeat_timeout=args.heartbeat_timeout, grace=args.grace, late_after=args.late_after
            ),
            approve=args.approve,
        ),
    )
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
    try:
        if point is not None:
            try:
                fleet = resumable_fleet(mission, point)
            except JournalRefused as e:
                print(f"gcs run: {e}", file=sys.stderr)
                return 2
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
    return 0 if status == "complete" else EXIT_INTERRUPTED if status == "interrupted" else 1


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
        raise JournalRefused(
            f"plan version {version} of the journal does not fit {mission.source} "
            f"({type(e).__name__}: {e}); nothing was sent"
        ) from None


EXIT_INTERRUPTED = 130  # the shell's 128 + SIGINT


def reads_stdin() -> bool:
    """Whether `gcs run` takes commands on stdin: when it is a terminal, a pipe or a file, not /dev/null (a
    character device that is no terminal), a socket or a closed descriptor."""
    try:
        mode = os.fstat(0).st_mode
    except OSError:
        return False
    return os.isatty(0) or stat.S_ISFIFO(mode) or stat.S_ISREG(mode)


async def _run(runner: Runner, operator: Operator, *, resume: bool) -> str:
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


HELP = (
    "commands: hold|rtl|land|disarm [NAME|SUBTEAM|all] [force]  (disarm force: even a flying copter); "
    "resume [NAME|all]; conflicts; accept NAME (another address claiming NAME's sysid is really NAME); help"
)


class Operator:
    """`gcs run`'s stdin: one line per command, read at any time; with --approve a line y or n answers the
    repair question that is waiting (every other line is still a command). A reader thread of its own
    (os.read on the descriptor: a thread blocked in sys.stdin would hold its lock at exit) feeds the loop."""

    def __init__(self, reading: bool, *, approve: bool) -> None:
        self.reading = reading
        self.approving = approve
        self.runner: Runner | None = None
        self._lines: asyncio.Queue[str | None] | None = None
        self._answer: asyncio.Future | None = None
        self.eof = not reading

    def _reader(self, loop: asyncio.AbstractEventLoop) -> None:
        buf = b""
        while True:
            try:
                chunk = os.read(0, 4096)
            except OSError:
                chunk = b""
            if not chunk:
                loop.call_soon_threadsafe(self._lines.put_nowait, None)
                return
            buf += chunk
            *lines, buf = buf.split(b"\n")
            for ln in lines:
                loop.call_soon_threadsafe(self._lines.put_nowait, ln.decode("utf-8", "replace"))

    async def serve(self) -> None:
        loop = asyncio.get_running_loop()
        self._lines = asyncio.Queue()
        threading.Thread(target=self._reader, args=(loop,), name="gcs-run-stdin", daemon=True).start()
        while (line := await self._lines.get()) is not None:
            await self.handle(line)
        self.eof = True
        if self._answer is not None and not self._answer.done():
            self._answer.set_result("abort")  # nobody is left to answer: as before, the halted vehicles abort

    async def handle(self, line: str) -> None:
        text = line.strip()
        if not text:
            return
        word = text.lower()
        if self._answer is not None and not self._answer.done() and word in ("y", "yes", "n", "no"):
            self._answer.set_result(word in ("y", "yes"))
            return
        if word == "help":
            print(f"gcs run: {HELP}", file=sys.stderr, flush=True)
            return
        runner = self.runner
        words = word.split()
        if words[0] == "resume" and len(words) <= 2:
            who = None if len(words) == 1 or words[1] == "all" else words[1]
            try:
                if runner.snapshot() is None or not runner.live:
                    raise KeyError("no mission is running yet")
                runner.resume(who)
            except KeyError as e:
                print(f"gcs run: resume: {e.args[0]}", file=sys.stderr, flush=True)
            return
        if words[0] in ("accept", "conflicts") and len(words) <= 2:
            self._peers(words)
            return
        parsed = parse_command(text)
        if parsed is None:
            print(f"gcs run: not a command: {text!r}; {HELP}", file=sys.stderr, flush=True)
            return
        command, who, force = parsed
        try:
            await runner.safety_command(command, who, force=force, why="operator (stdin)")
        except KeyError as e:
            print(f"gcs run: {command}: {e.args[0]}", file=sys.stderr, flush=True)

    def _peers(self, words: list[str]) -> None:
        """`conflicts`: the vehicles another address claims; `accept NAME`: that address is really NAME."""
        runner = self.runner
        if words[0] == "conflicts":
            found = runner.conflicts() if runner is not None else []
            for name, what in found:
                print(f"gcs run: {name}: {what}; 'accept {name}' if it is really {name}", file=sys.stderr, flush=True)
            if not found:
                print("gcs run: no address claims a vehicle of the fleet", file=sys.stderr, flush=True)
            return
        if len(words) != 2:
            print("gcs run: accept NAME: which vehicle?", file=sys.stderr, flush=True)
            return
        try:
            said = runner.accept_peer(words[1])
        except (KeyError, LinkError) as e:
            said = f"accept: {e.args[0] if isinstance(e, KeyError) else e}"
        print(f"gcs run: {said}", file=sys.stderr, flush=True)

    async def approve(self, info: dict) -> bool | str:
        if self.eof:
            return "abort"
        self._answer = asyncio.get_running_loop().create_future()
        print(
            f"gcs run: repair for event {info['event']} ready: apply it? type y or n (n: the vehicles it "
            "halted keep holding; then hold/rtl/land/disarm them, or resume)",
            file=sys.stderr,
            flush=True,
        )
        try:
            return await self._answer
        finally:
            self._answer = None


def safety_lines(record: Record) -> list[str]:
    """What a `safety` or `rejected` record says to the operator on stderr."""
    match record:
        case SafetyDone(command=command, why=why, vehicles=outcomes):
            what = "making the fleet safe" if command == "leave" else command
            return [f"gcs run: {what} ({why}):"] + [f"  {SafetyOutcome.from_json(v).line()}" for v in outcomes]
        case Rejected(id=rid, holding=holding, modes=modes) if holding:
            held = ", ".join(f"{v} ({modes.get(v, 'its reaction')})" for v in holding)
            return [
                f"gcs run: repair {rid} rejected: {held} keep holding, out of the plan; type "
                "rtl|land|disarm NAME, resume NAME, or leave them holding"
            ]
    return []
