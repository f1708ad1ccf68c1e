"""Shared CLI plumbing for commands that load and solve a mission file, or fly a saved plan (--plan)."""

from __future__ import annotations

import argparse
import json
import sys
import time
from dataclasses import replace
from pathlib import Path

from elaia.link_strings import canonical_link
from gcs.usage import UsageError
from missions.branches import branch_plans
from missions.errors import MissionFileError, NetError, Problem
from missions.loader import link_problem, load_mission
from missions.model import Mission
from missions.net.build import build_net
from missions.net.petri import PlanNet
from missions.plan_check import ensure_fits
from missions.planner import PlannerConfig, plan
from missions.schedule import Schedule
from vehicles.checks import CHECKS


class PlanFileError(MissionFileError):
    """A plan JSON (from `gcs plan --out`) that cannot be read or written."""

    title = "bad plan file"

    def __init__(self, path: str, message: str) -> None:
        super().__init__(str(path), [Problem(path="", message=message)])


def config_from(args: argparse.Namespace) -> PlannerConfig:
    """Planner settings from the CLI; improving solutions go to stderr once a solve takes a while."""
    started = time.perf_counter()
    quiet = getattr(args, "quiet", False)

    def progress(seconds: float, objective: float) -> None:
        if not quiet and time.perf_counter() - started > 1.0:
            print(f"  solving… {seconds:6.2f} s  objective {objective:g}", file=sys.stderr, flush=True)

    return PlannerConfig(time_limit=args.time_limit, workers=args.workers, seed=args.seed, on_solution=progress)


def with_links(mission: Mission, overrides: list[str]) -> Mission:
    """The mission with the `--link NAME=URL` overrides applied (URL in either form: pymavlink's or the URL
    form); UsageError naming the flag and each bad one."""
    vehicles = dict(mission.vehicles)
    problems = []
    for text in overrides:
        name, sep, url = text.partition("=")
        if not sep:
            problems.append(f"--link: expected NAME=URL, got {text!r}")
            continue
        names = list(vehicles) if name == "all" else [name]
        if name != "all" and name not in vehicles:
            problems.append(f"--link: no vehicle {name!r}; the fleet is {', '.join(vehicles)}")
            continue
        why = link_problem(url)
        if why:
            problems.append(f"--link {name}: {why}")
            continue
        for n in names:
            vehicles[n] = replace(vehicles[n], link=canonical_link(url))
    if problems:
        raise UsageError("\n".join(problems))
    return replace(mission, vehicles=vehicles)


def load_file(args: argparse.Namespace) -> Mission:
    """Load `args.file` (with any --link overrides), its warnings on stderr (before solving: they may be why
    it fails)."""
    mission = load_mission(args.file, checks=CHECKS)
    for w in mission.warnings:
        print(f"gcs: warning: {w.render(mission.source)}", file=sys.stderr)
    return with_links(mission, getattr(args, "link", None) or [])


def solve_file(args: argparse.Namespace) -> tuple[Mission, Schedule]:
    """Load `args.file` and plan it; errors propagate as ElaiaError for cli.py to word."""
    mission = load_file(args)
    return mission, plan(mission, config_from(args))


def read_plan(path: str | Path) -> Schedule:
    """The schedule in a plan JSON file, or PlanFileError (exit 2) saying why it cannot be read."""
    try:
        data = json.loads(Path(path).read_text(encoding="utf-8"))
    except OSError as e:
        raise PlanFileError(str(path), f"cannot read it: {e.strerror}") from None
    except ValueError as e:
        raise PlanFileError(str(path), f"not JSON: {e}") from None
    try:
        return Schedule.from_dict(data)
    except KeyError as e:
        raise PlanFileError(str(path), f"not a plan JSON (gcs plan --out): no {e.args[0]!r}") from None
    except (ValueError, TypeError, AttributeError) as e:
        raise PlanFileError(str(path), f"not a plan JSON (gcs plan --out): {e}") from None


def plan_for(mission: Mission, path: str | Path) -> Schedule:
    """The saved plan at `path`, checked against the mission (PlanMismatchError when it no longer fits)."""
    return ensure_fits(mission, read_plan(path), plan_source=str(path))


def plan_or_solve(args: argparse.Namespace) -> tuple[Mission, Schedule]:
    """`args.file` and its plan: the saved one of --plan (checked against the file), else solved."""
    if not isinstance(getattr(args, "plan", None), str):
        return solve_file(args)
    mission = load_file(args)
    return mission, plan_for(mission, args.plan)


def save_plan(path: str | Path, text: str) -> None:
    """Write a plan JSON (as `gcs plan --json` prints it) for a later --plan."""
    try:
        Path(path).write_text(text + "\n", encoding="utf-8")
    except OSError as e:
        raise PlanFileError(str(path), f"cannot write it: {e.strerror}") from None


def load_plan(args: argparse.Namespace) -> tuple[Mission, Schedule]:
    """The mission and its schedule: the saved plan of --plan (checked against the file), or solved."""
    return plan_or_solve(args)


def plan_net(args: argparse.Namespace, mission: Mission, schedule: Schedule) -> PlanNet:
    """The plan net, with a choice branch for each predicted event whose alternative the planner schedules."""
    if not any(e.kind == "predicted" for e in mission.events):
        return build_net(schedule, mission)
    branches, missing = branch_plans(mission, schedule, replace(config_from(args), on_solution=None))
    for name, why in sorted(missing.items()):
        print(f"gcs: note: predicted event {name} gets no branch: {why}", file=sys.stderr)
    try:
        return build_net(schedule, mission, branches={e: alt for e, (alt, _) in branches.items()})
    except NetError as e:
        print(f"gcs: note: the plan net carries the main course only: {e}", file=sys.stderr)
        return build_net(schedule, mission)
