"""Show the hierarchical team plan of a mission: subteams, levels, time spans and the organisation over time.

The mission is solved (or its saved plan JSON read with --plan), turned into the plan net,
reduced with the paper's six rules, and unfolded into the tree of subnets.
"""

from __future__ import annotations

import argparse
import json
from typing import TYPE_CHECKING, Any

from gcs.arguments import add_plan_arguments

if TYPE_CHECKING:
    from missions.net.analysis import InvariantCheck
    from missions.net.hierarchy import TeamPlan


def add_arguments(p: argparse.ArgumentParser) -> None:
    add_plan_arguments(p)
    p.add_argument("--json", action="store_true", help="print the team plan as JSON")


def run(args: argparse.Namespace) -> int:
    from gcs.planning import load_plan, plan_net
    from missions.net.analysis import invariant_check
    from missions.net.hierarchy import team_plan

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
    from dataclasses import asdict

    from missions.net.hierarchy import hierarchy_text, organisations, to_dict
    from missions.net.shape import plan_shape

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
    from missions.net.hierarchy import format_team_plan, hierarchy_text, organisations
    from missions.net.shape import plan_shape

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
