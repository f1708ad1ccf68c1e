"""`gcs console` with no terminal refuses in one line, exit 2, at once (it used to wait for one forever)."""

from __future__ import annotations

import os
import pty
import subprocess
import sys

import pytest

from tests.conftest import EXAMPLES


@pytest.mark.parametrize("no_tty", ["stdin", "stdout", "both"])
def test_console_without_a_terminal_refuses_in_one_line(no_tty):
    master, slave = pty.openpty()
    try:
        stdin = subprocess.DEVNULL if no_tty in ("stdin", "both") else slave
        stdout = subprocess.PIPE if no_tty in ("stdout", "both") else slave
        r = subprocess.run(
            [sys.executable, "-m", "gcs.cli", "console", str(EXAMPLES / "paper.yaml"), "--offline"],
            stdin=stdin,
            stdout=stdout,
            stderr=subprocess.PIPE,
            timeout=30,
        )
    finally:
        os.close(master)
        os.close(slave)
    err = r.stderr.decode()
    assert r.returncode == 2, err
    assert err.splitlines() == ["gcs console: needs a terminal (stdin and stdout); for no terminal use gcs run"]
