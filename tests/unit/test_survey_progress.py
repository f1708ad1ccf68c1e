"""The GCS's account of a survey from what the vehicles send: lanes flown from MISSION_ITEM_REACHED, photos
from CAMERA_FEEDBACK (ArduPilot) or CAMERA_TRIGGER at the last position (PX4), coverage from their footprints."""

from __future__ import annotations

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink
from shapely.geometry import LineString

from gcs.execution.records import SurveyLaneFlown, SurveyReported
from gcs.execution.survey_progress import REACH, SurveyProgress
from gcs.fleetplan import prepare
from missions import load_mission
from missions.planner import PlannerConfig, plan
from tests.conftest import EXAMPLES
from vehicles.geo import to_latlon, to_local

PINNED = PlannerConfig(workers=1, seed=0, time_limit=20, explain=False)


@pytest.fixture(scope="module")
def flown():
    mission = load_mission(EXAMPLES / "survey.yaml")
    schedule = plan(mission, PINNED)
    fleet = prepare(mission, schedule)
    return mission, schedule, fleet


def _photos(lane, trigger):
    line = LineString(lane)
    n = round(line.length / trigger)
    return [line.interpolate(k * line.length / max(n, 1)) for k in range(n + 1)]


def _fly(progress, mission, schedule, fleet, keep=lambda k: True, px4=False):
    o = mission.origin
    for s in schedule.surveys:
        for run in s.runs:
            items = fleet.items[run.vehicle]
            for lane in run.lanes:
                for k, p in enumerate(_photos(lane, run.trigger)):
                    lat, lon = to_latlon(o.lat, o.lon, p.x, p.y)
                    if not keep(k):
                        continue
                    if px4:
                        pos = mavlink.MAVLink_global_position_int_message(
                            0, int(lat * 1e7), int(lon * 1e7), 0, 0, 0, 0, 0, 0
                        )
                        progress.saw(run.vehicle, "GLOBAL_POSITION_INT", pos)
                        progress.saw(run.vehicle, "CAMERA_TRIGGER", mavlink.MAVLink_camera_trigger_message(0, k))
                    else:
                        fb = mavlink.MAVLink_camera_feedback_message(
                            0, 1, 0, k, int(lat * 1e7), int(lon * 1e7), 30, 30, 0, 0, 0, 0, 0, k
                        )
                        progress.saw(run.vehicle, "CAMERA_FEEDBACK", fb)
                end = next(
                    it.seq
                    for it in items
                    if it.command == mavlink.MAV_CMD_NAV_WAYPOINT
                    and sum((a - b) ** 2 for a, b in zip(to_local(o.lat, o.lon, it.x, it.y), lane[1], strict=True))
                    < REACH**2
                )
                progress.saw(run.vehicle, "MISSION_ITEM_REACHED", mavlink.MAVLink_mission_item_reached_message(end))


def _progress(mission, schedule, fleet, records):
    return SurveyProgress(mission, lambda: (schedule, fleet.items), records.append, lambda: 1.0)


@pytest.mark.parametrize("px4", [False, True], ids=["camera_feedback", "camera_trigger"])
def test_every_lane_reached_and_every_photo_reported_covers_the_areas(flown, px4):
    mission, schedule, fleet = flown
    records: list = []
    progress = _progress(mission, schedule, fleet, records)
    _fly(progress, mission, schedule, fleet, px4=px4)
    lanes = {s.task: sum(len(r.lanes) for r in s.runs) for s in schedule.surveys}
    flown_records = [r for r in records if isinstance(r, SurveyLaneFlown)]
    assert len(flown_records) == sum(lanes.values())
    assert [r.flown for r in flown_records if r.task == "map_field"] == list(range(1, lanes["map_field"] + 1))
    report = {r.task: r for r in progress.report()}
    assert all(isinstance(r, SurveyReported) for r in report.values())
    for task, r in report.items():
        assert r.flown == r.lanes == lanes[task]
        assert r.covered >= 0.995, (task, r.covered)
    assert set(report["map_field"].photos) == {"a", "b"}


def test_photos_missing_on_the_lanes_show_in_the_coverage(flown):
    mission, schedule, fleet = flown
    progress = _progress(mission, schedule, fleet, [])
    _fly(progress, mission, schedule, fleet, keep=lambda k: k % 3 != 1)  # every third photo lost
    assert progress.covered("map_field") < 0.99


def test_a_photo_far_from_every_lane_is_not_counted_and_an_unknown_item_is_no_lane(flown):
    mission, schedule, fleet = flown
    records: list = []
    progress = _progress(mission, schedule, fleet, records)
    o = mission.origin
    lat, lon = to_latlon(o.lat, o.lon, 2000, 2000)
    progress.saw(
        "a",
        "CAMERA_FEEDBACK",
        mavlink.MAVLink_camera_feedback_message(0, 1, 0, 1, int(lat * 1e7), int(lon * 1e7), 30, 30, 0, 0, 0, 0, 0, 1),
    )
    progress.saw("a", "MISSION_ITEM_REACHED", mavlink.MAVLink_mission_item_reached_message(9999))
    progress.saw("a", "MISSION_ITEM_REACHED", mavlink.MAVLink_mission_item_reached_message(0))  # home: no lane
    assert records == []
    assert all(r.photos == {} and r.flown == 0 and r.covered == 0.0 for r in progress.report())
