"""Run a benchmark (`gcs bench planner`, …): figures printed, and written as JSON with --json."""

from __future__ import annotations

import argparse
import importlib
import importlib.util
import pkgutil
import sys


def _names() -> list[str]:
    # the package's folder without importing it (it loads the benchmark data readers)
    spec = importlib.util.find_spec("gcs.bench")
    assert spec is not None and spec.submodule_search_locations is not None
    return sorted(m.name for m in pkgutil.iter_modules(spec.submodule_search_locations) if not m.name.startswith("_"))


def add_arguments(p: argparse.ArgumentParser) -> None:
    sub = p.add_subparsers(dest="bench", metavar="NAME", required=True)
    for name in _names():
        module = importlib.import_module(f"gcs.bench.{name}")
        if not hasattr(module, "add_arguments"):
            continue  # a part of another benchmark (gcs.bench.ardupilot is `gcs bench link --ardupilot`)
        doc = (module.__doc__ or "").strip()
        q = sub.add_parser(name.replace("_", "-"), help=doc.splitlines()[0] if doc else None, description=doc)
        module.add_arguments(q)
        q.set_defaults(_bench=module)


def run(args: argparse.Namespace) -> int:
    try:
        return int(args._bench.run(args) or 0)
    except ModuleNotFoundError as e:
        if (e.name or "").split(".")[0] != "mavsdk":
            raise
        print("gcs bench: this benchmark compares with mavsdk: pip install 'elaia-gcs[bench]'", file=sys.stderr)
        return 2
