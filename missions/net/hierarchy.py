"""The hierarchical team plan (the reductions traced back) and the agenticity hierarchy per marking.

The team plan is a tree: the root is the place the net reduced to, each reduced place expands
into the subnet of the places it abbreviated, the leaves are the places of the plan net. Each
node carries its subteam: the composite agent doing it. Subteams are named as in the paper: the
whole team is `A`, the distinct subteams under `A` are `AA`, `AB`, …, a child doing the same as its
parent keeps its name, and a single vehicle is named by itself.
"""

from __future__ import annotations

import itertools
import string
from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from typing import Any

import networkx as nx

from missions.errors import NetError
from missions.net import ids
from missions.net.petri import Marking, PlanNet, replay
from missions.net.reduce import ReductionResult, reduce_net


@dataclass(frozen=True, kw_only=True)
class PlanNode:
    """A place of the hierarchical team plan: a leaf (a plan-net place) or a reduced place."""

    id: str
    name: str  # the algebraic name (a leaf's is its place id without `p:`)
    rule: str | None  # None for a leaf
    kind: str  # a leaf's place kind, or "reduced"
    agents: frozenset[str]
    subteam: str
    start: float
    end: float
    depth: int
    task: str | None = None
    label: str = ""
    transitions: tuple[str, ...] = ()  # the subnet's inner transitions (absorbed by the reductions)


@dataclass(frozen=True, kw_only=True)
class TeamPlan:
    """The hierarchical team plan: a tree of PlanNode (attribute `info`), and its subteams."""

    net: PlanNet
    tree: nx.DiGraph
    root: str
    subteams: Mapping[str, frozenset[str]]  # composite agent name -> its vehicles
    reduction: ReductionResult

    def node(self, nid: str) -> PlanNode:
        try:
            return self.tree.nodes[nid]["info"]
        except KeyError:
            raise NetError(f"no place {nid!r} in the team plan") from None

    def children(self, nid: str) -> tuple[str, ...]:
        """A node's subnet places, in time order."""
        return tuple(sorted(self.tree.successors(nid), key=lambda c: _order(self.node(c))))

    def parent(self, nid: str) -> str | None:
        ps = list(self.tree.predecessors(nid))
        return ps[0] if ps else None

    def leaves(self) -> tuple[str, ...]:
        return tuple(n for n in self.walk() if not self.tree.out_degree(n))

    def walk(self, nid: str | None = None) -> Iterator[str]:
        """Depth-first, children in time order."""
        nid = self.root if nid is None else nid
        yield nid
        for c in self.children(nid):
            yield from self.walk(c)

    def levels(self) -> tuple[tuple[str, ...], ...]:
        """Node ids by depth: level 0 is the root."""
        out: list[list[str]] = []
        for n in self.walk():
            d = self.node(n).depth
            while len(out) <= d:
                out.append([])
            out[d].append(n)
        return tuple(tuple(sorted(level, key=lambda n: _order(self.node(n)))) for level in out)

    def ancestors(self, nid: str) -> tuple[str, ...]:
        """From the root down to nid's parent."""
        out = []
        p = self.parent(nid)
        while p is not None:
            out.append(p)
            p = self.parent(p)
        return tuple(reversed(out))

    def tasks_under(self, nid: str) -> tuple[str, ...]:
        """The tasks among a node's leaves, in time order."""
        leaves = sorted((n for n in self.walk(nid) if not self.tree.out_degree(n)), key=lambda n: _order(self.node(n)))
        return tuple(dict.fromkeys(t for n in leaves if (t := self.node(n).task)))

    def leaf_of(self, place: str) -> str:
        if place not in self.tree or self.tree.out_degree(place):
            raise NetError(f"{place} is not a leaf place of the team plan")
        return place


def _order(n: PlanNode) -> tuple:
    return (n.start, n.end, sorted(n.agents), n.id)


