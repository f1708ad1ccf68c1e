"""PNML and DOT exports read back by independent readers (lxml, networkx, Graphviz when installed)."""

from __future__ import annotations

import shutil
import subprocess
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest
from lxml import etree

from missions.net.build import build_net
from missions.net.dot import agenticity_dot, hierarchy_dot, net_dot
from missions.net.hierarchy import organisations, team_plan
from missions.net.pnml import PNML_NS, PTNET, to_pnml
from missions.net.samples import paper_schedule, pattern_nets

REPO = Path(__file__).resolve().parents[2]
MINIMAL = REPO.parent / "shared" / "bench" / "pnml" / "minimal_ptnet.pnml"
NS = {"p": PNML_NS}


@pytest.fixture(scope="module")
def net(paper_mission):
    return build_net(paper_schedule(), paper_mission)


def test_pnml_is_a_ptnet_that_lxml_reads_back(net):
    doc = etree.fromstring(to_pnml(net).encode("utf-8"))
    assert doc.tag == f"{{{PNML_NS}}}pnml"
    (n,) = doc.findall("p:net", NS)
    assert n.get("type") == PTNET
    places = n.findall("p:page/p:place", NS)
    transitions = n.findall("p:page/p:transition", NS)
    arcs = n.findall("p:page/p:arc", NS)
    assert len(places) == len(net.places) and len(transitions) == len(net.transitions)
    assert len(arcs) == net.graph.number_of_edges()
    ids = [e.get("id") for e in doc.iter() if e.get("id") is not None]
    assert len(ids) == len(set(ids))  # XML IDs are unique
    node_ids = {e.get("id") for e in (*places, *transitions)}
    assert all(a.get("source") in node_ids and a.get("target") in node_ids for a in arcs)
    marked = {
        p.find("p:toolspecific/p:place", NS).get("ref"): int(p.findtext("p:initialMarking/p:text", namespaces=NS))
        for p in places
        if p.find("p:initialMarking", NS) is not None
    }
    assert marked == {p: 1 for p in net.initial}
    # colours and times ride in toolspecific annotations
    for t in transitions:
        ts = t.find("p:toolspecific", NS)
        assert ts.get("tool") == "elaia-gcs"
        inner = ts.find("p:transition", NS)
        assert net.transition(inner.get("ref")).time == float(inner.get("time"))
        assert set(inner.get("guard").split()) == net.transition(inner.get("ref")).agents
    weights = sorted(int(a.findtext("p:inscription/p:text", namespaces=NS)) for a in arcs)
    assert weights == sorted(len(d["colours"]) for _, _, d in net.graph.edges(data=True))


@pytest.mark.skipif(not MINIMAL.exists(), reason="shared/ bench files not beside the repo")
def test_pnml_matches_the_reference_file_shape(net):
    ref = ET.parse(MINIMAL).getroot()
    ours = ET.fromstring(to_pnml(net))
    assert ours.tag == ref.tag
    ref_net, our_net = ref.find(f"{{{PNML_NS}}}net"), ours.find(f"{{{PNML_NS}}}net")
    assert our_net.get("type") == ref_net.get("type")

    def shape(root):
        return {e.tag for e in root.iter() if "toolspecific" not in e.tag} - {
            f"{{{PNML_NS}}}{t}" for t in ("graphics", "position")
        }

    assert shape(ref) <= shape(ours) | {f"{{{PNML_NS}}}toolspecific"}


def test_pnml_of_every_pattern_reads_back_as_the_same_net():
    for name, n in pattern_nets().items():
        page = etree.fromstring(to_pnml(n).encode("utf-8")).find("p:net/p:page", NS)
        refs = {
            e.find("p:toolspecific/*", NS).get("ref"): e.get("id")
            for e in (*page.findall("p:place", NS), *page.findall("p:transition", NS))
        }
        assert set(refs) == set(n.places) | set(n.transitions), name
        arcs = {(a.get("source"), a.get("target")) for a in page.findall("p:arc", NS)}
        assert arcs == {(refs[u], refs[v]) for u, v in n.graph.edges()}, name


def test_dot_texts_parse_and_render(net, tmp_path):
    plan = team_plan(net)
    texts = {"net": net_dot(net), "tree": hierarchy_dot(plan), "org": agenticity_dot(organisations(plan)[0].hierarchy)}
    assert texts["net"].count("->") == net.graph.number_of_edges()
    assert texts["tree"].count("->") == plan.tree.number_of_edges()
    for name, text in texts.items():
        assert text.startswith("digraph ") and text.rstrip().endswith("}")
        if shutil.which("dot"):
            f = tmp_path / f"{name}.dot"
            f.write_text(text, encoding="utf-8")
            out = subprocess.run(["dot", "-Tsvg", str(f)], capture_output=True, text=True, timeout=60)
            assert out.returncode == 0, out.stderr
            assert "<svg" in out.stdout
