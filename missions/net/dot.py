"""Graphviz DOT text of the plan net, of the hierarchical team plan and of an agenticity hierarchy."""

from __future__ import annotations

import networkx as nx

from missions.net.hierarchy import RULE_WORDS, TeamPlan
from missions.net.petri import PlanNet


def _q(s: str) -> str:
    """A DOT double-quoted string."""
    return '"' + s.replace("\\", "\\\\").replace('"', '\\"').replace("\n", "\\n") + '"'


def net_dot(net: PlanNet) -> str:
    """The plan net left to right: places as circles (tokens as their vehicles), transitions as bars."""
    lines = [
        f"digraph {_q('plan net ' + net.mission)} {{",
        "  rankdir=LR;",
        '  node [fontname="Helvetica", fontsize=10]; edge [fontname="Helvetica", fontsize=9];',
    ]
    for p in net.places:
        info = net.place(p)
        tokens = net.initial.get(p, frozenset())
        label = f"{info.label or p}\n{info.start:g}–{info.end:g} s"
        if tokens:
            label += "\n● " + " ".join(sorted(tokens))
        style = {"task": "filled", "transit": "dashed", "start": "bold", "end": "bold"}.get(info.kind, "solid")
        fill = ', fillcolor="#dbe9f6"' if info.kind == "task" else ""
        extra = f", color={'orange' if info.branch else 'black'}"
        lines.append(f"  {_q(p)} [shape=ellipse, style={style}{fill}{extra}, label={_q(label)}, tooltip={_q(p)}];")
    for t in net.transitions:
        tinfo = net.transition(t)
        label = f"{t} @{tinfo.time:g}"
        colour = "orange" if tinfo.branch else "black"
        lines.append(
            f"  {_q(t)} [shape=box, style=filled, fillcolor={colour}, fontcolor=white, height=0.2, label={_q(label)}];"
        )
    for src, dst, data in sorted(net.graph.edges(data=True)):
        lines.append(f"  {_q(src)} -> {_q(dst)} [label={_q(','.join(sorted(data['colours'])))}];")
    lines.append("}")
    return "\n".join(lines) + "\n"


def hierarchy_dot(plan: TeamPlan) -> str:
    """The hierarchical team plan top-down: each node with its subteam, rule or activity and time span."""
    lines = [
        f"digraph {_q('team plan ' + plan.net.mission)} {{",
        "  rankdir=TB;",
        '  node [fontname="Helvetica", fontsize=10, shape=box, style=rounded];',
    ]
    for nid in plan.walk():
        n = plan.node(nid)
        what = RULE_WORDS[n.rule] if n.rule else (n.label or n.name)
        label = f"{n.subteam}: {what}\n{n.start:g}–{n.end:g} s"
        if n.rule is None:
            label += f"\n{n.name}"
        style = "rounded,filled" if n.rule is None else "rounded"
        colour = ", color=red, penwidth=2" if n.rule == "block" else ""
        lines.append(
            f'  {_q(nid)} [label={_q(label)}, style={_q(style)}, fillcolor="#eef5e9"{colour}, tooltip={_q(n.name)}];'
        )
    for a, b in sorted(plan.tree.edges()):
        lines.append(f"  {_q(a)} -> {_q(b)};")
    lines.append("}")
    return "\n".join(lines) + "\n"


def agenticity_dot(h: nx.DiGraph, *, title: str = "agenticity") -> str:
    """An agenticity hierarchy: subteams as boxes over their members, vehicles as ellipses."""
    lines = [f"digraph {_q(title)} {{", "  rankdir=TB;", '  node [fontname="Helvetica", fontsize=10];']
    for n, d in sorted(h.nodes(data=True)):
        shape = "box" if d.get("kind") == "team" else "ellipse"
        lines.append(f"  {_q(n)} [shape={shape}];")
    for a, b in sorted(h.edges()):
        lines.append(f"  {_q(a)} -> {_q(b)};")
    lines.append("}")
    return "\n".join(lines) + "\n"
