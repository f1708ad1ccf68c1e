"""QGroundControl `.plan` JSON: home as plannedHomePosition, params null for NaN, round trip."""

from __future__ import annotations

import json

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from vehicles.files import ItemsFileError, PlanFile, dumps_plan, loads_plan, read_plan, write_plan
from vehicles.firmware import ARDUPILOT
from vehicles.items import MissionItem, equal_on_wire

ITEMS = [
    MissionItem(seq=0, command=16, frame=0, param1=0.0, param2=0.0, param3=0.0, param4=0.0, x=43.565, y=1.474, z=150.0),
    MissionItem(seq=1, command=22, param1=0.0, param2=0.0, param3=0.0, param4=None, x=43.5651, y=1.4741, z=30.0),
    MissionItem(seq=2, command=19, param1=45.0, param2=0.0, param3=0.0, param4=None, x=43.5662, y=1.4759, z=30.0),
    MissionItem(seq=3, command=203, frame=2, param1=0.0, param2=0.0, param3=0.0, param4=0.0),
    MissionItem(seq=4, command=20, frame=2, param1=None, param2=None, param3=None, param4=None),
]


def test_document_has_qgc_shape_with_home_apart_and_nulls():
    plan = PlanFile.from_mission_items(ITEMS, vehicle_type=mavlink.MAV_TYPE_QUADROTOR)
    doc = json.loads(dumps_plan(plan))
    assert doc["fileType"] == "Plan" and doc["version"] == 1 and doc["groundStation"] == "QGroundControl"
    mission = doc["mission"]
    assert mission["version"] == 2 and mission["firmwareType"] == mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA
    assert mission["vehicleType"] == 2 and mission["plannedHomePosition"] == [43.565, 1.474, 150.0]
    first = mission["items"][0]
    assert first["type"] == "SimpleItem" and first["doJumpId"] == 1 and first["command"] == 22
    assert first["params"] == [0.0, 0.0, 0.0, None, 43.5651, 1.4741, 30.0]
    assert first["Altitude"] == 30.0 and first["AltitudeMode"] == 1 and first["autoContinue"] is True
    assert "Altitude" not in mission["items"][2]  # a DO command in MAV_FRAME_MISSION has no altitude
    assert mission["items"][3]["params"][:4] == [None] * 4
    assert "NaN" not in dumps_plan(plan)


def test_round_trip_gives_the_same_items_on_the_wire(tmp_path):
    path = write_plan(tmp_path / "a.plan", PlanFile.from_mission_items(ITEMS, vehicle_type=10))
    back = read_plan(path)
    assert back.vehicle_type == 10 and back.home == (43.565, 1.474, 150.0)
    items = back.mission_items()
    assert len(items) == len(ITEMS)
    # for ArduPilot (firmwareType 3) nulls read back 0 where ArduPilot refuses NaN: RTL's four params
    assert items[4].param1 == 0.0 and items[1].param4 is None  # a take-off's yaw stays unset
    assert all(equal_on_wire(ARDUPILOT.on_wire(a), b) for a, b in zip(ITEMS, items, strict=True))


def test_a_px4_plan_keeps_its_nulls_unset(tmp_path):
    plan = PlanFile.from_mission_items(ITEMS, vehicle_type=2, firmware_type=mavlink.MAV_AUTOPILOT_PX4)
    back = read_plan(write_plan(tmp_path / "a.plan", plan))
    assert back.firmware_type == 12
    assert all(equal_on_wire(a, b) for a, b in zip(ITEMS, back.mission_items(), strict=True))


def _survey(items: list) -> dict:
    """A QGC Survey complex item as QGC 4 writes it, with the items it stored for its transects."""
    return {
        "type": "ComplexItem",
        "complexItemType": "survey",
        "version": 5,
        "angle": 0,
        "polygon": [[47.39, 8.54], [47.39, 8.55], [47.40, 8.55]],
        "TransectStyleComplexItem": {"Items": items, "TurnAroundDistance": 10, "version": 1},
    }


