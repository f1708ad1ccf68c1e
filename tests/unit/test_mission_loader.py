"""Every mistake an operator can make in mission.yaml gets one clear message with key path and line."""

from __future__ import annotations

import textwrap

import pytest

from missions import MissionFileError, parse_mission
from tests.conftest import EXAMPLES
from tests.harness import gcs

GOOD = """\
mission: m
origin: {lat: 43.5, lon: 1.4}
map:
  points: {base: [0, 0], ridge: [100, 0]}
  roads: [[base, ridge]]
vehicles:
  a:
    kind: copter
    sysid: 1
    link: udpin://127.0.0.1:14550
    start: base
    speed: 10
    services: {fly: 1, cam: 1}
tasks:
  look:
    at: ridge
    recipes:
      - {name: r, needs: {cam: 1}, duration: [5, 10]}
  back:
    after: [look]
    recipes:
      - {name: r, needs: {fly: 1}, duration: 5}
goals:
  g: {all: [look, back]}
"""


def problems(text: str) -> list[str]:
    """The lines of the error that refuses the file `text` (a test fails when it loads)."""
    with pytest.raises(MissionFileError) as e:
        parse_mission(text, source="m.yaml")
    return str(e.value).splitlines()


def test_good_file_loads():
    m = parse_mission(GOOD)
    assert m.tasks["back"].after == ("look",)
    assert m.vehicles["a"].services == {"fly": 1, "cam": 1}


def test_bundled_examples_load_into_missions_whose_every_task_some_vehicles_can_serve():
    from missions import load_mission

    files = sorted(EXAMPLES.glob("*.yaml"))
    assert {"paper.yaml", "sitl.yaml"} <= {f.name for f in files}
    for f in files:
        m = load_mission(f)
        assert m.vehicles and m.tasks, f.name
        assert len({(v.link, v.sysid) for v in m.vehicles.values()}) == len(m.vehicles), f"{f.name}: a sysid twice"
        assert all(v.start in m.map.points for v in m.vehicles.values()), f.name
        offered: dict[str, int] = {}
        for v in m.vehicles.values():
            for service, n in v.services.items():
                offered[service] = offered.get(service, 0) + n
        for task in m.tasks.values():
            # a task none of whose recipes the whole fleet could serve is a broken example, not a plan
            assert any(all(offered.get(sv, 0) >= n for sv, n in r.needs.items()) for r in task.recipes), (
                f"{f.name}: no recipe of {task.name} is servable by the fleet"
            )


def test_typo_key_names_path_line_and_suggestion():
    (msg,) = problems(GOOD.replace("    speed: 10", "    sped: 10"))
    assert msg == (
        "m.yaml:12: vehicles.a.sped: unknown key 'sped' (did you mean 'speed'?); expected one of "
        "altitude, colours, consumables, firmware, geofence, kind, link, payloads, rally, sensors, services, speed, "
        "start, sysid"
    )


def test_wrong_type():
    (msg,) = problems(GOOD.replace("speed: 10", "speed: fast"))
    assert msg == "m.yaml:12: vehicles.a.speed: expected a number, got text 'fast'"


def test_an_integer_too_large_for_a_float_is_a_problem_with_its_line_not_an_overflow():
    big = "1" + "0" * 400  # YAML reads 401 digits as a Python int; float() of it overflows
    (msg,) = problems(GOOD.replace("speed: 10", f"speed: {big}"))
    assert msg == "m.yaml:12: vehicles.a.speed: an integer too large to be a number (beyond 1.8e+308)"
    (msg,) = problems(GOOD.replace("ridge: [100, 0]", f"ridge: [100, -{big}]"))
    assert msg == "m.yaml:4: map.points.ridge[1]: an integer too large to be a number (beyond 1.8e+308)"


def test_unknown_task_in_after_and_in_goal_reported_together():
    msgs = problems(GOOD.replace("after: [look]", "after: [lok]").replace("all: [look, back]", "all: [look, bak]"))
    assert "m.yaml:20: tasks.back.after[0]: unknown task 'lok' (did you mean 'look'?)" in msgs
    assert any(m.startswith("m.yaml:24: goals.g.all[1]: unknown task or goal 'bak'") for m in msgs)
    assert len(msgs) == 2


def test_unknown_point():
    (msg,) = problems(GOOD.replace("at: ridge", "at: ridgee"))
    assert msg.startswith("m.yaml:16: tasks.look.at: unknown point 'ridgee' (did you mean 'ridge'?)")


def test_a_recipe_no_vehicle_can_serve_is_a_warning_not_an_error():
    # a file is reused with other fleets: the recipe is unusable with this one, the file is still valid
    m = parse_mission(GOOD.replace("needs: {cam: 1}", "needs: {cam_ir: 1}"), source="m.yaml")
    (w,) = m.warnings
    assert w.render("m.yaml") == (
        "m.yaml:18: tasks.look.recipes[0].needs.cam_ir: no vehicle offers service "
        "'cam_ir' (did you mean 'cam'?); recipe 'r' cannot be used with this fleet"
    )
    more = parse_mission(GOOD.replace("needs: {cam: 1}", "needs: {cam: 2}"), source="m.yaml")
    assert [w.render("m.yaml") for w in more.warnings] == [
        "m.yaml:18: tasks.look.recipes[0].needs.cam: 2 cam needed, the fleet has 1; recipe 'r' cannot be used "
        "with this fleet"
    ]


