"""A survey task is one task to the planner's constraints: its window and max_latency hold from its first
piece's start to its last piece's end (not for each piece), and an optional survey is flown whole or not."""

from __future__ import annotations

import copy

import pytest
import yaml

from missions import load_mission
from missions.errors import PlanningError
from missions.planner import PlannerConfig, plan
from tests.conftest import EXAMPLES

PINNED = PlannerConfig(workers=1, seed=0, time_limit=30)


@pytest.fixture(scope="module")
def copters() -> dict:
    """The example's field mapped by its two copters alone (no rover, no meeting)."""
    doc = yaml.safe_load((EXAMPLES / "survey.yaml").read_text())
    del doc["vehicles"]["c"], doc["areas"]["road"], doc["tasks"]["sweep_road"], doc["tasks"]["meet"]
    doc["goals"] = {"mapped": {"all": ["map_field"]}}
    return doc


def _plan(tmp_path, doc: dict):
    path = tmp_path / "m.yaml"
    path.write_text(yaml.safe_dump(doc), encoding="utf-8")
    mission = load_mission(path)
    return mission, plan(mission, PINNED)


def _pieces(mission, schedule, task: str = "map_field"):
    return [st for st in schedule.tasks if (mission.tasks[st.task].piece or ("", 0))[0] == task]


def _free(tmp_path, copters):
    mission, s = _plan(tmp_path, copters)
    pieces = _pieces(mission, s)
    assert len(pieces) == 2 and len({next(iter(p.agents)) for p in pieces}) == 2  # one piece each
    return pieces, s


def test_a_window_start_holds_for_the_first_piece_not_each(tmp_path, copters):
    pieces, free = _free(tmp_path, copters)
    starts = sorted(p.start for p in pieces)
    latest = (starts[0] + starts[1]) / 2  # between the two starts of the unconstrained plan
    doc = copy.deepcopy(copters)
    doc["tasks"]["map_field"]["window"] = {"start": [0, latest]}
    mission, s = _plan(tmp_path, doc)
    mine = _pieces(mission, s)
    assert min(p.start for p in mine) <= latest < max(p.start for p in mine)  # only the first must start by then
    assert s.makespan == free.makespan  # the window costs nothing: no piece was made to wait or swap
    doc["tasks"]["map_field"]["window"] = {"start": [starts[1] + 30, starts[1] + 40]}
    mission, s = _plan(tmp_path, doc)
    assert min(p.start for p in _pieces(mission, s)) >= starts[1] + 30  # every piece after the earliest start


def test_a_window_end_holds_for_the_last_piece_not_each(tmp_path, copters):
    pieces, _ = _free(tmp_path, copters)
    earliest = max(p.end for p in pieces) + 50
    doc = copy.deepcopy(copters)
    doc["tasks"]["map_field"]["window"] = {"end": [earliest, earliest + 100]}
    mission, s = _plan(tmp_path, doc)
    ends = [p.end for p in _pieces(mission, s)]
    assert max(ends) >= earliest  # the survey ends no sooner than its window's earliest end
    assert max(ends) <= earliest + 100
    assert min(ends) < earliest  # but a piece may end before it: the window is the whole survey's


@pytest.mark.parametrize("latency", [30, 5])
def test_max_latency_of_a_survey_counts_from_its_last_piece(tmp_path, copters, latency):
    doc = copy.deepcopy(copters)
    doc["tasks"]["map_field"]["max_latency"] = latency
    doc["tasks"]["report"] = {
        "at": "gate",
        "after": ["map_field"],
        "recipes": [{"name": "r", "needs": {"fly": 1}, "duration": [10, 10]}],
    }
    doc["goals"] = {"mapped": {"all": ["map_field", "report"]}}
    mission, s = _plan(tmp_path, doc)
    ends = [p.end for p in _pieces(mission, s)]
    report = s.task("report")
    assert report.start >= max(ends)
    assert report.start - max(ends) <= latency  # held, from the last piece's end
    if latency == 30:
        assert report.start - min(ends) > latency  # not from each piece's


def test_a_max_latency_before_a_survey_counts_to_its_first_piece(tmp_path, copters):
    doc = copy.deepcopy(copters)
    doc["map"]["points"]["pad"] = [0, -61]
    doc["tasks"]["brief"] = {
        "at": "pad",
        "max_latency": 5,  # less than any copter takes from the pad to the field: the other copter starts
        "recipes": [{"name": "b", "needs": {"fly": 1}, "duration": [5, 5]}],
    }
    doc["tasks"]["map_field"]["after"] = ["brief"]
    doc["goals"] = {"mapped": {"all": ["brief", "map_field"]}}
    mission, s = _plan(tmp_path, doc)
    starts = [p.start for p in _pieces(mission, s)]
    brief = s.task("brief")
    assert brief.end <= min(starts) <= brief.end + 5
    assert max(starts) > brief.end + 5  # the briefed copter reaches its piece later: only the first counts


def _optional(copters) -> dict:
    doc = copy.deepcopy(copters)
    field = doc["tasks"]["map_field"]
    field["optional"] = True
    field["recipes"][0]["reward"] = 1000
    doc["tasks"]["park"] = {"at": "base", "recipes": [{"name": "p", "needs": {"fly": 1}, "duration": [1, 1]}]}
    doc["goals"] = {"mapped": {"any": ["map_field", "park"]}}
    return doc


def test_an_optional_survey_is_flown_whole_when_it_is_worth_it(tmp_path, copters):
    mission, s = _plan(tmp_path, _optional(copters))
    assert len(_pieces(mission, s)) == 2  # every piece


def test_an_optional_survey_is_not_flown_in_part(tmp_path, copters):
    doc = _optional(copters)
    # a has no battery for a piece, b enough for one of the two: half a survey is no survey
    doc["vehicles"]["a"]["consumables"] = {"battery": 10}
    doc["vehicles"]["b"]["consumables"] = {"battery": 260}
    mission, s = _plan(tmp_path, doc)
    one_piece = min(mission.tasks[p].recipe("eo.b").duration[0] for p in mission.tasks if mission.tasks[p].piece)
    assert one_piece <= 260  # b could fly one piece alone
    assert _pieces(mission, s) == []
    assert s.task("park") is not None
    # when a goal needs the survey, the planner says why it cannot be had
    doc["goals"] = {"mapped": {"all": ["map_field"]}}
    with pytest.raises(PlanningError) as e:
        _plan(tmp_path, doc)
    assert any("all its pieces or none" in c for c in e.value.conflicts)


def test_a_max_latency_between_two_surveys_counts_from_the_last_piece_to_the_first(tmp_path):
    doc = yaml.safe_load((EXAMPLES / "survey.yaml").read_text())
    doc["tasks"]["map_field"]["max_latency"] = 5
    doc["tasks"]["sweep_road"]["after"] = ["map_field"]
    doc["tasks"]["meet"]["after"] = ["sweep_road"]  # the latency would hold before the meeting too
    mission, s = _plan(tmp_path, doc)
    field_end = max(p.end for p in _pieces(mission, s, "map_field"))
    road_start = min(p.start for p in _pieces(mission, s, "sweep_road"))
    assert field_end <= road_start <= field_end + 5