def _simple(command: int, jump: int, lat: float = 47.395, lon: float = 8.545) -> dict:
    return {
        "autoContinue": True,
        "command": command,
        "doJumpId": jump,
        "frame": 3,
        "params": [0, 0, 0, None, lat, lon, 40],
        "type": "SimpleItem",
    }


def test_a_survey_is_read_as_the_items_qgc_stored_for_it():
    transects = [_simple(16, 2, 47.391, 8.541), _simple(206, 3), _simple(16, 4, 47.399, 8.549)]
    doc = {
        "fileType": "Plan",
        "mission": {"items": [_simple(22, 1), _survey(transects), _simple(20, 5)], "plannedHomePosition": [47, 8, 0]},
    }
    plan = loads_plan(json.dumps(doc))
    assert [(it.seq, it.command) for it in plan.items] == [(1, 22), (2, 16), (3, 206), (4, 16), (5, 20)]
    assert plan.items[3].x == 47.399


def test_a_complex_item_without_stored_items_names_its_path():
    doc = {"fileType": "Plan", "mission": {"items": [_simple(22, 1), {"type": "ComplexItem", "complexItemType": "x"}]}}
    with pytest.raises(ItemsFileError, match=r"mission.items\[1\]: a 'x' complex item with no stored items"):
        loads_plan(json.dumps(doc), "x.plan")
    doc["mission"]["items"][1] = _survey([_simple(16, 2), {"type": "Other"}])
    with pytest.raises(ItemsFileError, match=r"TransectStyleComplexItem.Items\[1\].type: expected SimpleItem"):
        loads_plan(json.dumps(doc), "x.plan")


def test_a_qgc_written_plan_is_read():
    text = json.dumps(
        {
            "fileType": "Plan",
            "version": 1,
            "groundStation": "QGroundControl",
            "geoFence": {"circles": [], "polygons": [], "version": 2},
            "rallyPoints": {"points": [], "version": 2},
            "mission": {
                "cruiseSpeed": 15,
                "firmwareType": 12,
                "hoverSpeed": 5,
                "vehicleType": 2,
                "version": 2,
                "plannedHomePosition": [47.3977, 8.5456, 488],
                "items": [
                    {
                        "AMSLAltAboveTerrain": None,
                        "Altitude": 50,
                        "AltitudeMode": 1,
                        "autoContinue": True,
                        "command": 22,
                        "doJumpId": 1,
                        "frame": 3,
                        "params": [15, 0, 0, None, 47.3979, 8.5461, 50],
                        "type": "SimpleItem",
                    }
                ],
            },
        }
    )
    plan = loads_plan(text)
    assert plan.firmware_type == 12 and plan.home == (47.3977, 8.5456, 488.0)
    (item,) = plan.items
    assert (item.seq, item.command, item.param1, item.param4, item.z) == (1, 22, 15.0, None, 50.0)


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("{", "not JSON"),
        ('{"fileType": "Mission"}', "expected a QGroundControl plan"),
        ('{"fileType": "Plan"}', "missing key 'mission'"),
        (
            '{"fileType": "Plan", "mission": {"items": [{"type": "Fancy"}]}}',
            r"mission.items\[0\].type: expected SimpleItem or ComplexItem",
        ),
        ('{"fileType": "Plan", "mission": {"items": [{"type": "SimpleItem", "params": [1, 2]}]}}', "expected 7 values"),
        (
            '{"fileType": "Plan", "mission": {"items": [{"type": "SimpleItem", "command": true, "frame": 3,'
            ' "params": [0, 0, 0, 0, 1, 2, "x"]}]}}',
            r"params\[6\]: expected a number or null",
        ),
        (
            '{"fileType": "Plan", "mission": {"items": [], "plannedHomePosition": [1, 2]}}',
            "expected \\[lat, lon, alt\\]",
        ),
    ],
)
def test_bad_plans_name_the_key(text, message):
    with pytest.raises(ItemsFileError, match=message):
        loads_plan(text, "x.plan")
