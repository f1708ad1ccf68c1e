"""`gcs run` against stub vehicles over real UDP (issue 23, finding 3): a low-battery repair plans with the
battery the other copter reports, even when that report comes only while the repair waits for it."""

from __future__ import annotations

import pytest

from sitl_stub import faults as F
from sitl_stub.fleet import StubFleet
from sitl_stub.missionfile import load_vehicles
from tests.harness import free_port
from tests.integration.test_run_cases import SCALE, Gcs
from tests.unit.test_exec_measured import PAIR  # two copters of 100 units, four photos of 20 (t3, t4 optional)

pytestmark = [pytest.mark.slow, pytest.mark.timeout(120)]


def test_a_low_battery_repair_waits_for_the_other_copter_s_battery_and_does_not_overload_it(tmp_path):
    path = tmp_path / "pair.yaml"
    text = PAIR
    for sysid in (1, 2):
        text = text.replace(f"sysid: {sysid}, ", f'sysid: {sysid}, link: "udpin://127.0.0.1:{free_port()}", ')
    path.write_text(text)
    with StubFleet(load_vehicles(path), speedup=SCALE, ready_after=0.5) as fleet:
        # b's pack is at half charge, and its battery monitor reports nothing yet (SYS_STATUS says -1)
        fleet.inject("b", F.BatteryCharge(level=50.0))
        fleet.inject("b", F.BatteryUnreported())
        gcs = Gcs(path, tmp_path)
        gcs.wait_for(lambda r: r["type"] == "firing" and r["started"])
        fleet.inject("a", F.BatteryCharge(level=25.0))  # 25 units left, a's plan needs 40
        low = gcs.wait_for(lambda r: r["type"] == "event" and r.get("kind") == "battery_low")
        # the repair waits for b's battery: it comes now (the GCS had planned b with the file's 100 units)
        fleet.inject("b", F.BatteryUnreported(on=False))
        repair = gcs.wait_for(lambda r: r["type"] == "plan" and r["version"] == 2)
        assert gcs.finish() == 0, gcs.stderr()
    assert low["vehicle"] == "a", low
    events = [(r["kind"], r.get("vehicle")) for r in gcs.of("event")]
    # before: b was given every task left (more than its 50 units) and a second low battery followed at once
    assert events == [("battery_low", "a")], events
    given = [t for t, x in repair["tasks"].items() if "b" in x["agents"]]
    assert 20 * len(given) <= 50, repair["tasks"]  # 20 units a task, b has 50
    assert not [w for w in gcs.of("warning") if "no battery reported" in w["detail"]], "b's battery came in time"
    assert gcs.of("finished")[-1]["status"] == "complete", gcs.lines()[-5:]
