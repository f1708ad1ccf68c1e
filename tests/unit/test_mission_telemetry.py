"""The mission file's `telemetry:` key names each link's telemetry profile; files without it load as before
(lan, today's rates); `gcs upload` warns when a link's fleet needs more than its profile's budget carries."""

from __future__ import annotations

import pytest

from gcs.links import telemetry_warnings
from missions import MissionFileError, parse_mission
from tests.conftest import EXAMPLES
from tests.harness import gcs
from tests.unit.test_mission_loader import GOOD
from vehicles.firmware.base import STREAMS
from vehicles.link.profiles import telemetry_profile

A = "udpin://127.0.0.1:14550"


def fleet(n: int, telemetry: str) -> str:
    """GOOD with `n` copters on one link and a `telemetry:` section."""
    lines = GOOD.split("vehicles:\n", 1)
    more = "".join(
        f"  v{i}: {{kind: copter, sysid: {i}, link: {A}, start: base, speed: 10, services: {{fly: 1}}}}\n"
        for i in range(2, n + 1)
    )
    return f"{lines[0]}vehicles:\n{more}{lines[1]}{telemetry}\n"


def problems(text: str) -> list[str]:
    with pytest.raises(MissionFileError) as e:
        parse_mission(text, source="m.yaml")
    return str(e.value).splitlines()


def test_a_file_without_telemetry_loads_as_before_on_lan():
    for path in sorted(EXAMPLES.glob("*.yaml")):
        assert parse_mission(path.read_text()).telemetry == {}, path
    assert telemetry_warnings(parse_mission(fleet(40, ""))) == []  # lan has no budget


def test_one_profile_for_every_link_or_one_per_link_in_either_link_form():
    assert parse_mission(fleet(2, "telemetry: sik")).telemetry == {A: "sik"}
    assert parse_mission(fleet(2, "telemetry: {'udpin:127.0.0.1:14550': low}")).telemetry == {A: "low"}


def test_a_wrong_profile_or_a_link_no_vehicle_is_on_is_refused():
    (bad,) = [p for p in problems(fleet(1, "telemetry: sikk")) if "telemetry" in p]
    assert "expected a telemetry profile (lan, sik, low), got 'sikk'" in bad and "sik" in bad.split("got")[1]
    (other,) = [p for p in problems(fleet(1, "telemetry: {'udpin://127.0.0.1:9': sik}")) if "telemetry" in p]
    assert "no vehicle is on link 'udpin://127.0.0.1:9'" in other
    assert any("telemetry" in p for p in problems(fleet(1, "telemetry: [sik]")))


def test_the_budget_warns_only_past_the_vehicles_that_fit():
    fits = telemetry_profile("low").fits(STREAMS)
    assert telemetry_warnings(parse_mission(fleet(fits, "telemetry: low"))) == []
    (text,) = telemetry_warnings(parse_mission(fleet(fits + 1, "telemetry: low")))
    assert text.startswith(f"link {A}: {fits + 1} vehicles need") and "profile 'low'" in text


def test_gcs_upload_warns_when_the_fleet_on_a_link_exceeds_its_budget(tmp_path):
    fits = telemetry_profile("low").fits(STREAMS)
    path = tmp_path / "m.yaml"
    path.write_text(fleet(fits + 2, "telemetry: low"))
    r = gcs("upload", str(path), "--dry-run", "--workers", "1")
    assert r.returncode == 0, r.stderr
    assert f"gcs upload: warning: link {A}: {fits + 2} vehicles need" in r.stderr


def test_gcs_run_warns_before_it_opens_a_link(tmp_path):
    fits = telemetry_profile("low").fits(STREAMS)
    path = tmp_path / "m.yaml"
    path.write_text(fleet(fits + 1, "telemetry: low"))
    # an events file it cannot write stops the run after the warning and before any link is opened
    r = gcs("run", str(path), "--workers", "1", "--events", str(tmp_path / "no" / "events.jsonl"))
    assert r.returncode == 2, r.stderr
    assert f"gcs run: warning: link {A}: {fits + 1} vehicles need" in r.stderr and "cannot write events" in r.stderr
