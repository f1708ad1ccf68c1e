"""Show one agent's projected plan, level by level: a vehicle (e.g. `a`) or a subteam (e.g. `AA`).

At each level of the hierarchical team plan, the places where the agent or one of its ancestors
takes part, with the subteams it runs alongside and the composite agent through which it does.
"""

from __future__ import annotations

import argparse
from typing import TYPE_CHECKING

from gcs.arguments import add_plan_arguments

if TYPE_CHECKING:
    from missions.model import Mission
    from missions.net.hierarchy import TeamPlan
    from missions.net.projection import AgentPlan
    from missions.schedule import Schedule


def add_arguments(p: argparse.ArgumentParser) -> None:
    add_plan_arguments(p)
    p.add_argument("--agent", required=True, metavar="NAME", help="a vehicle or a subteam name (A, AA, AB, …)")


def run(args: argparse.Namespace) -> int:
    from gcs.planning import load_plan, plan_net
    from missions.net.hierarchy import team_plan
    from missions.net.projection import project

    mission, schedule = load_plan(args)
    plan = team_plan(plan_net(args, mission, schedule))
    print("\n\n".join(sections(mission, schedule, plan, project(plan, args.agent))))
    return 0


def sections(mission: Mission, schedule: Schedule, plan: TeamPlan, agent_plan: AgentPlan) -> list[str]:
    """The blocks of text `gcs project` prints, in order: the projection, then a vehicle's MAVLink items."""
    from gcs.itemtable import format_items
    from missions.net.projection import format_agent_plan
    from vehicles.from_plan import items_for

    out = [format_agent_plan(agent_plan, tasks=True)]
    name = agent_plan.agent
    if name in mission.vehicles:
        v = mission.vehicles[name]
        items = items_for(plan.net, mission, schedule, name)
        out.append(
            f"MAVLink mission items of {name} ({v.kind}, sysid {v.sysid}, {len(items)} items):\n" + format_items(items)
        )
    return out
