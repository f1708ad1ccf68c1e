"""Show the hierarchical team plan of a mission: subteams, levels, time spans and the organisation over time.

The mission is solved (or its saved plan JSON read with --plan), turned into the plan net,
reduced with the paper's six rules, and unfolded into the tree of subnets.
"""

from __future__ import annotations

import argparse
import json
import sys
from dataclasses import asdict, replace
from typing import Any

from gcs.planning import add_solver_arguments, config_from, plan_or_solve
from missions.branches import branch_plans
from missions.errors import NetError
from missions.model import Mission
from missions.net.analysis import InvariantCheck, invariant_check
from missions.net.build import build_net
from missions.net.hierarchy import (
    TeamPlan,
    format_team_plan,
    hierarchy_text,
    organisations,
    team_plan,
    to_dict,
)
from missions.net.petri import PlanNet
from missions.net.shape import plan_shape
from missions.schedule import Schedule


def add_plan_arguments(p: argparse.ArgumentParser) -> None:
    """FILE, the solver flags and --plan, shared by hierarchy, project and export."""
    p.add_argument("file", help="mission.yaml")
    p.add_argument("--plan", metavar="PLAN.json", help="use this saved plan (gcs plan --json) instead of solving")
    add_solver_arguments(p)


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


def add_arguments(p: argparse.ArgumentParser) -> None:
    add_plan_arguments(p)
    p.add_argument("--json", action="store_true", help="print the team plan as JSON")


def run(args: argparse.Namespace) -> int:
    mission, schedule = load_plan(args)
    net = plan_net(args, mission, schedule)
    plan = team_plan(net)
    check = invariant_check(net)
    if args.json:
        print(json.dumps(report(plan, check.problems, check), indent=2))
    else:
        print(format_report(plan, check.problems, check))
    return 1 if check.problems else 0


def report(plan: TeamPlan, problems: tuple[str, ...] = (), check: InvariantCheck | None = None) -> dict[str, Any]:
    """The JSON document of `gcs hierarchy --json`."""
    changes = []
    last = None
    for o in organisations(plan):
        text = hierarchy_text(o.hierarchy)
        if text != last:
            changes.append(
                {
                    "time": o.time,
                    "transition": o.transition,
                    "hierarchy": text,
                    "edges": sorted([a, b] for a, b in o.hierarchy.edges()),
                }
            )
            last = text
    return {
        "mission": plan.net.mission,
        "net": {"places": len(plan.net.places), "transitions": len(plan.net.transitions)},
        "subteams": {k: sorted(v) for k, v in sorted(plan.subteams.items())},
        "blocks": [plan.reduction.names[b] for b in plan.reduction.blocks],
        "choices": {e: list(ps) for e, ps in sorted(plan.net.choices.items())},
        "invariant_problems": list(problems),
        "reachability": None if check is None else {"markings": check.markings, "complete": check.complete},
        "shape": asdict(plan_shape(plan)),
        "tree": to_dict(plan),
        "organisation": changes,
    }


def format_report(plan: TeamPlan, problems: tuple[str, ...] = (), check: InvariantCheck | None = None) -> str:
    """The text of `gcs hierarchy`: the tree, the subteams and the organisation whenever it changes."""
    red = plan.reduction
    lines = [
        f"hierarchical team plan of {plan.net.mission}: {len(plan.net.places)} places, "
        f"{len(plan.net.transitions)} transitions, {len(red.steps)} reductions, {len(plan.levels())} levels",
        f"shape: {plan_shape(plan).text()}",
    ]
    if check is not None:
        lines.append(check.text())
    lines.append("")
    lines.append(format_team_plan(plan))
    lines += ["", "subteams (composite agents):"]
    for name, members in sorted(plan.subteams.items(), key=lambda kv: (len(kv[0]), kv[0])):
        lines.append(f"  {name:<5} {{{', '.join(sorted(members))}}}")
    lines += ["", "organisation (agenticity hierarchy) when it changes:"]
    last = None
    for o in organisations(plan):
        text = hierarchy_text(o.hierarchy)
        if text != last:
            lines.append(f"  {o.time:>8g} s  {o.transition or 'start':<6} {text}")
            last = text
    if plan.net.choices:
        lines += ["", "predicted events (choice branches, main course replayed above):"]
        lines += [f"  {e}: chosen at {', '.join(ps)}" for e, ps in sorted(plan.net.choices.items())]
    if red.blocks:
        lines += ["", "irreducible parts (abbreviated as blocks):"]
        lines += [f"  {b} = {red.names[b]}" for b in red.blocks]
    if problems:
        lines += ["", "INVARIANT PROBLEMS:"] + [f"  {p}" for p in problems]
    return "\n".join(lines)
