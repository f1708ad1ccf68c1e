"""MAVProxy (the PyPI package) as a second, independent tool in tests: `mavproxy.py` run as a subprocess, driven on
its stdin the way an operator types at its prompt, its console lines read back."""

from __future__ import annotations

import re
import shutil
import subprocess
import sys
import threading
import time
from pathlib import Path

MAVPROXY = shutil.which("mavproxy.py", path=str(Path(sys.executable).parent)) or shutil.which("mavproxy.py")


class MavProxy:
    """`mavproxy.py ARGS` as a subprocess: commands on its stdin as an operator types them, its console read back."""

    def __init__(self, *args: str, state_dir: Path) -> None:
        assert MAVPROXY is not None, "MAVProxy not installed (pip install MAVProxy)"
        cmd = [MAVPROXY, *args, f"--state-basedir={state_dir}", "--nowait"]
        self.proc = subprocess.Popen(
            cmd, stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, bufsize=1
        )
        self.lines: list[str] = []
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()

    def _read(self) -> None:
        assert self.proc.stdout is not None
        for line in self.proc.stdout:
            self.lines.append(line.rstrip("\n"))

    def say(self, command: str) -> None:
        assert self.proc.stdin is not None
        self.proc.stdin.write(command + "\n")
        self.proc.stdin.flush()

    def expect(self, pattern: str, timeout: float, since: int = 0) -> tuple[int, re.Match]:
        """The index and match of the first line from `since` on matching `pattern`; AssertionError on time-out."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            for i in range(since, len(self.lines)):
                m = re.search(pattern, self.lines[i])
                if m:
                    return i, m
            time.sleep(0.05)
        raise AssertionError(f"no {pattern!r} from MAVProxy within {timeout} s; last: {self.lines[-15:]}")

    def close(self) -> None:
        if self.proc.poll() is None:
            self.say("exit")
            try:
                self.proc.wait(5)
            except subprocess.TimeoutExpired:
                self.proc.kill()  # it may not take `exit` while it reads parameters, nor SIGTERM
                self.proc.wait(10)
