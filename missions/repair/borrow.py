"""Borrowing: the vehicles of other subteams nearest to a scope that offer what it needs, and their own subteams."""

from __future__ import annotations

import math

from missions.net.hierarchy import TeamPlan
from missions.repair.failure import Context, node_scope
from missions.repair.subproblem import locate


def lender_team(
    ctx: Context, team: TeamPlan, nid: str, v: str, everyone: frozenset[str]
) -> tuple[frozenset[str], frozenset[str]]:
    """The smallest subtree beside nid's branch that holds vehicle v: its unfinished tasks and vehicles."""
    path = {*team.ancestors(nid), nid}
    for a in reversed(team.ancestors(nid)):
        for c in team.children(a):
            if c not in path and v in team.node(c).agents:
                return node_scope(ctx, team, c, everyone)
    return frozenset(), frozenset({v})


def nearest_lenders(ctx: Context, scope: frozenset[str], others: frozenset[str], n: int) -> frozenset[str]:
    """Up to n vehicles of other subteams nearest to the scope's tasks, each offering a service one needs."""
    if n <= 0 or not scope:
        return frozenset()
    m = ctx.repaired
    needed = {s for t in scope for r in m.tasks[t].recipes for s in r.needs}
    sites = [m.map.points[at] for t in scope if (at := m.tasks[t].at) is not None and at in m.map.points]
    ranked = []
    for v in sorted(others):
        if not needed & {s for s, u in m.vehicles[v].services.items() if u}:
            continue
        where = locate(
            ctx.mission, ctx.schedule, v, ctx.state.now, at_point=ctx.state.at_point, positions=ctx.state.positions
        )
        xy = m.map.points[where.point] if where.point is not None else where.xy
        assert xy is not None  # a vehicle not at a named point is located by its position
        ranked.append((min((math.dist(xy, p) for p in sites), default=0.0), v))
    return frozenset(v for _, v in sorted(ranked)[:n])
