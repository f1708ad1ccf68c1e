"""`gcs plan --out PLAN.json` and `--plan PLAN.json` on upload, run, console and demo: the CLI side (no links)."""

from __future__ import annotations

import json
from dataclasses import replace

import pytest

from gcs.cli import main
from tests.conftest import EXAMPLES

PAPER = str(EXAMPLES / "paper.yaml")
SOLVER = ["--workers", "1", "--seed", "0", "--quiet"]


@pytest.fixture(scope="module")
def saved(tmp_path_factory) -> str:
    path = tmp_path_factory.mktemp("plan") / "p.json"
    assert main(["plan", PAPER, "--out", str(path), *SOLVER]) == 0
    return str(path)


def test_plan_out_writes_what_plan_json_prints(tmp_path, capsys):
    out = tmp_path / "p.json"
    assert main(["plan", PAPER, "--json", "--out", str(out), *SOLVER]) == 0
    printed = capsys.readouterr().out
    assert out.read_text() == printed
    assert json.loads(printed)["mission"] == "stereo-survey"
    assert main(["plan", PAPER, "--out", str(tmp_path / "no" / "such" / "dir.json"), *SOLVER]) == 2
    assert "cannot write it" in capsys.readouterr().err


def test_the_dry_run_of_a_saved_plan_is_the_same_every_time(saved, capsys):
    runs = []
    for _ in range(3):
        assert main(["upload", PAPER, "--plan", saved, "--dry-run"]) == 0
        runs.append(capsys.readouterr().out)
    assert runs[0] == runs[1] == runs[2]
    assert runs[0].count("NAV_LOITER_UNLIM") > 4


def test_a_plan_that_no_longer_fits_is_refused_with_its_reasons(saved, tmp_path, capsys):
    edited = tmp_path / "edited.yaml"
    edited.write_text((EXAMPLES / "paper.yaml").read_text().replace("duration: [30, 45]", "duration: [50, 60]"))
    for cmd in (
        ["upload", str(edited), "--plan", saved, "--dry-run"],
        ["upload", str(edited), "--plan", saved],
        ["run", str(edited), "--plan", saved, "--journal", str(tmp_path / "j.sqlite")],
    ):
        assert main(cmd) == 2, cmd
        err = capsys.readouterr().err
        assert err.startswith("gcs: the plan does not fit the mission file:\n"), err
        assert "the file's duration is [50, 60]" in err and "Traceback" not in err
        assert f"plan it again: gcs plan {edited} --out {saved}" in err
    assert not (tmp_path / "j.sqlite").exists(), "nothing is half-done"


def test_an_unreadable_plan_file_is_a_usage_error(tmp_path, capsys):
    missing = tmp_path / "missing.json"
    assert main(["upload", PAPER, "--plan", str(missing), "--dry-run"]) == 2
    assert "bad plan file" in capsys.readouterr().err
    garbage = tmp_path / "garbage.json"
    garbage.write_text("{not json")
    assert main(["upload", PAPER, "--plan", str(garbage), "--dry-run"]) == 2
    assert "not JSON" in capsys.readouterr().err
    table = tmp_path / "table.json"
    table.write_text('{"tasks": []}')
    assert main(["upload", PAPER, "--plan", str(table), "--dry-run"]) == 2
    assert "not a plan JSON" in capsys.readouterr().err


def test_resume_keeps_the_journal_s_plan(saved, tmp_path, capsys):
    assert main(["run", PAPER, "--plan", saved, "--resume", "--journal", str(tmp_path / "j.sqlite")]) == 2
    assert "--resume carries on with the plan in the journal" in capsys.readouterr().err


def test_console_and_demo_check_the_plan_before_anything_starts(saved, capsys):
    # the demo flies the bundled paper-faults mission: the paper mission's plan does not fit it
    assert main(["demo", "--headless", "--plan", saved]) == 2
    err = capsys.readouterr().err
    assert "the plan is for mission 'stereo-survey'; the file is mission 'stereo-survey-faults'" in err
    faults = str(EXAMPLES / "paper-faults.yaml")
    assert main(["console", faults, "--offline", "--plan", saved]) == 2
    assert "the plan does not fit the mission file" in capsys.readouterr().err


def test_console_plan_flag_alone_still_plans_at_start():
    from gcs.cli import build_parser

    args = build_parser("console").parse_args(["console", PAPER, "--plan"])
    assert args.plan is True
    args = build_parser("console").parse_args(["console", PAPER, "--plan", "p.json"])
    assert args.plan == "p.json"
    assert build_parser("console").parse_args(["console", PAPER]).plan is False


def test_the_console_shows_and_keeps_the_saved_plan_instead_of_solving(saved, paper_mission):
    import asyncio

    from gcs.console.plan_only import PlanOnlyBackend
    from gcs.fleetplan import prepare
    from gcs.planning import read_plan
    from missions.plan_check import PlanMismatchError

    schedule = read_plan(saved)
    backend = PlanOnlyBackend(paper_mission)
    backend.use_plan(schedule, saved)
    backend.connect(lambda _state: None)
    asyncio.run(backend.plan())
    state = backend.state
    assert state.schedule is schedule
    assert dict(state.items) == dict(prepare(paper_mission, schedule).items)
    assert any(e.text.startswith(f"from {saved}: optimal") for e in state.events)
    other = PlanOnlyBackend(replace(paper_mission, name="other"))
    with pytest.raises(PlanMismatchError):
        other.use_plan(schedule, saved)
