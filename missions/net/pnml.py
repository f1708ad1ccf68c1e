"""PNML export (ISO/IEC 15909-2, PNML 2009 grammar) of the plan net as a place/transition net.

The P/T view counts tokens: a place's initial marking is the number of vehicles in it, an arc's
inscription the number of vehicles flowing along it. Colours (which vehicles), guards, times,
kinds and tasks ride along in `<toolspecific tool="elaia-gcs">` elements, which PNML readers keep
or ignore. Positions lay time along x and each vehicle on its own lane along y (`layout`), no two nodes
on the same spot.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET

from missions.net.petri import PlaceInfo, PlanNet

PNML_NS = "http://www.pnml.org/version-2009/grammar/pnml"
PTNET = "http://www.pnml.org/version-2009/grammar/ptnet"
TOOL, TOOL_VERSION = "elaia-gcs", "1"


def to_pnml(net: PlanNet, *, name: str | None = None) -> str:
    """The net as a PNML document (UTF-8 text with an XML declaration)."""
    ET.register_namespace("", PNML_NS)
    q = _q
    root = ET.Element(q("pnml"))
    n = ET.SubElement(root, q("net"), id=_xml_id("net-" + (net.mission or "plan")), type=PTNET)
    _text(n, "name", name or (f"plan net of {net.mission}" if net.mission else "plan net"))
    page = ET.SubElement(n, q("page"), id="page0")
    pos = layout(net)
    ids = xml_ids(net)
    for p in net.places:
        info = net.place(p)
        el = ET.SubElement(page, q("place"), id=ids[p])
        _text(el, "name", info.label or p)
        _position(el, pos[p])
        tokens = net.initial.get(p, frozenset())
        if tokens:
            _text(el, "initialMarking", str(len(tokens)))
        ts = _tool(el)
        ET.SubElement(ts, q("place"), attrib=_place_attrs(p, info))
        if tokens:
            ET.SubElement(ts, q("tokens"), colours=" ".join(sorted(tokens)))
    for t in net.transitions:
        tinfo = net.transition(t)
        el = ET.SubElement(page, q("transition"), id=ids[t])
        _text(el, "name", f"{t} @{tinfo.time:g}s")
        _position(el, pos[t])
        ts = _tool(el)
        attrs = {"ref": t, "time": f"{tinfo.time:g}", "guard": " ".join(sorted(tinfo.agents))}
        if tinfo.branch:
            attrs["branch"] = tinfo.branch
        ET.SubElement(ts, q("transition"), attrib=attrs)
    for k, (src, dst, data) in enumerate(sorted(net.graph.edges(data=True)), start=1):
        el = ET.SubElement(page, q("arc"), id=f"arc.{k}", source=ids[src], target=ids[dst])
        _text(el, "inscription", str(len(data["colours"])))
        ET.SubElement(_tool(el), q("colours"), value=" ".join(sorted(data["colours"])))
    ET.indent(root)
    return '<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(root, encoding="unicode") + "\n"


def _q(tag: str) -> str:
    return f"{{{PNML_NS}}}{tag}"


def _text(parent: ET.Element, tag: str, value: str) -> None:
    ET.SubElement(ET.SubElement(parent, _q(tag)), _q("text")).text = value


def _tool(parent: ET.Element) -> ET.Element:
    return ET.SubElement(parent, _q("toolspecific"), tool=TOOL, version=TOOL_VERSION)


def _position(parent: ET.Element, xy: tuple[float, float]) -> None:
    g = ET.SubElement(parent, _q("graphics"))
    ET.SubElement(g, _q("position"), x=f"{xy[0]:.0f}", y=f"{xy[1]:.0f}")


def _place_attrs(pid: str, info: PlaceInfo) -> dict[str, str]:
    attrs = {
        "ref": pid,
        "kind": info.kind,
        "start": f"{info.start:g}",
        "end": f"{info.end:g}",
        "agents": " ".join(sorted(info.agents)),
    }
    for key in ("task", "recipe", "at", "branch"):
        value = getattr(info, key)
        if value:
            attrs[key] = value
    if info.side:
        attrs["side"] = " ".join(sorted(info.side))
    if info.path:
        attrs["path"] = " ".join(info.path)
    return attrs


def xml_ids(net: PlanNet) -> dict[str, str]:
    """Net node id -> PNML id (an XML ID: `p:stereo` becomes `p_stereo`), distinct for distinct nodes."""
    out: dict[str, str] = {}
    used: set[str] = set()
    for node in (*net.places, *net.transitions):
        base = _xml_id(node)
        cand, k = base, 1
        while cand in used:
            k += 1
            cand = f"{base}.{k}"
        used.add(cand)
        out[node] = cand
    return out


def _xml_id(node: str) -> str:
    out = "".join(c if c.isascii() and (c.isalnum() or c in "-_.") else "_" for c in node)
    return out if out[:1].isalpha() or out[:1] == "_" else "_" + out


DX, LANE, STEP = 100, 120, 36  # px between columns, between vehicle lanes, between nodes sharing a spot


def layout(net: PlanNet) -> dict[str, tuple[float, float]]:
    """Where each node is drawn: x by time, y by vehicle lane, no two nodes at the same place.

    Transitions sit in columns of their firing time (ordinal, so that short activities stay readable; a
    transition fired at the same time after another gets the next column); each place sits one column after
    the transition that fills it (before the one that empties it, for a start place). A node of one vehicle
    sits on its lane; a node of several, midway between their lanes. Nodes that would still share a spot
    (alternative branches, parallel activities of one subteam) are spread down in steps of STEP; the lanes
    are spaced so that they never reach the next lane.
    """
    lanes = {c: i for i, c in enumerate(net.colours)}
    g = net.graph
    transitions = net.transitions_topological
    # a transition following another at the same instant (through a zero-length place) gets a later slot
    sub: dict[str, int] = {}
    for t in transitions:
        time = net.transition(t).time
        before = [
            sub[u] + 1
            for p in g.predecessors(t)
            for u in g.predecessors(p)
            if u in sub and net.transition(u).time == time
        ]
        sub[t] = max(before, default=0)
    slots = sorted({(net.transition(t).time, sub[t]) for t in transitions})
    col = {t: 2 * slots.index((net.transition(t).time, sub[t])) + 1 for t in transitions}
    for p in net.places:
        ins, outs = [col[t] for t in g.predecessors(p)], [col[t] for t in g.successors(p)]
        col[p] = max(ins) + 1 if ins else (min(outs) - 1 if outs else 0)

    def lane_of(vehicles) -> float:
        idx = sorted(lanes[v] for v in vehicles if v in lanes)
        return (idx[0] + idx[-1]) / 2 if idx else 0.0

    spot: dict[str, tuple[int, float]] = {}
    for t in transitions:
        spot[t] = (col[t], lane_of(net.transition(t).agents))
    for p in net.places:
        info = net.place(p)
        spot[p] = (col[p], lane_of(info.tokens or info.agents))
    # the main course first, then the branches, each group in a stable order
    order = sorted(spot, key=lambda n: (spot[n], _branch(net, n) is not None, _branch(net, n) or "", n))
    crowd: dict[tuple[int, float], int] = {}
    shift: dict[str, int] = {}
    for n in order:
        k = crowd.get(spot[n], 0)
        crowd[spot[n]] = k + 1
        shift[n] = k
    lane_h = max(LANE, STEP * (max(crowd.values(), default=1) + 1))
    return {n: (40 + DX * c, 60 + lane_h * lane + STEP * shift[n]) for n, (c, lane) in spot.items()}


def _branch(net: PlanNet, node: str) -> str | None:
    info = net.place(node) if node in net.places else net.transition(node)
    return info.branch
