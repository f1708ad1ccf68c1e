"""Multi-skill project scheduling (MSPSP, MiniZinc `.dzn`) instances as Missions.

Mapping: each resource is a vehicle whose services are the skills it masters (one unit each)
with a colour `{capacity: 1, uses: all}` (a resource does one thing at a time and lends one
skill to an activity); each activity is a task with one recipe whose `needs` is its `sreq` row;
precedences become `after`. The dummy first and last activities are dropped. Weights are
time 1, reward 0, cost 0, so the objective is the makespan.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

from missions.benchmarks import BenchmarkDataError, read_instance
from missions.model import Colour, Map, Mission, Origin, Recipe, Task, Vehicle, Weights

DEPOT = "depot"


@dataclass(frozen=True, kw_only=True)
class MspspInstance:
    name: str
    dur: tuple[int, ...]
    sreq: tuple[tuple[int, ...], ...]  # [activity][skill]
    mastery: tuple[tuple[bool, ...], ...]  # [resource][skill]
    precedences: tuple[tuple[int, int], ...]  # (pred, succ), 1-based activities


def _fields(text: str) -> dict[str, str]:
    text = re.sub(r"%[^\n]*", "", text)  # comments
    return {m.group(1): m.group(2).strip() for m in re.finditer(r"(\w+)\s*=\s*([^;]*);", text)}


def _array(value: str) -> list[str]:
    return [x for x in re.split(r"[\s,|\[\]]+", value) if x]


def parse_dzn(text: str, name: str = "mspsp") -> MspspInstance:
    """Parse the fields of an MSPSP `.dzn` this converter uses; BenchmarkDataError if malformed."""
    f = _fields(text)
    try:
        n, k, r = int(f["nActs"]), int(f["nSkills"]), int(f["nResources"])
        dur = [int(x) for x in _array(f["dur"])]
        sreq_flat = [int(x) for x in _array(f["sreq"])]
        mastery_flat = [{"true": True, "false": False}[x] for x in _array(f["mastery"])]
        pred = [int(x) for x in _array(f["pred"])]
        succ = [int(x) for x in _array(f["succ"])]
    except KeyError as e:
        raise BenchmarkDataError(f"{name}: missing or malformed field {e}") from None
    except ValueError as e:
        raise BenchmarkDataError(f"{name}: malformed value ({e})") from None
    if len(dur) != n or len(sreq_flat) != n * k or len(mastery_flat) != r * k or len(pred) != len(succ):
        raise BenchmarkDataError(f"{name}: array sizes do not match nActs/nSkills/nResources")
    if any(not (1 <= a <= n) for a in pred + succ):
        raise BenchmarkDataError(f"{name}: a precedence names an activity outside 1..{n}")
    return MspspInstance(
        name=name,
        dur=tuple(dur),
        sreq=tuple(tuple(sreq_flat[i * k : (i + 1) * k]) for i in range(n)),
        mastery=tuple(tuple(mastery_flat[i * k : (i + 1) * k]) for i in range(r)),
        precedences=tuple(zip(pred, succ, strict=True)),
    )


def to_mission(inst: MspspInstance) -> Mission:
    """The instance as a Mission whose optimal objective equals the MSPSP makespan."""
    n = len(inst.dur)
    real = range(2, n)  # 1 and n are the dummy start and end
    preds: dict[int, list[int]] = {a: [] for a in real}
    for p, s in inst.precedences:
        if p in preds and s in preds:
            preds[s].append(p)
    tasks = {}
    for a in real:
        needs = {f"skill{s}": q for s, q in enumerate(inst.sreq[a - 1], start=1) if q}
        d = inst.dur[a - 1]
        tasks[f"act{a}"] = Task(
            name=f"act{a}",
            recipes=(Recipe(name="do", needs=needs, duration=(d, d)),),
            after=tuple(f"act{p}" for p in sorted(set(preds[a]))),
        )
    one_at_a_time = (Colour(name="one_at_a_time", capacity=1, uses=None),)
    vehicles = {}
    for i, row in enumerate(inst.mastery, start=1):
        vehicles[f"res{i}"] = Vehicle(
            name=f"res{i}",
            kind="rover",
            sysid=i,
            link="udpin://127.0.0.1:14550",
            start=DEPOT,
            speed=1.0,
            services={f"skill{s}": 1 for s, has in enumerate(row, start=1) if has},
            colours=one_at_a_time,
        )
    return Mission(
        name=inst.name,
        origin=Origin(lat=0.0, lon=0.0),
        weights=Weights(time=1.0, reward=0.0, cost=0.0),
        map=Map(points={DEPOT: (0.0, 0.0)}),
        vehicles=vehicles,
        tasks=tasks,
        source=inst.name,
    )


def load(path: str | Path) -> Mission:
    """Read a `.dzn` file and convert it; raises BenchmarkDataError on unreadable or malformed files."""
    name, text = read_instance(path)
    return to_mission(parse_dzn(text, name=name))
