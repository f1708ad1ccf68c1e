"""A failure the journal wrote comes back the value it was: its JSON lists (road, scope) as tuples."""

from __future__ import annotations

import json
from dataclasses import asdict

from gcs.execution.repairing import Failure, failure_from_json


def test_a_journalled_failure_reads_back_equal_and_hashable():
    failures = [
        Failure(kind="road_blocked", vehicle="r1", road=("a", "b")),
        Failure(kind="operator_replan", scope=("t1", "t2")),
        Failure(kind="vehicle_lost", vehicle="d1"),
    ]
    for f in failures:
        line = json.loads(json.dumps({k: v for k, v in asdict(f).items() if v is not None}))  # as the recorder writes
        back = failure_from_json(line)
        assert back == f
        assert hash(back) == hash(f)
