"""The split's properties on generated areas (concave, holes, 2–8 unequal copters): covered, shared by
time (one band per vehicle, as long in its own seconds as its share), and the same plan again with a
pinned seed and worker count."""

from __future__ import annotations

import json

import pytest

from gcs.cli import main
from missions.benchmarks.survey_cases import generate, layout, lower_bound, one_vehicle
from missions.model import Area, Footprint, Survey
from missions.planner import PlannerConfig, plan
from missions.survey.pieces import Flyer, _layout

PINNED = PlannerConfig(workers=1, seed=0, time_limit=20, explain=False)


@pytest.mark.parametrize("seed", [1, 3, 4])
def test_generated_areas_are_covered_and_shared_by_the_fleet(seed):
    case = generate(seed)
    s = plan(case.mission, PINNED)
    (survey,) = s.surveys
    assert survey.covered >= 0.995
    pieces = sorted(k for r in survey.runs for k in r.pieces)
    assert pieces == list(range(1, len(layout(case).pieces) + 1))
    takers = {r.vehicle for r in survey.runs}
    assert len(takers) >= 2  # the pattern is long beside the transit: one vehicle alone is never best
    lay = layout(case)
    assert s.makespan >= lower_bound(case.mission, lay) - 1e-6  # a true bound of the pieces and transits
    assert s.makespan < one_vehicle(case.mission, lay)[0]  # the fleet beats QGC's one vehicle per area


def test_a_pinned_solve_gives_the_same_split_twice():
    case = generate(3)
    a, b = plan(case.mission, PINNED), plan(case.mission, PINNED)
    assert [(t.task, t.recipe, t.start) for t in a.tasks] == [(t.task, t.recipe, t.start) for t in b.tasks]
    assert a.surveys == b.surveys


def test_gcs_bench_survey_prints_and_writes_json(tmp_path, capsys):
    out = tmp_path / "survey.json"
    assert main(["bench", "survey", "--cases", "2", "--workers", "1", "--json", str(out)]) == 0
    text = capsys.readouterr().out
    assert "planned_over_bound_median" in text
    doc = json.loads(out.read_text())
    assert [c["seed"] for c in doc["cases"]] == [0, 1]
    for c in doc["cases"]:
        assert c["covered"] >= 0.995 and c["qgc_covered"] >= 0.99 and c["mp_covered"] >= 0.99
        assert c["qgc"] > c["planned"]  # one vehicle per area is slower than the fleet's split
    assert doc["summary"]["planned"] == 2


def test_the_time_split_gives_each_vehicle_one_band_as_long_in_its_own_seconds():
    square = ((0.0, 0.0), (600.0, 0.0), (600.0, 600.0), (0.0, 600.0))
    area = Area(name="f", polygon=square)
    fast = Flyer(name="fast", footprint=Footprint(across=50, along=40), speed=12, kind="copter", start=(-50, -50))
    slow = Flyer(name="slow", footprint=Footprint(across=50, along=40), speed=6, kind="copter", start=(-50, -50))
    lay = _layout("t", Survey(area="f", service="cam", angle=90.0), area, (fast, slow))
    assert len(lay.pieces) == 2  # one band per vehicle
    own = {}
    for k in lay.pieces:  # each band is sized for one of them: the one that flies it sooner
        mine = min(("fast", "slow"), key=lambda v: lay.seconds[(k.index, v)])
        own[mine] = k
    fast_band, slow_band = own["fast"], lay.pieces[2 - own["fast"].index]
    # twice the speed, the same lanes: about twice the area (within a lane's worth of the 600 m square)
    assert 1.6 < fast_band.area / slow_band.area < 2.5
    finish = [lay.seconds[(fast_band.index, "fast")], lay.seconds[(slow_band.index, "slow")]]
    assert max(finish) / min(finish) < 1.2  # both end at about the same time


def test_the_time_split_comes_close_to_the_lower_bound_on_a_small_fleet():
    case = generate(1)  # 3 copters; measured 1.046 with the time split, 1.195 with equal-area pieces
    s = plan(case.mission, PINNED)
    lay = layout(case)
    assert len(lay.pieces) == len(case.mission.vehicles)
    assert s.makespan / lower_bound(case.mission, lay) < 1.10
