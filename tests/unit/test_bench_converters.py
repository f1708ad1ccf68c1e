"""PSPLIB and MSPSP converters on real instances: the planner reaches the published optimum."""

from __future__ import annotations

from pathlib import Path

import pytest

from gcs.bench import data_dir
from missions.benchmarks import BenchmarkDataError, mspsp, psplib
from missions.planner import PlannerConfig, plan
from tests.plan_checker import check

CONFIG = PlannerConfig(time_limit=20.0, workers=1, seed=0, explain=False)


@pytest.fixture(scope="module")
def bench() -> Path:
    try:
        return data_dir(None)
    except BenchmarkDataError:
        pytest.skip("benchmark data (../shared/bench or $ELAIA_BENCH_DATA) not present")


def test_psplib_j10_converts_and_reaches_the_optimum(bench: Path) -> None:
    mission = psplib.load(bench / "psplib/mrcpsp/j10/j102_2.mm")
    assert len(mission.tasks) == 10 and list(mission.vehicles) == [psplib.PLANT]  # dummies dropped
    plant = mission.vehicles[psplib.PLANT]
    assert plant.services[psplib.SITE] == 10 and set(plant.consumables) == {"N1", "N2"}
    assert all(
        r.needs[psplib.SITE] == 1 and r.duration[0] == r.duration[1] for t in mission.tasks.values() for r in t.recipes
    )
    s = plan(mission, CONFIG)
    assert s.status == "optimal" and s.objective == s.makespan == 20  # optima.csv: j102_2 = 20
    # the non-renewable budgets hold (the `site` unit makes every mode pay its consumption)
    for res in ("N1", "N2"):
        used = sum(mission.tasks[t.task].recipe(t.recipe).consumes.get(res, 0) for t in s.tasks)
        assert used <= plant.consumables[res]


def test_psplib_j20_reaches_the_optimum(bench: Path) -> None:
    s = plan(psplib.load(bench / "psplib/mrcpsp/j20/j2012_3.mm"), CONFIG)
    assert s.objective == 34  # optima.csv


def test_mspsp_instance_reaches_the_published_optimum(bench: Path) -> None:
    mission = mspsp.load(bench / "mspsp/set-2c/instances/inst_set2c_sf0_nc2.1_n20_l12_m6_00.dzn")
    assert len(mission.tasks) == 20 and len(mission.vehicles) == 6
    assert all(v.colours[0].capacity == 1 and v.colours[0].uses is None for v in mission.vehicles.values())
    s = plan(mission, CONFIG)
    assert s.status == "optimal" and s.objective == 24  # results_index.csv
    for t in s.tasks:  # a resource lends one skill to an activity
        assert all(sum(units.values()) == 1 for units in t.agents.values())


def test_malformed_files_give_a_clear_error(tmp_path: Path) -> None:
    bad = tmp_path / "bad.mm"
    bad.write_text("jobs (incl. supersource/sink ):  4\nnothing else\n")
    with pytest.raises(BenchmarkDataError, match=r"bad: no '- renewable' line"):  # the line it lacks is named
        psplib.load(bad)
    with pytest.raises(BenchmarkDataError, match="missing or malformed field"):
        mspsp.parse_dzn("nActs = 3;", name="x")
    with pytest.raises(BenchmarkDataError, match=r"cannot|No such"):
        psplib.load(tmp_path / "absent.mm")


def test_two_worker_portfolio_proves_an_mspsp_optimum_with_an_exact_plan(bench: Path) -> None:
    # workers >= 2 runs the schedule-order search beside the LP search (missions.planner.solver.portfolio)
    mission = mspsp.load(bench / "mspsp/set-2c/instances/inst_set2c_sf0_nc2.1_n20_l10_m8_00.dzn")
    s = plan(mission, PlannerConfig(time_limit=30.0, workers=2, seed=0, explain=False))
    assert s.status == "optimal" and s.objective == 26  # results_index.csv
    assert check(mission, s) == []
