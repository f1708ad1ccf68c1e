"""The `gcs` command line: each subcommand lives in `gcs.commands.<name>` and is imported lazily."""

from __future__ import annotations

import argparse
import importlib
import os
import pkgutil
import sys

import gcs.commands
from missions.errors import ElaiaError, MissionFileError, PlanningError

EXIT_OK, EXIT_FAIL, EXIT_INVALID, EXIT_INFEASIBLE = 0, 1, 2, 3


def _command_names() -> list[str]:
    return sorted(m.name for m in pkgutil.iter_modules(gcs.commands.__path__) if not m.name.startswith("_"))


def build_parser(only: str | None = None) -> argparse.ArgumentParser:
    """The parser; with `only`, just that subcommand's module is imported (start-up stays fast)."""
    parser = argparse.ArgumentParser(prog="gcs", description="Elaia GCS: plan, execute and repair team missions over MAVLink.")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    names = _command_names()
    if only is not None and only.replace("-", "_") in names:
        names = [only.replace("-", "_")]
    for name in names:
        module = importlib.import_module(f"gcs.commands.{name}")
        p = sub.add_parser(name.replace("_", "-"), help=module.__doc__.strip().splitlines()[0] if module.__doc__ else None,
                           description=module.__doc__)
        module.add_arguments(p)
        p.set_defaults(_module=module)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Entry point of the `gcs` console script; returns the process exit code."""
    argv = sys.argv[1:] if argv is None else argv
    parser = build_parser(argv[0] if argv and not argv[0].startswith("-") else None)
    args = parser.parse_args(argv)
    if not getattr(args, "_module", None):
        parser.print_help()
        return EXIT_INVALID
    try:
        return int(args._module.run(args) or 0)
    except MissionFileError as e:
        print(f"gcs: {e.title}:\n{e}", file=sys.stderr)
        return EXIT_INVALID
    except PlanningError as e:
        print(f"gcs: {e.title}: {e}", file=sys.stderr)
        return EXIT_INFEASIBLE if e.status == "infeasible" else EXIT_FAIL
    except ElaiaError as e:
        print(f"gcs: {e.title}: {e}", file=sys.stderr)
        return EXIT_FAIL
    except KeyboardInterrupt:
        print("gcs: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        # the reader went away (e.g. `gcs plan … | head`): stop quietly, as Unix tools do
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 141


if __name__ == "__main__":
    sys.exit(main())
