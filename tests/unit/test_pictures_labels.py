"""The timeline SVG names every task where it can be read: inside its bar, or just after it, never past the
picture's right edge and never under another bar."""

from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import replace

import pytest

from gcs.pictures import CHAR_W, timeline_svg
from missions.planner import PlannerConfig, plan

SVG = "{http://www.w3.org/2000/svg}"


@pytest.fixture(scope="module")
def solved(paper_mission):
    return plan(paper_mission, PlannerConfig(workers=1, seed=0))


def labels_and_bars(svg: str):
    root = ET.fromstring(svg)
    order = list(root.iter())
    bars = [e for e in order if e.tag == f"{SVG}rect" and e.get("data-task")]
    labels = [e for e in order if e.tag == f"{SVG}text" and e.get("data-label")]
    return root, order, bars, labels


@pytest.mark.parametrize("width", [960, 640, 480])
def test_every_task_is_named_inside_the_picture_and_over_every_bar(paper_mission, solved, width):
    root, order, bars, labels = labels_and_bars(timeline_svg(paper_mission, solved, width=width))
    assert float(root.get("width")) == width
    assert sorted((b.get("data-task"), float(b.get("y"))) for b in bars) == sorted(
        (t.get("data-label"), float(t.get("y")) - 13) for t in labels
    )  # one name per bar, in its lane
    for t in labels:
        right = float(t.get("x")) + CHAR_W * len(t.text)
        assert right <= width, f"{t.text} clipped at {right:.0f} of {width}"
    last_rect = max(i for i, e in enumerate(order) if e.tag == f"{SVG}rect")
    assert all(order.index(t) > last_rect for t in labels)  # names are drawn after (over) every bar
    for b in bars:  # a name inside its bar fits it
        t = next(
            t
            for t in labels
            if t.get("data-label") == b.get("data-task") and abs(float(t.get("y")) - 13 - float(b.get("y"))) < 0.01
        )
        if t.get("class") == "on-bar":
            assert CHAR_W * len(t.text) < float(b.get("width"))


def test_a_short_last_task_with_a_long_name_is_not_clipped(paper_mission, solved):
    last = max(solved.tasks, key=lambda t: t.end)
    long = replace(last, task="rendezvous_with_everyone_at_the_goal")
    odd = replace(solved, tasks=tuple(long if t is last else t for t in solved.tasks))
    _root, _order, _bars, labels = labels_and_bars(timeline_svg(paper_mission, odd, width=960))
    name = next(t for t in labels if t.text == long.task)
    assert name.get("class") == "beside" and float(name.get("x")) + CHAR_W * len(long.task) <= 960
