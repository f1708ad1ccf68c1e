"""The type checker passes: mypy, configured in pyproject.toml ([tool.mypy]), finds no error in the packages."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def test_mypy_finds_no_error() -> None:
    # no arguments: the config names the packages (files = ...) and the strictness (check_untyped_defs)
    run = subprocess.run([sys.executable, "-m", "mypy"], cwd=ROOT, capture_output=True, text=True, timeout=600)
    errors = [line for line in run.stdout.splitlines() if ": error:" in line]
    assert run.returncode == 0 and not errors, f"mypy reports {len(errors)} errors:\n" + "\n".join(errors[:50])
    assert "Success: no issues found" in run.stdout, run.stdout + run.stderr
