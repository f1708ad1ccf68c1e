"""The shape of a team plan: how deep and how local it is, which bounds the scope of a local repair."""

from __future__ import annotations

from dataclasses import dataclass

from missions.net import ids
from missions.net.hierarchy import TeamPlan


@dataclass(frozen=True, kw_only=True)
class PlanShape:
    """How deep and how local a team plan is: what bounds the scope of a local repair."""

    depth: int  # the deepest level (the root is level 0)
    largest: str  # the node with the most children
    largest_children: int
    largest_vehicles: int
    team_node: str  # among nodes of two vehicles or more, the one with the most children
    team_children: int
    team_vehicles: int
    most_direct_tasks: int  # the most task places directly under one node
    tasks: int
    fleet: int
    small_share: float  # places whose parent's subteam has at most a third of the fleet

    def text(self) -> str:
        return (
            f"depth {self.depth}, largest node {self.largest} ({self.largest_children} children, "
            f"{self.largest_vehicles} of {self.fleet} vehicles), largest subteam node {self.team_node} "
            f"({self.team_children} children, {self.team_vehicles} vehicles), at most {self.most_direct_tasks} of "
            f"{self.tasks} tasks directly under one node, {100 * self.small_share:.0f} % of places under "
            f"subteams of ≤ ⅓ of the fleet"
        )


def plan_shape(plan: TeamPlan) -> PlanShape:
    """Depth, the largest node, and the share of places whose own subteam is small."""
    g = plan.tree
    inner = [n for n in g.nodes if g.out_degree(n)] or [plan.root]
    largest = max(inner, key=lambda n: (g.out_degree(n), len(plan.node(n).agents), n))
    teams = [n for n in inner if len(plan.node(n).agents) > 1] or [largest]
    team = max(teams, key=lambda n: (g.out_degree(n), len(plan.node(n).agents), n))
    fleet = len(plan.node(plan.root).agents)
    leaves = plan.leaves()
    small = [n for n in leaves if (p := plan.parent(n)) is not None and 3 * len(plan.node(p).agents) <= fleet]

    def direct(n: str) -> int:
        return sum(1 for c in g.successors(n) if not g.out_degree(c) and plan.node(c).task)

    return PlanShape(
        depth=len(plan.levels()) - 1,
        largest=largest,
        largest_children=g.out_degree(largest),
        largest_vehicles=len(plan.node(largest).agents),
        team_node=team,
        team_children=g.out_degree(team),
        team_vehicles=len(plan.node(team).agents),
        most_direct_tasks=max(map(direct, inner)),
        tasks=sum(1 for n in leaves if (t := plan.node(n).task) and n == ids.place(t)),
        fleet=fleet,
        small_share=len(small) / len(leaves) if leaves else 0.0,
    )
