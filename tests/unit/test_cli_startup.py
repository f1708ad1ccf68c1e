"""`gcs --help` and argument errors load no solver, console or link: each command imports what it needs when it
runs (checked in a subprocess's sys.modules, not timed: `gcs bench`-free figures are in docs/operator-kit.md)."""

from __future__ import annotations

import subprocess
import sys

import pytest

PROBE = """
import runpy, sys
sys.argv = ["gcs", *{args!r}]
try:
    runpy.run_module("gcs.cli", run_name="__main__")
except SystemExit as e:
    code = e.code
print("MODULES", " ".join(sorted({{n.split(".")[0] for n in sys.modules}})), file=sys.stderr)
print("EXIT", code, file=sys.stderr)
"""
HEAVY = {"ortools", "pandas", "textual", "pymavlink", "numpy", "networkx", "mavsdk", "missions", "sitl_stub"}


def loaded(*args: str) -> tuple[set[str], str, str]:
    r = subprocess.run([sys.executable, "-c", PROBE.format(args=args)], capture_output=True, text=True, timeout=60)
    lines = r.stderr.splitlines()
    modules = next(ln for ln in lines if ln.startswith("MODULES ")).split()[1:]
    code = next(ln for ln in lines if ln.startswith("EXIT ")).split()[1]
    return set(modules), code, r.stdout + r.stderr


@pytest.mark.parametrize(
    "args",
    [
        ("--help",),
        (),
        ("nosuch",),
        ("plan",),  # FILE missing
        ("run", "m.yaml", "--bogus"),
        ("upload", "--help"),
        ("console", "m.yaml", "--time-scale", "x"),
        ("demo", "--fault", "nope"),
        ("export", "m.yaml", "--format", "xls", "--out", "d"),
        ("import",),
        ("hierarchy", "--help"),
        ("project", "m.yaml"),  # --agent missing
    ],
)
def test_help_and_argument_errors_load_no_solver_console_or_link(args):
    modules, code, out = loaded(*args)
    assert code in ("0", "2"), out
    assert not modules & HEAVY, f"gcs {' '.join(args)} loads {sorted(modules & HEAVY)}"


def test_the_listing_names_every_command_with_its_line():
    _, code, out = loaded("--help")
    assert code == "0"
    for name in ("console", "demo", "export", "import", "plan", "run", "upload"):
        assert f"\n    {name} " in out


def test_the_signing_option_names_the_variable_the_link_reads():
    from gcs.arguments import SIGNING_ENV
    from vehicles.link.signing import ENV_VAR

    assert SIGNING_ENV == ENV_VAR
