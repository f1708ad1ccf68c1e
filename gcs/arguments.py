"""The command-line options several `gcs` commands share, in a module that imports nothing but argparse: the
parser of any command is built without loading the solver, the link or the console (`gcs --help` and argument
errors stay fast)."""

from __future__ import annotations

import argparse

SIGNING_ENV = "ELAIA_SIGNING_KEY"  # vehicles.link.signing.ENV_VAR (a test holds them equal)


def add_solver_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--time-limit", type=float, default=10.0, metavar="S", help="solver time limit in wall seconds (default 10)"
    )
    p.add_argument("--workers", type=int, default=2, help="CP-SAT worker threads (default 2)")
    p.add_argument("--seed", type=int, default=0, help="solver random seed (default 0)")
    p.add_argument("--quiet", action="store_true", help="no solver progress on stderr")


def add_link_argument(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--link",
        action="append",
        default=[],
        metavar="NAME=URL",
        help="reach vehicle NAME (or 'all') on URL instead of the file's link, e.g. a=udpin:127.0.0.1:14551, "
        "a=tcp:127.0.0.1:5760, a=/dev/ttyUSB0,57600 (pymavlink's forms) or a=udpin://127.0.0.1:14551 (repeatable)",
    )


def add_plan_argument(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--plan",
        metavar="PLAN.json",
        help="fly this saved plan (from gcs plan FILE --out PLAN.json) instead of solving: what was "
        "reviewed is what is uploaded; refused, with the reasons, if it no longer fits FILE",
    )


def add_plan_arguments(p: argparse.ArgumentParser) -> None:
    """FILE, the solver flags and --plan, shared by hierarchy, project and export."""
    p.add_argument("file", help="mission.yaml")
    p.add_argument("--plan", metavar="PLAN.json", help="use this saved plan (gcs plan --json) instead of solving")
    add_solver_arguments(p)


def add_signing_argument(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--signing-key",
        metavar="FILE",
        help="MAVLink 2 signing key file (64 hex digits, or a passphrase hashed with SHA-256 as "
        f"MAVProxy does, or the 32 bytes); else ${SIGNING_ENV}; else no signing",
    )


def add_out_argument(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--out",
        action="append",
        default=[],
        metavar="URL",
        help="forward every vehicle's traffic to another GCS on URL and its commands back, as MAVProxy's --out "
        "(e.g. udpout:127.0.0.1:14560 for QGroundControl; repeatable)",
    )


def out_urls(args: argparse.Namespace) -> tuple[str, ...]:
    """The --out URLs in the URL form; UsageError naming the flag for a bad one."""
    from elaia.link_strings import canonical_link
    from gcs.usage import UsageError
    from missions.loader import link_problem

    problems = [f"--out {u}: {why}" for u in args.out if (why := link_problem(u))]
    if problems:
        raise UsageError("\n".join(problems))
    return tuple(canonical_link(u) for u in args.out)
