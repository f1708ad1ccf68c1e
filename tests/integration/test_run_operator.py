"""The runner's operator calls (what the console will use): pause, resume and abort a vehicle, a subteam, all."""

from __future__ import annotations

import asyncio

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from gcs.execution.runner import RunConfig, Runner
from gcs.fleetplan import prepare
from missions.loader import load_mission
from missions.planner import PlannerConfig, plan
from sitl_stub.fleet import StubFleet
from tests.conftest import until
from tests.integration.conftest import mission_on_free_port

pytestmark = [pytest.mark.slow, pytest.mark.timeout(60)]


async def test_pause_resume_then_abort_a_subteam_and_the_rest(tmp_path):
    path, _ = mission_on_free_port(tmp_path, "paper-faults.yaml")
    mission = load_mission(path)
    cfg = PlannerConfig(workers=1, seed=0)
    fleet_plan = prepare(mission, plan(mission, cfg))
    records: list[dict] = []
    with StubFleet.from_mission_file(path, speedup=20, ready_after=0.5).run_in_thread() as stub:
        runner = Runner(
            mission, fleet_plan, RunConfig(time_scale=20, planner=cfg), emit=lambda r: records.append(r.to_json())
        )
        run = asyncio.create_task(runner.run())
        await until(lambda: any(r["type"] == "firing" and "scout" in r["started"] for r in records))
        runner.pause("a")
        await until(lambda: stub.state(1).mission_state == mavlink.MISSION_STATE_PAUSED)
        runner.resume("a")
        await until(lambda: stub.state(1).mission_state == mavlink.MISSION_STATE_ACTIVE)
        rovers = next(n for n, vs in runner.controller.plan.team.subteams.items() if vs == {"c", "d"})
        runner.abort(rovers, how="HOLD")
        await until(lambda: {stub.state(s).mode_name for s in (3, 4)} == {"HOLD"})
        assert not run.done(), "the copters carry on"
        runner.abort()
        assert await asyncio.wait_for(run, 20) == "aborted"
        await until(lambda: {stub.state(s).mode_name for s in (1, 2)} == {"RTL"})
    kinds = [r["type"] for r in records]
    assert kinds.count("abort") == 2 and "pause" in kinds and "resume" in kinds
    assert records[-1] == {"type": "finished", "time": records[-1]["time"], "status": "aborted"}
