"""Projection of the hierarchical team plan onto one agent (paper, example 2).

The plan of agent x, elementary (a vehicle) or composite (a subteam such as `AA`), is at each level
of the team plan the places where x or one of its ancestors takes part; each comes with the
subteams it runs alongside at that level and the composite agent through which x deals with them.
"""

from __future__ import annotations

from dataclasses import dataclass

from missions.errors import NetError
from missions.net import ids
from missions.net.hierarchy import RULE_WORDS, PlanNode, TeamPlan


@dataclass(frozen=True, kw_only=True)
class Interaction:
    """x deals with `subteam` (busy in `place`) through `via`, the composite agent standing for x there."""

    subteam: str
    place: str
    via: str


@dataclass(frozen=True, kw_only=True)
class ProjectedPlace:
    node: PlanNode
    own: bool  # x itself takes part (a leaf it is in, or x's own subteam), not only an ancestor of it
    partners: tuple[str, ...]  # the other agents of this place
    interactions: tuple[Interaction, ...]


@dataclass(frozen=True, kw_only=True)
class AgentPlan:
    """The projected plan of one agent, level by level (level 0: the whole team's place)."""

    agent: str
    members: frozenset[str]
    composite: bool
    levels: tuple[tuple[ProjectedPlace, ...], ...]
    tasks: dict[str, tuple[str, ...]]  # reduced place -> the tasks under it, in time order

    def leaves(self) -> tuple[str, ...]:
        """The plan-net places of the projection: the activities the agent takes part in."""
        return tuple(p.node.id for level in self.levels for p in level if p.node.rule is None)


def project(plan: TeamPlan, agent: str) -> AgentPlan:
    """The plan of `agent`: a vehicle of the net or a subteam name of the team plan."""
    if agent in plan.net.colours:
        members, composite = frozenset({agent}), False
        keep = {n for n in plan.walk() if agent in plan.node(n).agents}
    elif agent in plan.subteams:
        members, composite = plan.subteams[agent], True
        keep = set()
        for nid in (n for n in plan.walk() if plan.node(n).subteam == agent):
            keep |= {nid, *plan.ancestors(nid), *plan.walk(nid)}
    else:
        known = ", ".join([*plan.net.colours, *sorted(plan.subteams)])
        raise NetError(f"no agent {agent!r} in this plan (vehicles and subteams: {known})")
    levels = []
    for level in plan.levels():
        row = []
        for nid in level:
            if nid not in keep:
                continue
            n = plan.node(nid)
            own = n.subteam == agent or (not composite and n.rule is None)
            row.append(
                ProjectedPlace(
                    node=n, own=own, partners=tuple(sorted(n.agents - members)), interactions=_interactions(plan, nid)
                )
            )
        if row:
            levels.append(tuple(row))
    tasks = {p.node.id: plan.tasks_under(p.node.id) for level in levels for p in level if p.node.rule}
    return AgentPlan(agent=agent, members=members, composite=composite, levels=tuple(levels), tasks=tasks)


def _interactions(plan: TeamPlan, nid: str) -> tuple[Interaction, ...]:
    """Sibling places running alongside nid in its parent's subnet, with another subteam."""
    parent = plan.parent(nid)
    if parent is None:
        return ()
    n = plan.node(nid)
    out = []
    for s in plan.children(parent):
        if s == nid:
            continue
        o = plan.node(s)
        if o.start < n.end and n.start < o.end and o.subteam != n.subteam:
            out.append(Interaction(subteam=o.subteam, place=s, via=n.subteam))
    return tuple(out)


def format_agent_plan(ap: AgentPlan, *, tasks: bool = False) -> str:
    """The projection as text, one block per level; `tasks` lists the tasks under each composite place."""
    kind = f"subteam {{{', '.join(sorted(ap.members))}}}" if ap.composite else "vehicle"
    # `*` marks the agent's own activities; the others are the composite activities above them
    lines = [f"plan of {ap.agent} ({kind}), {len(ap.levels)} levels"]
    for depth, level in enumerate(ap.levels):
        lines.append(f"level {depth}:")
        for p in level:
            n = p.node
            what = RULE_WORDS[n.rule] if n.rule else (n.label or n.name)
            mark = "*" if p.own else " "
            span = f"{n.start:g}–{n.end:g} s"
            text = f"  {mark} {n.subteam:<4} {what:<28} {span:<14} {n.id if n.rule else n.name}"
            if p.partners:
                text += f"  with {','.join(p.partners)}"
            if tasks and ap.tasks.get(n.id):
                text += f"  [{', '.join(ap.tasks[n.id])}]"
            lines.append(text)
            for i in p.interactions:
                lines.append(f"        alongside {i.subteam} ({plan_label(i.place)}) through {i.via}")
    return "\n".join(lines)


def plan_label(place: str) -> str:
    return ids.label(place)