def team_plan(net: PlanNet, reduction: ReductionResult | None = None) -> TeamPlan:
    """Reduce the net (unless given its reduction) and unfold the reductions into the team plan."""
    red = reduction or reduce_net(net)
    by_place = red.by_place()

    def children(rid: str) -> list[str]:
        r = by_place[rid]
        out: list[str] = []
        for c in r.children:
            # associative rules were flattened in the names; the tree follows the names
            if c in by_place and by_place[c].rule == r.rule and r.rule in ("seq", "par", "alt"):
                out += children(c)
            else:
                out.append(c)
        return out

    def absorbed(rid: str) -> list[str]:
        r = by_place[rid]
        out = list(r.absorbed)
        for c in r.children:
            if c in by_place and by_place[c].rule == r.rule and r.rule in ("seq", "par", "alt"):
                out += absorbed(c)
        return out

    g: nx.DiGraph[str] = nx.DiGraph()
    spans: dict[str, tuple[float, float, frozenset[str]]] = {}

    def build(nid: str, depth: int) -> tuple[float, float, frozenset[str]]:
        if nid not in by_place:
            info = net.place(nid)
            spans[nid] = (info.start, info.end, info.agents)
            g.add_node(nid, depth=depth)
            return spans[nid]
        g.add_node(nid, depth=depth)
        parts = [build(c, depth + 1) for c in children(nid)]
        for c in children(nid):
            g.add_edge(nid, c)
        spans[nid] = (min(p[0] for p in parts), max(p[1] for p in parts), frozenset().union(*(p[2] for p in parts)))
        return spans[nid]

    build(red.root, 0)
    subteam_of, subteams = _name_subteams(g, red.root, spans)
    for nid in g.nodes:
        start, end, agents = spans[nid]
        if nid in by_place:
            r = by_place[nid]
            info = PlanNode(
                id=nid,
                name=red.names[nid],
                rule=r.rule,
                kind="reduced",
                agents=agents,
                subteam=subteam_of[nid],
                start=start,
                end=end,
                depth=g.nodes[nid]["depth"],
                transitions=tuple(sorted(absorbed(nid))),
            )
        else:
            p = net.place(nid)
            info = PlanNode(
                id=nid,
                name=ids.label(nid),
                rule=None,
                kind=p.kind,
                agents=agents,
                subteam=subteam_of[nid],
                start=start,
                end=end,
                depth=g.nodes[nid]["depth"],
                task=p.task,
                label=p.label,
            )
        g.nodes[nid]["info"] = info
    return TeamPlan(net=net, tree=nx.freeze(g), root=red.root, subteams=subteams, reduction=red)


def _name_subteams(
    g: nx.DiGraph, root: str, spans: Mapping[str, tuple[float, float, frozenset[str]]]
) -> tuple[dict[str, str], dict[str, frozenset[str]]]:
    subteam_of: dict[str, str] = {}
    subteams: dict[str, frozenset[str]] = {}
    named: dict[tuple[str, frozenset[str]], str] = {}
    count: dict[str, int] = {}

    def order(n: str) -> tuple:
        s, e, a = spans[n]
        return (s, e, sorted(a), n)

    def name(n: str, parent_team: str | None) -> None:
        agents = spans[n][2]
        if parent_team is None:
            team = "A" if len(agents) > 1 else next(iter(agents))
        elif agents == subteams.get(parent_team, frozenset({parent_team})):
            team = parent_team
        elif len(agents) == 1:
            team = next(iter(agents))
        else:
            key = (parent_team, agents)
            if key not in named:
                i = count.get(parent_team, 0)
                count[parent_team] = i + 1
                named[key] = parent_team + (string.ascii_uppercase[i] if i < 26 else f"[{i + 1}]")
            team = named[key]
        if len(agents) > 1:
            subteams[team] = agents
        subteam_of[n] = team
        for c in sorted(g.successors(n), key=order):
            name(c, team)

    name(root, None)
    return subteam_of, subteams


# --- agenticity hierarchy -------------------------------------------------------------------------


def agenticity_hierarchy(plan: TeamPlan, marking: Marking) -> nx.DiGraph:
    """The team's organisation at a marking: subteams (composite agents) over their members.

    Nodes have `kind` ("team" or "agent") and `members`; edges go from a subteam to each agent,
    elementary or composite, directly under it. A vehicle in two active subteams has two parents.
    """
    h: nx.DiGraph[str] = nx.DiGraph()
    for place, colours in sorted(marking.items()):
        if not colours:
            continue
        leaf = plan.leaf_of(place)
        chain: list[str] = []
        for nid in (*plan.ancestors(leaf), leaf):
            team = plan.node(nid).subteam
            if not chain or chain[-1] != team:
                chain.append(team)
        members = set(colours) | plan.net.place(place).side
        for team in chain:
            _add(h, plan, team)
        for a, b in itertools.pairwise(chain):
            h.add_edge(a, b)
        for v in members:
            _add(h, plan, v)
            if v != chain[-1]:
                h.add_edge(chain[-1], v)
        h.nodes[chain[-1]].setdefault("places", set()).add(place)
    return h


