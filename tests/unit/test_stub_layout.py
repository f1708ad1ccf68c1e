"""The stub's split by concept holds: what differs by kind is asked of the kind (never `kind == "copter"`
outside `sitl_stub/kinds/`), what differs by firmware of the firmware, and no module grows past ~450 lines."""

from __future__ import annotations

import re
from pathlib import Path

STUB = Path(__file__).resolve().parents[2] / "sitl_stub"
KIND_TEST = re.compile(r"""(==|!=|\bin\b)\s*\(?\s*["'](copter|rover)["']|["'](copter|rover)["']\s*(==|!=)""")
FIRMWARE_TEST = re.compile(r"""(==|!=)\s*["'](ardupilot|px4)["']|firmware\.name\s*(==|!=)""")


def test_no_kind_or_firmware_is_tested_by_name_outside_its_package():
    found = []
    for path in sorted(STUB.rglob("*.py")):
        rel = path.relative_to(STUB).as_posix()
        for n, line in enumerate(path.read_text().splitlines(), 1):
            if KIND_TEST.search(line) and not rel.startswith("kinds/"):
                found.append(f"{rel}:{n}: {line.strip()}")
            if FIRMWARE_TEST.search(line) and not rel.startswith("firmware/"):
                found.append(f"{rel}:{n}: {line.strip()}")
    assert found == []


def test_the_vehicle_modules_stay_small():
    sizes = {p.relative_to(STUB).as_posix(): len(p.read_text().splitlines()) for p in STUB.rglob("*.py")}
    split = ("vehicle.py", "executor.py", "motion.py", "modes.py", "dispatch.py", "telemetry.py", "payloads.py")
    assert {m: sizes[m] for m in split if sizes[m] > 450} == {}
    assert max(sizes[m] for m in split) > 100  # the files exist and are read
