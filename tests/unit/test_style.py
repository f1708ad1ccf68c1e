"""The tree as ruff leaves it: lint clean and formatted (`.ci/run` runs the test command, so this is CI's check)."""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]


def ruff(*args: str) -> subprocess.CompletedProcess:
    exe = shutil.which("ruff") or str(Path(sys.executable).with_name("ruff"))
    return subprocess.run([exe, *args], cwd=REPO, capture_output=True, text=True, timeout=120)


@pytest.mark.parametrize("args", [("check", "."), ("format", "--check", ".")], ids=["check", "format"])
def test_ruff_finds_nothing_to_say(args):
    r = ruff(*args)
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-2000:]
