"""The console's event log words a survey record by its counts and coverage, not by each photo's coordinates."""

from __future__ import annotations

from gcs.console.live.wording import record_line
from gcs.execution.records.survey import SurveyLaneFlown, SurveyReported


def test_a_survey_record_is_one_short_line_of_counts_and_coverage():
    photos = {"a": [[-35.36 + i * 1e-5, 149.16] for i in range(40)], "b": [[-35.35, 149.17]] * 3}
    kind, text, severity = record_line(
        SurveyReported(time=9.0, task="map_field", flown=11, lanes=12, photos=photos, covered=0.99712)
    )
    assert (kind, severity) == ("survey", "info")
    assert text == "map_field: 11/12 lanes flown, photos a 40, b 3, covered 99.7 %"
    assert "-35." not in text and "149." not in text


def test_a_lane_flown_says_who_flew_it_and_how_far_the_survey_is():
    line = record_line(
        SurveyLaneFlown(time=3.0, task="map_field", vehicle="b", lane=[[0, 0], [0, 100]], photos=7, flown=4, lanes=12)
    )
    assert line is not None and line[1] == "map_field: b flew a lane (7 photos); 4/12 lanes"