def test_an_event_on_a_service_no_vehicle_offers_is_a_warning():
    text = GOOD + "events:\n  - {name: lost, kind: identified, affects: {service: lidar}}\n"
    (w,) = parse_mission(text, source="m.yaml").warnings
    assert w.path == "events[0].affects.service" and "the event cannot happen with this fleet" in w.message


def test_a_good_file_has_no_warnings_and_plans_on_whole_seconds():
    m = parse_mission(GOOD)
    assert m.warnings == () and m.resolution == 1.0


def test_precedence_cycle():
    text = GOOD.replace("  look:\n    at: ridge", "  look:\n    after: [back]\n    at: ridge")
    msgs = problems(text)
    assert any("precedence cycle" in m and "look" in m and "back" in m for m in msgs)


def test_duplicate_sysid_on_one_link():
    text = GOOD.replace(
        "tasks:",
        textwrap.dedent("""\
      b: {kind: rover, sysid: 1, link: udpin://127.0.0.1:14550, start: base, speed: 2, services: {drive: 1}}
    tasks:""").replace("  b:", "  b:", 1),
    ).replace("\n  b: {", "\n  b: {")
    text = text.replace("tasks:\n", "tasks:\n", 1)
    msgs = problems(text.replace("      b: {kind", "  b: {kind"))
    assert any(
        "vehicles.b.sysid: sysid 1 is already used by vehicle 'a' on link udpin://127.0.0.1:14550" in m for m in msgs
    )


def test_same_sysid_on_different_links_is_fine():
    text = GOOD.replace(
        "tasks:",
        "  b: {kind: rover, sysid: 1, link: udpin://127.0.0.1:14551, start: base, speed: 2, services: {drive: 1}}\ntasks:",
    )
    assert set(parse_mission(text).vehicles) == {"a", "b"}


def test_empty_recipe_list():
    (msg,) = problems(GOOD.replace("    recipes:\n      - {name: r, needs: {fly: 1}, duration: 5}", "    recipes: []"))
    assert "tasks.back.recipes: expected a non-empty list of recipes" in msg


def test_several_mistakes_reported_together():
    text = (
        GOOD.replace("kind: copter", "kind: plane")
        .replace("sysid: 1", "sysid: 300")
        .replace("duration: 5", "duration: [9, 2]")
    )
    msgs = problems(text)
    assert len(msgs) == 3
    assert any("vehicles.a.kind: expected one of copter, rover, got 'plane'" in m for m in msgs)
    assert any("vehicles.a.sysid: a MAVLink system id is within 1..254, got 300" in m for m in msgs)
    assert any("tasks.back.recipes[0].duration: min 9 is greater than max 2" in m for m in msgs)


def test_not_yaml_and_empty_and_not_a_mapping():
    (msg,) = problems("mission: [unclosed\n")
    assert msg.startswith("m.yaml:2: not valid YAML")
    (msg,) = problems("")
    assert "the file is empty" in msg
    (msg,) = problems("- a\n- b\n")
    assert "expected a mapping" in msg


def test_duplicate_key():
    (msg,) = problems(GOOD.replace("    speed: 10", "    speed: 10\n    speed: 11"))
    assert msg == "m.yaml:13: vehicles.a.speed: key given twice"


def test_blocking_a_road_that_does_not_exist():
    (msg,) = problems(GOOD.replace("roads: [[base, ridge]]", "roads: [[base, ridge]]\n  blocked: [[ridge, ridge]]"))
    assert "map.blocked[0]: no road between 'ridge' and 'ridge' to block" in msg


def test_colour_using_a_service_the_vehicle_lacks():
    text = GOOD.replace(
        "    services: {fly: 1, cam: 1}",
        "    services: {fly: 1, cam: 1}\n    colours: {camera: {capacity: 1, uses: [cam, cam_ir]}}",
    )
    (msg,) = problems(text)
    assert "vehicles.a.colours.camera.uses[1]: 'cam_ir' is not one of this vehicle's services" in msg


@pytest.mark.parametrize("body, code", [("GOOD", 0), ("BAD", 2), ("MISSING", 2), ("INFEASIBLE", 3)])
def test_cli_exit_codes_and_no_traceback(tmp_path, body, code):
    text = {
        "GOOD": GOOD,
        "BAD": GOOD.replace("speed: 10", "speed: -1"),
        "INFEASIBLE": GOOD.replace("at: ridge", "at: ridge\n    window: {end: [0, 3]}"),
    }.get(body)
    f = tmp_path / "m.yaml"
    if text is not None:
        f.write_text(text)
    r = gcs("plan", str(f), "--time-limit", "5", "--workers", "1", timeout=120)
    assert r.returncode == code, r.stderr
    assert "Traceback" not in r.stderr
    if code == 2 and body == "BAD":
        assert "vehicles.a.speed: must be greater than 0" in r.stderr
    if code == 3:
        assert "window.end" in r.stderr
