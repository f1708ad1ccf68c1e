"""The `gcs` command line: each subcommand lives in `gcs.commands.<name>` and is imported lazily."""

from __future__ import annotations

import argparse
import importlib
import os
import pkgutil
import platform
import sys

import gcs.commands
from elaia.errors import ElaiaError
from gcs.usage import UsageError

EXIT_OK, EXIT_FAIL, EXIT_INVALID, EXIT_INFEASIBLE = 0, 1, 2, 3
VERSION_FLAGS = ("--version", "-V")


def version_text() -> str:
    """`gcs 0.1.0 (elaia-gcs)` and the versions a bug report needs: Python, pymavlink, OR-Tools, Textual."""
    from importlib import metadata  # 30 ms: only when asked

    def of(dist: str) -> str:
        try:
            return metadata.version(dist)
        except metadata.PackageNotFoundError:
            return "not installed"

    deps = ", ".join(
        f"{name} {of(dist)}"
        for name, dist in (("pymavlink", "pymavlink"), ("OR-Tools", "ortools"), ("Textual", "textual"))
    )
    return f"gcs {of('elaia-gcs')} (elaia-gcs; Python {platform.python_version()}, {deps})"


class _Version(argparse.Action):
    """`--version`: the version on one line, unwrapped, worked out only when asked for."""

    def __init__(self, option_strings, dest=argparse.SUPPRESS, **kw) -> None:
        super().__init__(option_strings, dest, nargs=0, default=argparse.SUPPRESS, **kw)

    def __call__(self, parser, namespace, values, option_string=None) -> None:
        print(version_text())
        parser.exit()


def _command_names() -> list[str]:
    return sorted(m.name for m in pkgutil.iter_modules(gcs.commands.__path__) if not m.name.startswith("_"))


def command_name(module: str) -> str:
    """`export` for gcs.commands.export, `import` for gcs.commands.import_ (a Python keyword)."""
    return module.rstrip("_").replace("_", "-")


def build_parser(only: str | None = None, *, subcommands: bool = True) -> argparse.ArgumentParser:
    """The parser; with `only`, just that subcommand's module is imported and its options added, and none
    without `subcommands` (start-up stays fast: a command module imports what it needs when it runs)."""
    parser = argparse.ArgumentParser(
        prog="gcs", description="Elaia GCS: plan, execute and repair team missions over MAVLink."
    )
    parser.add_argument(
        *VERSION_FLAGS,
        action=_Version,
        help="show the version (and Python's, pymavlink's, OR-Tools', Textual's) and exit",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    names = _command_names() if subcommands else []
    chosen = [n for n in names if command_name(n) == only]
    for name in chosen or names:
        module = importlib.import_module(f"gcs.commands.{name}")
        p = sub.add_parser(
            command_name(name),
            help=module.__doc__.strip().splitlines()[0] if module.__doc__ else None,
            description=module.__doc__,
        )
        if chosen:  # the listing (`gcs --help`, a wrong command) needs no command's options
            module.add_arguments(p)
        p.set_defaults(_module=module)
    return parser


def _report(e: ElaiaError) -> int:
    """Print an error the command raised on purpose; its exit code."""
    # imported here: loading `missions` loads the mission-file parser, which `gcs --help` does without
    from missions.errors import MissionFileError, PlanningError

    if isinstance(e, MissionFileError):
        print(f"gcs: {e.title}:\n{e}", file=sys.stderr)
        return EXIT_INVALID
    print(f"gcs: {e.title}: {e}", file=sys.stderr)
    if isinstance(e, PlanningError):
        # "invalid": the file's numbers, though each within its bound, are too big together for the model
        return {"infeasible": EXIT_INFEASIBLE, "invalid": EXIT_INVALID}.get(e.status, EXIT_FAIL)
    return EXIT_FAIL


def main(argv: list[str] | None = None) -> int:
    """Entry point of the `gcs` console script; returns the process exit code."""
    argv = sys.argv[1:] if argv is None else argv
    parser = build_parser(
        argv[0] if argv and not argv[0].startswith("-") else None,
        subcommands=argv[:1] not in ([f] for f in VERSION_FLAGS),
    )
    args = parser.parse_args(argv)
    if not getattr(args, "_module", None):
        parser.print_help()
        return EXIT_INVALID
    try:
        return int(args._module.run(args) or 0)
    except UsageError as e:
        print("\n".join(f"gcs: {line}" for line in str(e).splitlines()), file=sys.stderr)
        return EXIT_INVALID
    except ElaiaError as e:
        return _report(e)
    except KeyboardInterrupt:
        print("gcs: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        # the reader went away (e.g. `gcs plan … | head`): stop quietly, as Unix tools do
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 141


if __name__ == "__main__":
    sys.exit(main())
