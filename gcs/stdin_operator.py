"""`gcs run`'s operator on stdin: commands (hold, rtl, land, disarm, resume, conflicts, accept) and the
answer to a repair waiting for approval; what a safety or rejection record says on stderr."""

from __future__ import annotations

import asyncio
import os
import stat
import sys
import threading

from gcs.execution.records import Record, Rejected, SafetyDone
from gcs.execution.runner import Runner
from gcs.safety import Outcome as SafetyOutcome
from gcs.safety import parse_command
from vehicles.link import LinkError


def reads_stdin() -> bool:
    """Whether `gcs run` takes commands on stdin: when it is a terminal, a pipe or a file, not /dev/null (a
    character device that is no terminal), a socket or a closed descriptor."""
    try:
        mode = os.fstat(0).st_mode
    except OSError:
        return False
    return os.isatty(0) or stat.S_ISFIFO(mode) or stat.S_ISREG(mode)


HELP = (
    "commands: hold|rtl|land|disarm [NAME|SUBTEAM|all] [force]  (disarm force: even a flying copter); "
    "resume [NAME|all]; conflicts; accept NAME [HOST:PORT] (the address claiming NAME's sysid, or the one given, "
    "is really NAME); help"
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
        queue = self._lines
        assert queue is not None, "serve() makes the queue before it starts the reader"
        buf = b""
        while True:
            try:
                chunk = os.read(0, 4096)
            except OSError:
                chunk = b""
            if not chunk:
                loop.call_soon_threadsafe(queue.put_nowait, None)
                return
            buf += chunk
            *lines, buf = buf.split(b"\n")
            for ln in lines:
                loop.call_soon_threadsafe(queue.put_nowait, ln.decode("utf-8", "replace"))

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
        assert runner is not None, "gcs run gives the operator its runner before it serves stdin"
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
        if words[0] in ("accept", "conflicts") and len(words) <= 3:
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
        if len(words) not in (2, 3):
            print("gcs run: accept NAME [HOST:PORT]: which vehicle?", file=sys.stderr, flush=True)
            return
        assert runner is not None, "gcs run gives the operator its runner before it serves stdin"
        try:
            said = runner.accept_peer(words[1], words[2] if len(words) == 3 else None)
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
