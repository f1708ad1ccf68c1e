"""A saved parameter file as MAVProxy (`param save`) and Mission Planner write it: `NAME VALUE` or
`NAME,VALUE` a line, `#` comments."""

from __future__ import annotations

import math
from pathlib import Path

from gcs.usage import UsageError
from vehicles.link.params import check_name


def read_param_file(path: str | Path) -> dict[str, float]:
    """Name → value; UsageError naming the file and line of the first bad one.

    pymavlink's `mavparm.load` reads the same lines but prints a bad one and goes on; here it is refused."""
    try:
        text = Path(path).read_text(encoding="utf-8", errors="replace")
    except OSError as e:
        raise UsageError(f"cannot read {path}: {e.strerror}") from e
    values: dict[str, float] = {}
    for number, line in enumerate(text.splitlines(), 1):
        fields = line.split("#", 1)[0].replace(",", " ").split()
        if not fields:
            continue
        where = f"{path}:{number}"
        if len(fields) != 2:
            raise UsageError(f"{where}: expected NAME VALUE or NAME,VALUE, got {line.strip()!r}")
        try:
            name = check_name(fields[0])
            value = int(fields[1][2:], 16) if fields[1].lower().startswith("0x") else float(fields[1])
        except ValueError as e:
            raise UsageError(f"{where}: {e}") from e
        if not math.isfinite(value):
            raise UsageError(f"{where}: {name}: not a finite number: {fields[1]}")
        values[name] = value
    return values
