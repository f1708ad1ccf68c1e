"""`gcs bench planner` end to end on a tiny synthetic PSPLIB folder (given with --data)."""

from __future__ import annotations

import json
from pathlib import Path

from gcs.cli import main

# two real jobs between the dummies: job 2 (mode 1: 3 s, R1 2, N1 3; mode 2: 5 s, R1 1, N1 1), job 3 after 2
MM = """\
************************************************************************
projects                      :  1
jobs (incl. supersource/sink ):  4
horizon                       :  20
RESOURCES
  - renewable                 :  1   R
  - nonrenewable              :  1   N
  - doubly constrained        :  0   D
************************************************************************
PRECEDENCE RELATIONS:
jobnr.    #modes  #successors   successors
   1        1          1           2
   2        2          1           3
   3        2          1           4
   4        1          0
************************************************************************
REQUESTS/DURATIONS:
jobnr. mode duration  R 1  N 1
------------------------------------------------------------------------
  1      1     0       0    0
  2      1     3       2    3
         2     5       1    1
  3      1     2       2    3
         2     4       1    1
  4      1     0       0    0
************************************************************************
RESOURCEAVAILABILITIES:
  R 1  N 1
    2    4
************************************************************************
"""


def _data(tmp_path: Path) -> Path:
    (tmp_path / "psplib/mrcpsp/j10").mkdir(parents=True)
    (tmp_path / "psplib/mrcpsp/j10/tiny_1.mm").write_text(MM)
    # budget 4 allows one fast mode (3) and one slow (1): best is 3 + 4 or 5 + 2 = 7
    (tmp_path / "psplib/optima.csv").write_text(
        "set,file,parameter,instance,makespan,lower_bound,status\nj10,mrcpsp/j10/tiny_1.mm,1,1,7,7,optimal\n"
    )
    return tmp_path


def test_bench_planner_prints_and_writes_json(tmp_path: Path, capsys) -> None:
    out = tmp_path / "figures.json"
    rc = main(
        [
            "bench",
            "planner",
            "--suite",
            "psplib",
            "--data",
            str(_data(tmp_path)),
            "--time-limit",
            "5",
            "--workers",
            "1",
            "--json",
            str(out),
        ]
    )
    assert rc == 0
    text = capsys.readouterr().out
    assert "tiny_1" in text and "7=" in text and "1/1" in text
    doc = json.loads(out.read_text())
    assert doc["summary"][0]["at_reference"] == 1 and doc["summary"][0]["proven"] == 1
    assert doc["results"][0]["objective"] == 7 and doc["results"][0]["status"] == "optimal"


def test_missing_data_folder_is_a_clear_error(tmp_path: Path, capsys) -> None:
    rc = main(["bench", "planner", "--suite", "mspsp", "--data", str(tmp_path / "nowhere")])
    assert rc == 1
    assert "not found" in capsys.readouterr().err
