"""Reading a mission file: the bytes within their limit, the YAML, every problem at once (MissionFileError)."""

from __future__ import annotations

from collections.abc import Callable, Iterable, Sequence
from pathlib import Path

from missions import safe_yaml
from missions.errors import MissionFileError, Problem
from missions.limits import LIMITS, Limits
from missions.loader.document import read_document
from missions.loader.reader import Reader
from missions.model import Mission

# A further check of a built mission: (key path, message) for each problem (see load_mission).
MissionCheck = Callable[[Mission], Iterable[tuple[str, str]]]


def load_mission(path: str | Path, *, limits: Limits = LIMITS, checks: Sequence[MissionCheck] = ()) -> Mission:
    """Read, validate and build a mission from a YAML file; raises MissionFileError.

    `checks` are further checks of the built mission by layers that know more (the vehicles layer
    knows the firmware's modes and MAVLink commands: `vehicles.checks.CHECKS`); their problems are
    reported with the lines of the file like the loader's own."""
    path = Path(path)
    source = str(path)
    try:
        if not path.is_file():
            # a FIFO or a device would block or never end; a directory cannot be read
            what = "a directory" if path.is_dir() else "not a regular file" if path.exists() else "no such file"
            raise MissionFileError(source, [Problem(path="", message=f"cannot read file: {what}")])
        with path.open("rb") as f:
            data = f.read(limits.file_bytes + 1)  # never more than the limit, whatever stat said
    except OSError as e:
        raise MissionFileError(source, [Problem(path="", message=f"cannot read file: {e.strerror}")]) from e
    try:
        text = safe_yaml.decode(data, limits)
    except safe_yaml.YamlProblem as e:
        raise MissionFileError(source, [e.problem]) from None
    return parse_mission(text, source=source, limits=limits, checks=checks)


def parse_mission(
    text: str, *, source: str = "<mission>", limits: Limits = LIMITS, checks: Sequence[MissionCheck] = ()
) -> Mission:
    """Validate YAML text and build the Mission; raises MissionFileError listing every problem."""
    try:
        data, lines = safe_yaml.read(text, limits)
    except safe_yaml.YamlProblem as e:
        raise MissionFileError(source, [e.problem]) from None
    if data is None:
        raise MissionFileError(
            source,
            [Problem(path="", message="the file is empty; expected a mapping with 'mission', 'vehicles', 'tasks'")],
        )
    v = Reader(lines, limits)
    mission = read_document(v, data, source)
    checked = mission if mission is not None else v.partial
    if checked is not None:  # every problem at once: the vehicles layer's too
        for check in checks:
            for path, message in check(checked):
                v.err(path, message)
    if v.problems:
        raise MissionFileError(source, v.problems)
    assert mission is not None
    return mission