def _add(h: nx.DiGraph, plan: TeamPlan, name: str) -> None:
    if name not in h:
        members = plan.subteams.get(name)
        h.add_node(name, kind="team" if members else "agent", members=members or frozenset({name}))


def agenticity(h: nx.DiGraph, agent: str, subteam: str) -> int:
    """The agenticity of `agent` with regard to `subteam`: its depth under it (0 for the subteam itself)."""
    try:
        return int(nx.shortest_path_length(h, subteam, agent))  # unweighted: a count of edges
    except (nx.NetworkXNoPath, nx.NodeNotFound):
        raise NetError(f"{agent} is not under {subteam} in this organisation") from None


@dataclass(frozen=True, kw_only=True)
class Organisation:
    time: float
    transition: str | None
    hierarchy: nx.DiGraph


def organisations(plan: TeamPlan, *, branch: str | None = None) -> tuple[Organisation, ...]:
    """The agenticity hierarchy after each firing of a time-ordered replay (the initial one first)."""
    return tuple(
        Organisation(time=s.time, transition=s.transition, hierarchy=agenticity_hierarchy(plan, s.marking))
        for s in replay(plan.net, branch=branch)
    )


def hierarchy_text(h: nx.DiGraph) -> str:
    """A compact rendering of an agenticity hierarchy: A[AA[a, b], AB[c, d]]."""
    roots = sorted(n for n in h if not h.in_degree(n))

    def show(n: str) -> str:
        kids = sorted(h.successors(n))
        return f"{n}[{', '.join(show(k) for k in kids)}]" if kids else n

    return ", ".join(show(r) for r in roots)


# --- presentation -------------------------------------------------------------------------------


def to_dict(plan: TeamPlan, nid: str | None = None) -> dict[str, Any]:
    """The team plan as nested JSON-ready dicts."""
    nid = plan.root if nid is None else nid
    n = plan.node(nid)
    d: dict[str, Any] = {
        "id": n.id,
        "name": n.name,
        "rule": n.rule,
        "kind": n.kind,
        "subteam": n.subteam,
        "agents": sorted(n.agents),
        "start": n.start,
        "end": n.end,
        "depth": n.depth,
    }
    if n.task:
        d["task"] = n.task
    if n.rule:
        d["transitions"] = list(n.transitions)
        d["children"] = [to_dict(plan, c) for c in plan.children(nid)]
    return d


RULE_WORDS = {
    "seq": "sequence",
    "par": "parallel",
    "alt": "choice",
    "arr": "arrival",
    "wdr": "withdrawal",
    "xfer": "transfer",
    "block": "BLOCK (irreducible)",
}


def format_team_plan(plan: TeamPlan, *, width: int = 72) -> str:
    """The tree as text: each node's subteam, what it is, its time span and its name."""
    lines: list[str] = []

    def line(nid: str, prefix: str, last: bool, top: bool) -> None:
        n = plan.node(nid)
        branch = "" if top else ("└─ " if last else "├─ ")
        if n.rule:
            what = RULE_WORDS[n.rule]
            name = n.name if len(n.name) <= width else n.name[: width - 1] + "…"
            text = f"{n.subteam:<4} {what:<28} {_span(n):<14} {n.id} = {name}"
        else:
            who = ",".join(sorted(n.agents))
            text = f"{n.subteam:<4} {n.label or n.name:<28} {_span(n):<14} {n.name} [{who}]"
        lines.append(prefix + branch + text)
        kids = plan.children(nid)
        for i, c in enumerate(kids):
            line(c, prefix + ("" if top else ("   " if last else "│  ")), i == len(kids) - 1, False)

    line(plan.root, "", True, True)
    return "\n".join(lines)


def _span(n: PlanNode) -> str:
    return f"{n.start:g}–{n.end:g} s"
