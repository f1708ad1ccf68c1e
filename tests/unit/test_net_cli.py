"""`gcs hierarchy`, `gcs project` and `gcs export` on the bundled paper mission."""

from __future__ import annotations

import json

import pytest
from lxml import etree

from gcs.cli import main
from missions.net.samples import paper_schedule
from tests.conftest import EXAMPLES

PAPER = str(EXAMPLES / "paper.yaml")


@pytest.fixture
def plan_json(tmp_path):
    path = tmp_path / "plan.json"
    path.write_text(paper_schedule().to_json(), encoding="utf-8")
    return str(path)


def test_hierarchy_text(plan_json, capsys):
    assert main(["hierarchy", PAPER, "--plan", plan_json]) == 0
    out = capsys.readouterr().out
    assert "AA    {a, b}" in out and "AB    {c, d}" in out
    assert "A[AA[a, b], AB[c, d]]" in out
    assert "reach_ridge (ground-reach)" in out and "146–151 s" in out


def test_hierarchy_json(plan_json, capsys):
    assert main(["hierarchy", PAPER, "--plan", plan_json, "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["subteams"] == {"A": ["a", "b", "c", "d"], "AA": ["a", "b"], "AB": ["c", "d"]}
    assert doc["blocks"] == [] and doc["invariant_problems"] == []

    def leaves(n):
        return [n["id"]] if not n.get("children") else [x for c in n["children"] for x in leaves(c)]

    assert sorted(leaves(doc["tree"])) == sorted(set(leaves(doc["tree"])))
    assert doc["tree"]["start"] == 0 and doc["tree"]["end"] == 210


def test_project_vehicle_and_subteam(plan_json, capsys):
    assert main(["project", PAPER, "--plan", plan_json, "--agent", "d"]) == 0
    out = capsys.readouterr().out
    assert out.startswith("plan of d (vehicle)")
    assert "reach_ridge" in out and "scout (scout-ir)" not in out
    assert main(["project", PAPER, "--plan", plan_json, "--agent", "AA"]) == 0
    assert "subteam {a, b}" in capsys.readouterr().out


def test_project_unknown_agent_is_a_clear_error(plan_json, capsys):
    assert main(["project", PAPER, "--plan", plan_json, "--agent", "nobody"]) == 1
    assert "no agent 'nobody'" in capsys.readouterr().err


def test_bad_plan_file_is_a_clear_error(tmp_path, capsys):
    bad = tmp_path / "bad.json"
    bad.write_text("{not json", encoding="utf-8")
    assert main(["hierarchy", PAPER, "--plan", str(bad)]) == 2  # bad input, as for upload and run
    err = capsys.readouterr().err
    assert "bad plan file" in err and "not JSON" in err


def test_export_pnml_and_dot(plan_json, tmp_path, capsys):
    out = tmp_path / "out"
    assert main(["export", PAPER, "--plan", plan_json, "--format", "pnml", "--out", str(out)]) == 0
    assert main(["export", PAPER, "--plan", plan_json, "--format", "dot", "--out", str(out)]) == 0
    files = sorted(p.name for p in out.iterdir())
    assert files == ["stereo-survey.hierarchy.dot", "stereo-survey.net.dot", "stereo-survey.pnml"]
    etree.parse(str(out / "stereo-survey.pnml"))
    assert str(out / "stereo-survey.pnml") in capsys.readouterr().out


def test_export_formats_are_a_table():
    from gcs.commands.export import FORMATS

    assert {"pnml", "dot"} <= set(FORMATS) and all(callable(w) for w in FORMATS.values())


@pytest.mark.slow
def test_solving_the_paper_mission_gives_the_papers_hierarchy(capsys):
    assert main(["hierarchy", PAPER, "--time-limit", "10", "--quiet", "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["blocks"] == [] and doc["invariant_problems"] == []
    assert doc["subteams"]["A"] == ["a", "b", "c", "d"]
    assert len(doc["subteams"]) >= 2  # the team splits into subteams somewhere


CHOICE = """
mission: choice
origin: {lat: 43.5, lon: 1.4, alt: 0}
map:
  points: {base: [0, 0], spot: [100, 0]}
vehicles:
  x: {kind: copter, sysid: 1, link: "udpin://127.0.0.1:14550", start: base, speed: 10, services: {cam: 1, fly: 1}}
tasks:
  look:   {at: spot, recipes: [{name: snap, needs: {cam: 1}, duration: [10, 10]}]}
  relook: {at: spot, optional: true, recipes: [{name: snap2, needs: {cam: 1}, duration: [10, 10]}]}
  home:   {at: base, after: [look], recipes: [{name: land, needs: {fly: 1}, duration: [5, 5]}]}
events:
  - {name: blurred, kind: predicted, task: look, alternative: [relook]}
"""


def test_predicted_events_become_choice_branches(tmp_path, capsys):
    f = tmp_path / "choice.yaml"
    f.write_text(CHOICE, encoding="utf-8")
    assert main(["hierarchy", str(f), "--quiet", "--workers", "1", "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["choices"] == {"blurred": ["p:look"]}
    assert doc["blocks"] == [] and doc["invariant_problems"] == []

    def rules(n):
        return [n["rule"], *(r for c in n.get("children", []) for r in rules(c))]

    assert "alt" in rules(doc["tree"])
