"""`gcs run` on a vehicle doing two partly overlapping tasks (a service aggregate): its token forks into
lanes in the plan net, and the stub copter executes both tasks between the holds they share."""

from __future__ import annotations

import pytest

from tests.integration.conftest import mission_on_free_port
from tests.integration.test_run_cases import Gcs, stub

pytestmark = [pytest.mark.slow, pytest.mark.timeout(90)]


def test_a_copter_photographs_and_relays_at_once_and_the_mission_completes(tmp_path):
    path, _ = mission_on_free_port(tmp_path, "aggregate.yaml")
    with stub(path) as fleet:
        gcs = Gcs(path, tmp_path)
        assert gcs.finish(80) == 0, gcs.stderr()
        reached = fleet.state(1).reached
    plan = gcs.of("plan")[0]["tasks"]
    assert plan["photo"]["agents"] == plan["relay"]["agents"] == ["a"]
    assert plan["photo"]["start"] < plan["relay"]["start"] < plan["photo"]["end"] < plan["relay"]["end"]
    mine = [r for r in gcs.of("firing") if "a" in r["vehicles"]]
    # the fork as photo begins, relay begins while photo runs, photo ends, the join as relay ends
    assert [(r["started"], r["finished"]) for r in mine[1:]] == [
        (["photo"], []),
        (["relay"], []),
        ([], ["photo"]),
        ([], ["relay"]),
    ], mine
    assert [r["planned"] for r in mine] == sorted(r["planned"] for r in mine)
    assert gcs.of("finished")[-1]["status"] == "complete"
    assert reached, "the stub copter reached its items"
