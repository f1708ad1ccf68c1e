"""Layer contracts: the core imports no Textual and no gcs; the stub imports none of the GCS packages."""

from __future__ import annotations

import subprocess
import sys

import pytest

PROBE = """
import importlib, pkgutil, sys
pkg = importlib.import_module({pkg!r})
for m in pkgutil.walk_packages(pkg.__path__, {pkg!r} + "."):
    if not m.name.endswith("__main__"):
        importlib.import_module(m.name)
print(" ".join(sorted({{n.split(".")[0] for n in sys.modules}})))
"""

FORBIDDEN = {
    "elaia": {"textual", "gcs", "missions", "vehicles", "sitl_stub"},
    "missions": {"textual", "gcs", "vehicles", "sitl_stub"},
    "vehicles": {"textual", "gcs", "sitl_stub"},
    "sitl_stub": {"textual", "gcs", "missions", "vehicles", "elaia"},
}


@pytest.mark.parametrize("pkg", sorted(FORBIDDEN))
def test_package_imports_stay_inside_their_layer(pkg):
    r = subprocess.run([sys.executable, "-c", PROBE.format(pkg=pkg)], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    loaded = set(r.stdout.split())
    assert not loaded & FORBIDDEN[pkg], f"{pkg} pulls in {sorted(loaded & FORBIDDEN[pkg])}"


def test_plan_command_does_not_load_textual():
    r = subprocess.run(
        [
            sys.executable,
            "-c",
            "import sys, gcs.cli, gcs.commands.plan, gcs.commands.upload;print('textual' in sys.modules)",
        ],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert r.stdout.strip() == "False", r.stderr


def test_the_link_loads_no_mission_code():
    r = subprocess.run(
        [
            sys.executable,
            "-c",
            "import sys, vehicles.link; print(sorted(m for m in sys.modules if m.split('.')[0] == 'missions'))",
        ],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip() == "[]"
