"""A vehicle re-uploaded while it is inside a task carries on there (issue 23, item 1): it resumes at the
item it is on, with what is left of the task's wait, and the hold before the task is not fired again."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import pytest

from gcs.execution.controller import Controller
from gcs.execution.signals import ItemReached, MissionCurrent, SetCurrent, Upload
from gcs.fleetplan import prepare
from missions.loader import load_mission
from missions.planner import PlannerConfig, plan

EXAMPLE = Path(__file__).resolve().parents[2] / "missions" / "examples" / "sitl.yaml"
WAIT = 19  # MAV_CMD_NAV_LOITER_TIME
PHOTO = 203  # MAV_CMD_DO_DIGICAM_CONTROL


@pytest.fixture(scope="module")
def sitl_plan():
    mission = load_mission(EXAMPLE)
    return prepare(mission, plan(mission, PlannerConfig(workers=1, seed=0)))


def inside_the_photo(fleet):
    """A controller whose copter `a` has taken its photo and waits out the task (the rover drops its marker)."""
    ctrl = Controller(fleet)
    ctrl.start(0.0)
    holds = ctrl.plan.holds
    photo = fleet.schedule.task("photo")
    for v in ("a", "c"):
        ctrl.observe(MissionCurrent(vehicle=v, seq=min(holds[v].values())), 0.5)
    enter = next(t for t, s in sorted(holds["a"].items(), key=lambda x: x[1]) if s > min(holds["a"].values()))
    ctrl.observe(MissionCurrent(vehicle="a", seq=holds["a"][enter]), photo.start)
    shot = holds["a"][enter] + 1
    assert fleet.items["a"][shot].command == PHOTO
    ctrl.observe(ItemReached(vehicle="a", seq=shot), photo.start + 0.5)
    assert ctrl.progress.current["a"] == shot + 1 and "photo" in ctrl.progress.running
    return ctrl, shot + 1


def meet_longer(fleet, by: float):
    """The schedule with the final meeting longer: the copter's items change after the photo, same length."""
    s = fleet.schedule
    tasks = tuple(replace(t, end=t.end + by) if t.task == "meet" else t for t in s.tasks)
    return replace(s, tasks=tasks, makespan=s.makespan + by)


def test_a_copter_re_uploaded_during_its_photo_resumes_at_its_wait_with_the_time_left(sitl_plan):
    ctrl, wait = inside_the_photo(sitl_plan)
    photo = sitl_plan.schedule.task("photo")
    now = photo.start + 4.0
    out = ctrl.adopt(meet_longer(sitl_plan, 1.0), sitl_plan.mission, ["a", "c"], now, why="test", event=None)
    sets = {a.vehicle: a.seq for a in out if isinstance(a, SetCurrent)}
    assert sets["a"] == wait, "back to the hold before the photo: it would take the photo again"
    (up,) = [a for a in out if isinstance(a, Upload) and a.vehicle == "a"]
    assert up.partial and up.items[0].seq == wait, "the wait it is in is rewritten (the firmware restarts it)"
    assert up.items[0].command == WAIT
    assert up.items[0].param1 == pytest.approx(photo.end - photo.start - 4.0)
    assert ctrl.plan.items["a"][wait].param1 == up.items[0].param1, "the plan holds what is on board"
    # the photo's own transition stays fired: the copter is not sent to the hold before it again
    enter = ctrl.plan.hold_at("a", wait - 2)
    assert enter in ctrl.progress.fired and "photo" in ctrl.progress.running
    assert ctrl.progress.current["a"] == wait
