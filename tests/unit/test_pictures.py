"""SVG pictures of a plan: well-formed XML, a bar per task and vehicle, the tree's every node."""

from __future__ import annotations

import subprocess
import sys
import xml.etree.ElementTree as ET

import pytest

from gcs.fleetplan import prepare
from gcs.pictures import hierarchy_svg, timeline_svg
from gcs.views.plan_tree import from_schedule, from_team_plan
from missions.net.hierarchy import team_plan
from missions.planner import PlannerConfig, plan

SVG = "{http://www.w3.org/2000/svg}"


@pytest.fixture(scope="module")
def solved(paper_mission):
    return plan(paper_mission, PlannerConfig(workers=1, seed=0))


def rects(svg: str, cls: str) -> list[ET.Element]:
    root = ET.fromstring(svg)
    assert root.tag == f"{SVG}svg"
    return [r for r in root.iter(f"{SVG}rect") if cls in (r.get("class") or "").split()]


def test_timeline_has_a_bar_per_task_and_vehicle(paper_mission, solved):
    svg = timeline_svg(paper_mission, solved, now=100.0, late=("stereo",))
    bars = rects(svg, "task")
    expected = sorted((t.task, v) for t in solved.tasks for v in t.agents)
    assert sorted((r.get("data-task"), r.get("data-vehicle")) for r in bars) == expected
    late = {(r.get("data-task"), r.get("data-vehicle")) for r in rects(svg, "late")}
    assert late == {("stereo", v) for v in solved.task("stereo").agents}
    assert len(rects(svg, "travel")) == len(solved.travel)
    # bars are placed in time order along x: a later task starts further right
    first = min(solved.tasks, key=lambda t: t.start)
    last = max(solved.tasks, key=lambda t: t.start)
    x = {r.get("data-task"): float(r.get("x")) for r in bars}
    assert x[first.task] < x[last.task]
    assert ET.fromstring(svg).find(f"{SVG}line[@class='now']") is not None


def test_timeline_escapes_names(paper_mission, solved):
    from dataclasses import replace

    odd = replace(solved, mission='a<b & "c"')
    ET.fromstring(timeline_svg(paper_mission, odd))  # parses: names are escaped


def test_hierarchy_svg_has_every_node_of_the_team_plan(paper_mission, solved):
    net = prepare(paper_mission, solved).net
    tree = from_team_plan(team_plan(net), net.initial)
    svg = hierarchy_svg(tree, title="team plan")
    nodes = rects(svg, "node")
    assert [r.get("data-node") for r in nodes] == [n.id for n in tree.walk()]
    assert {r.get("data-node") for r in rects(svg, "active")} == {n.id for n in tree.walk() if n.active}
    assert any(n.active for n in tree.walk())


def test_hierarchy_svg_of_tasks_by_subteam(paper_mission, solved):
    tree = from_schedule(paper_mission, solved)
    ids = [r.get("data-node") for r in rects(hierarchy_svg(tree), "node")]
    assert ids[0] == "team" and {f"task:{t.task}" for t in solved.tasks} <= set(ids)


def test_pictures_and_console_model_import_no_textual():
    code = (
        "import sys, gcs.pictures, gcs.console.model, gcs.console.plan_only, gcs.views.gantt, "
        "gcs.views.plan_tree, gcs.commands.console; print('textual' in sys.modules)"
    )
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert r.stdout.strip() == "False", r.stderr
