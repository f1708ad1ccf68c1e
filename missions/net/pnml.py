"""PNML export (ISO/IEC 15909-2, PNML 2009 grammar) of the plan net as a place/transition net.

The P/T view counts tokens: a place's initial marking is the number of vehicles in it, an arc's
inscription the number of vehicles flowing along it. Colours (which vehicles), guards, times,
kinds and tasks ride along in `<toolspecific tool="elaia-gcs">` elements, which PNML readers keep
or ignore. Positions lay time along x and each vehicle on its own lane along y.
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
    pos = _layout(net)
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
        info = net.transition(t)
        el = ET.SubElement(page, q("transition"), id=ids[t])
        _text(el, "name", f"{t} @{info.time:g}s")
        _position(el, pos[t])
        ts = _tool(el)
        attrs = {"ref": t, "time": f"{info.time:g}", "guard": " ".join(sorted(info.agents))}
        if info.branch:
            attrs["branch"] = info.branch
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
    attrs = {"ref": pid, "kind": info.kind, "start": f"{info.start:g}", "end": f"{info.end:g}",
             "agents": " ".join(sorted(info.agents))}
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


def _layout(net: PlanNet) -> dict[str, tuple[float, float]]:
    """x from time (ordinal, so short activities stay readable), y from the lowest vehicle lane."""
    lanes = {c: i for i, c in enumerate(net.colours)}
    times = sorted({net.transition(t).time for t in net.transitions} | {0.0})
    col = {t: i for i, t in enumerate(times)}
    pos: dict[str, tuple[float, float]] = {}
    for t in net.transitions:
        info = net.transition(t)
        pos[t] = (120 + 160 * col[info.time], 60 + 90 * min(lanes[c] for c in info.agents))
    for p in net.places:
        info = net.place(p)
        lane = min(lanes[c] for c in info.tokens) if info.tokens else 0
        x = 40 + 160 * col.get(info.start, 0) + 80
        pos[p] = (x, 60 + 90 * lane + (30 if info.branch else 0))
    return pos
