"""A `.plan` file carries the vehicle's speed where QGroundControl reads it: hoverSpeed for a multirotor,
cruiseSpeed for anything else (the other keeps QGroundControl's own default)."""

from __future__ import annotations

import json

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from gcs.cli import main as gcs_main
from vehicles.files import PlanFile, dumps_plan, loads_plan
from vehicles.items import MissionItem

HOME = MissionItem(
    seq=0, command=16, frame=0, param1=0.0, param2=0.0, param3=0.0, param4=0.0, x=43.565, y=1.474, z=150.0
)
WP = MissionItem(seq=1, command=16, param1=0.0, param2=0.0, param3=0.0, param4=None, x=43.566, y=1.475, z=30.0)


@pytest.mark.parametrize(
    ("vehicle_type", "key", "other", "default"),
    [
        (mavlink.MAV_TYPE_QUADROTOR, "hoverSpeed", "cruiseSpeed", 15),
        (mavlink.MAV_TYPE_HEXAROTOR, "hoverSpeed", "cruiseSpeed", 15),
        (mavlink.MAV_TYPE_GROUND_ROVER, "cruiseSpeed", "hoverSpeed", 5),
        (mavlink.MAV_TYPE_FIXED_WING, "cruiseSpeed", "hoverSpeed", 5),
    ],
)
def test_the_speed_goes_where_qgroundcontrol_reads_it(vehicle_type, key, other, default):
    plan = PlanFile.from_mission_items([HOME, WP], vehicle_type=vehicle_type, speed=7.5)
    mission = json.loads(dumps_plan(plan))["mission"]
    assert (mission[key], mission[other]) == (7.5, default)
    back = loads_plan(dumps_plan(plan))
    assert back.speed == 7.5 and back.multirotor == (key == "hoverSpeed")


def test_explicit_speeds_are_kept_as_given():
    plan = PlanFile.from_mission_items(
        [HOME, WP], vehicle_type=mavlink.MAV_TYPE_QUADROTOR, speed=9.0, cruise_speed=12.0, hover_speed=3.0
    )
    mission = json.loads(dumps_plan(plan))["mission"]
    assert (mission["hoverSpeed"], mission["cruiseSpeed"]) == (3.0, 12.0)


def test_exported_copter_plans_set_the_hover_speed_and_rover_plans_the_cruise_speed(tmp_path, paper_mission, capsys):
    assert (
        gcs_main(["export", paper_mission.source, "--format", "qgc-plan", "--out", str(tmp_path), "--workers", "1"])
        == 0
    )
    capsys.readouterr()
    for name, v in paper_mission.vehicles.items():
        mission = json.loads((tmp_path / f"stereo-survey.{name}.plan").read_text())["mission"]
        if v.kind == "copter":
            assert (mission["vehicleType"], mission["hoverSpeed"], mission["cruiseSpeed"]) == (2, v.speed, 15)
        else:
            assert (mission["vehicleType"], mission["cruiseSpeed"], mission["hoverSpeed"]) == (10, v.speed, 5)
