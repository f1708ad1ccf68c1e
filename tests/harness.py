"""What the end-to-end tests share to drive the GCS from outside, as a user does: a free port on 127.0.0.1,
`gcs` run to its end, and `gcs run` as a subprocess whose JSON lines a test waits on."""

from __future__ import annotations

import json
import signal
import socket
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

GCS = (sys.executable, "-m", "gcs.cli")
Record = dict[str, Any]


def free_port(kind: socket.SocketKind = socket.SOCK_DGRAM) -> int:
    """A port on 127.0.0.1 that nothing holds now: UDP, or TCP with `socket.SOCK_STREAM`."""
    with socket.socket(socket.AF_INET, kind) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def gcs(*args: str, timeout: float = 120) -> subprocess.CompletedProcess:
    """`gcs ARGS…` run to its end, its stdout and stderr captured as text."""
    return subprocess.run([*GCS, *args], capture_output=True, text=True, timeout=timeout)


class GcsRun:
    """`gcs run FILE` as a subprocess (one solver worker, quiet), its JSON lines read back as it writes them.

    The lines come from its `--events` file, or from its stdout with `events=False`; `stdin=True` gives it a
    pipe for the operator's commands (`say`). Subclasses set the mission clock and the bounds."""

    time_scale: float = 20.0  # mission seconds per wall second: the stub fleet's speed-up
    max_seconds: float = 60.0  # `--max-seconds`: the run stops itself by then
    wait_s: float = 60.0  # how long `wait_for` waits by default (wall seconds)
    finish_s: float = 90.0  # how long `finish` waits by default
    step_s: float = 0.02  # how often the lines are read again

    def __init__(
        self,
        path: Path,
        tmp: Path,
        *extra: str,
        name: str = "run",
        journal: Path | None = None,
        events: bool = True,
        tlog: bool = True,
        stdin: bool = False,
    ) -> None:
        self.journal = journal or tmp / "journal.sqlite"  # shared by the runs of one test: --resume reads it
        self.events = tmp / f"{name}.jsonl" if events else None
        self.tlog = tmp / f"tlog-{name}" if tlog else None
        self.out_path, self.err_path = tmp / f"{name}.out", tmp / f"{name}.err"
        cmd = [*GCS, "run", str(path), "--time-scale", f"{self.time_scale:g}", "--workers", "1", "--quiet"]
        cmd += ["--journal", str(self.journal), "--max-seconds", f"{self.max_seconds:g}"]
        if self.events is not None:
            cmd += ["--events", str(self.events)]
        if self.tlog is not None:
            self.tlog.mkdir()
            cmd += ["--tlog", str(self.tlog)]
        self.out = open(self.out_path, "w")  # noqa: SIM115 (closed in finish or kill)
        self.err = open(self.err_path, "w")  # noqa: SIM115 (closed in finish or kill)
        pipe = subprocess.PIPE if stdin else None
        self.proc = subprocess.Popen([*cmd, *extra], stdin=pipe, stdout=self.out, stderr=self.err)

    def lines(self) -> list[Record]:
        """Every whole JSON line written so far."""
        source = self.events if self.events is not None else self.out_path
        out: list[Record] = []
        if source.exists():
            for ln in source.read_text().splitlines():
                try:
                    out.append(json.loads(ln))
                except json.JSONDecodeError:
                    break  # a line being written
        return out

    def of(self, kind: str) -> list[Record]:
        return [r for r in self.lines() if r["type"] == kind]

    def wait_for(self, pred: Callable[[Record], object], timeout: float | None = None) -> Record:
        """The first line `pred` accepts, once written; an AssertionError if the run ends or time runs out first."""
        bound = self.wait_s if timeout is None else timeout
        deadline = time.monotonic() + bound
        while True:
            hit = [r for r in self.lines() if pred(r)]
            if hit:
                return hit[0]
            if self.proc.poll() is not None:
                hit = [r for r in self.lines() if pred(r)]  # its last lines may have come as it exited
                if hit:
                    return hit[0]
                raise AssertionError(f"gcs run exited ({self.proc.returncode}) first: {self.stderr()[-2500:]}")
            if time.monotonic() >= deadline:
                raise AssertionError(f"no such record within {bound:g} s; last: {self.lines()[-3:]}")
            time.sleep(self.step_s)

    def say(self, line: str) -> None:
        """One line on its stdin (with `stdin=True`), as an operator types it."""
        assert self.proc.stdin is not None, "started without stdin=True"
        self.proc.stdin.write(line.encode() + b"\n")
        self.proc.stdin.flush()

    def finish(self, timeout: float | None = None) -> int:
        """Its exit code, once it ends by itself."""
        try:
            return self.proc.wait(self.finish_s if timeout is None else timeout)
        finally:
            self._close()

    def kill(self) -> None:
        """SIGKILL, as a GCS that crashes: nothing of its own runs after."""
        self.proc.send_signal(signal.SIGKILL)
        self.proc.wait(10)
        self._close()

    def stderr(self) -> str:
        if not self.err.closed:
            self.err.flush()
        return self.err_path.read_text(errors="replace")

    def _close(self) -> None:
        for f in (self.out, self.err, self.proc.stdin):
            if f is not None:
                f.close()
