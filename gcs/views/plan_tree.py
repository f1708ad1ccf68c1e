"""The team plan as a plain tree for display: from the hierarchical team plan, or tasks grouped by subteam."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

from missions.model import Mission
from missions.net.hierarchy import RULE_WORDS, TeamPlan
from missions.net.projection import format_agent_plan, project
from missions.schedule import Schedule


@dataclass(frozen=True, kw_only=True)
class TreeNode:
    """One node as the console and the SVG show it; `agent` is whose projection it has."""

    id: str
    label: str
    subteam: str
    agents: frozenset[str]
    start: float
    end: float
    children: tuple[TreeNode, ...] = ()
    active: bool = False  # a vehicle's token is in it (or in a place under it)
    detail: str = ""  # shown when no projection can be computed

    def walk(self):
        yield self
        for c in self.children:
            yield from c.walk()


def span(start: float, end: float) -> str:
    return f"{start:g}–{end:g} s"


def from_team_plan(tp: TeamPlan, marking: Mapping[str, frozenset[str]] | None = None) -> TreeNode:
    """The hierarchical team plan, with the places holding tokens (and their ancestors) active."""
    marked = {p for p, colours in (marking or {}).items() if colours}

    def build(nid: str) -> TreeNode:
        n = tp.node(nid)
        kids = tuple(build(c) for c in tp.children(nid))
        what = RULE_WORDS.get(n.rule, n.rule) if n.rule else (n.label or n.name)
        who = "" if n.rule else f" [{','.join(sorted(n.agents))}]"
        return TreeNode(
            id=nid,
            label=f"{n.subteam} {what}{who}",
            subteam=n.subteam,
            agents=n.agents,
            start=n.start,
            end=n.end,
            children=kids,
            active=nid in marked or any(k.active for k in kids),
            detail=f"{nid} = {_clip(n.name, 72)}" if n.rule else n.name,
        )

    return build(tp.root)


def _clip(text: str, n: int) -> str:
    return text if len(text) <= n else text[: n - 1] + "…"


def from_schedule(mission: Mission, schedule: Schedule) -> TreeNode:
    """Without a team plan: the whole team over one node per subteam (set of vehicles), over its tasks."""
    groups: dict[frozenset[str], list] = {}
    for t in sorted(schedule.tasks, key=lambda t: (t.start, t.task)):
        groups.setdefault(frozenset(t.agents), []).append(t)
    everyone = frozenset(mission.vehicles) | frozenset(schedule.agents())
    kids = []
    for agents, tasks in sorted(groups.items(), key=lambda kv: (kv[1][0].start, sorted(kv[0]))):
        who = ",".join(sorted(agents))
        leaves = tuple(
            TreeNode(
                id=f"task:{t.task}",
                label=f"{t.task} ({t.recipe})",
                subteam=who,
                agents=agents,
                start=t.start,
                end=t.end,
                detail=_task_detail(t),
            )
            for t in tasks
        )
        kids.append(
            TreeNode(
                id=f"team:{who}",
                label=f"{{{who}}}",
                subteam=who,
                agents=agents,
                start=min(t.start for t in tasks),
                end=max(t.end for t in tasks),
                children=leaves,
                detail=f"subteam {{{who}}}: " + ", ".join(t.task for t in tasks),
            )
        )
    return TreeNode(
        id="team",
        label=f"team {{{','.join(sorted(everyone))}}}",
        subteam="team",
        agents=everyone,
        start=0.0,
        end=schedule.makespan,
        children=tuple(kids),
        detail=f"{schedule.status}, objective {schedule.objective:g}",
    )


def _task_detail(t) -> str:
    lines = [f"{t.task}: recipe {t.recipe}, {span(t.start, t.end)}, at {t.at or '-'}"]
    for v, units in sorted(t.agents.items()):
        lines.append(f"  {v}: " + ", ".join(f"{s}×{n}" for s, n in sorted(units.items())))
    return "\n".join(lines)


def projection_text(tp: TeamPlan | None, node: TreeNode) -> str:
    """What the selected node's subteam (or vehicle) has to do: its projection of the team plan."""
    head = f"{node.label}  {span(node.start, node.end)}"
    if tp is None or node.subteam not in (*tp.net.colours, *tp.subteams):
        return f"{head}\n{node.detail}"
    return f"{head}\n{node.detail}\n\n{format_agent_plan(project(tp, node.subteam))}"
