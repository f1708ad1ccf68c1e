"""The paper's faults the demo can inject: each one's key (for --fault), label and moment, in a module that
imports nothing heavy (`gcs demo --help` lists them without loading the stub or the solver)."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any


@dataclass(frozen=True, kw_only=True)
class DemoFault:
    key: str  # for --fault
    label: str  # what the console's fault screen shows
    when: Callable[[dict[str, Any]], bool]  # headless: the record after which it is injected


def _firing_starts(task: str) -> Callable[[dict[str, Any]], bool]:
    return lambda r: r.get("type") == "firing" and task in r.get("started", ())


def _first_start(r: dict[str, Any]) -> bool:
    return r.get("type") == "started"


def _first_lane(r: dict[str, Any]) -> bool:
    return r.get("type") == "survey_lane"


# -- the paper's faults, on the stub ------------------------------------------------------------------
FAULTS: tuple[DemoFault, ...] = (
    DemoFault(key="ir-camera", label="IR camera fails on the stereo copter", when=_firing_starts("stereo")),
    DemoFault(key="slow-rover", label="rover slows to a quarter speed (late at the ford)", when=_first_start),
    DemoFault(key="lost-link", label="copter loses its radio link", when=_firing_starts("align")),
    DemoFault(key="blocked-road", label="road ford–ridge blocked in front of a rover", when=_first_start),
)
# -- the survey's (gcs demo --survey) ------------------------------------------------------------------
SURVEY_FAULTS: tuple[DemoFault, ...] = (
    DemoFault(key="copter-lost", label="a copter lost after its first survey lane", when=_first_lane),
)
ALL_FAULTS = FAULTS + SURVEY_FAULTS
