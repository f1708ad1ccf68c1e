"""PSPLIB multi-mode (`.mm`) instances as Missions: one 'plant' vehicle offers the resources.

Mapping: each non-dummy job is a task, each mode a recipe with a fixed duration; renewable
resources are service units of the plant (capacity per time unit); non-renewable resources are
its consumables (a budget over the whole project). Every recipe also needs one unit of the
service `site`, offered with one unit per job: a recipe's `consumes` is paid only by the
vehicles taking part, and a mode with no renewable demand would otherwise have no vehicle in it
and draw nothing from the budget. `site` never binds (a job uses one unit, there is one per job).
Weights are time 1, reward 0, cost 0, so the plan's objective is the makespan.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

from missions.benchmarks import BenchmarkDataError, read_instance
from missions.model import Map, Mission, Origin, Recipe, Task, Vehicle, Weights

PLANT = "plant"
SITE = "site"


@dataclass(frozen=True, kw_only=True)
class MmMode:
    duration: int
    renewable: tuple[int, ...]
    nonrenewable: tuple[int, ...]


@dataclass(frozen=True, kw_only=True)
class MmInstance:
    """A parsed `.mm` file; jobs are numbered 1..n+2 as in the file (1 and n+2 are dummies)."""

    name: str
    successors: dict[int, tuple[int, ...]]
    modes: dict[int, tuple[MmMode, ...]]
    renewable: tuple[int, ...]  # capacity per time unit
    nonrenewable: tuple[int, ...]  # budget over the project


def _section(lines: list[str], title: str) -> list[str]:
    """The data lines under a header line starting with `title`, up to the next rule of stars."""
    for i, line in enumerate(lines):
        if line.strip().upper().startswith(title):
            out = []
            for body in lines[i + 1 :]:
                if body.startswith("***"):
                    break
                out.append(body)
            return out
    raise BenchmarkDataError(f"no '{title}' section")


def _ints(line: str) -> list[int]:
    return [int(x) for x in line.split()]


def _header_count(pattern: str, header: str, line: str) -> int:
    """The count a header line states; raises BenchmarkDataError when the line is missing."""
    m = re.search(pattern, header)
    if not m:
        raise BenchmarkDataError(f"no '{line}' line")
    return int(m.group(1))


def parse_mm(text: str, name: str = "psplib") -> MmInstance:
    """Parse the PSPLIB multi-mode format; raises BenchmarkDataError on malformed text."""
    lines = text.splitlines()
    try:
        header = "\n".join(lines)
        njobs = _header_count(
            r"jobs \(incl\. supersource/sink \)\s*:\s*(\d+)", header, "jobs (incl. supersource/sink )"
        )
        nren = _header_count(r"-\s*renewable\s*:\s*(\d+)", header, "- renewable")
        nnon = _header_count(r"-\s*nonrenewable\s*:\s*(\d+)", header, "- nonrenewable")
        successors: dict[int, tuple[int, ...]] = {}
        nmodes: dict[int, int] = {}
        for line in _section(lines, "PRECEDENCE RELATIONS")[1:]:
            if not line.strip():
                continue
            job, k, count, *succ = _ints(line)
            if len(succ) != count:
                raise BenchmarkDataError(f"job {job}: {count} successors announced, {len(succ)} listed")
            successors[job], nmodes[job] = tuple(succ), k
        modes: dict[int, list[MmMode]] = {}
        job = 0
        for line in _section(lines, "REQUESTS/DURATIONS")[2:]:
            values = _ints(line)
            if not values:
                continue
            if len(values) == 3 + nren + nnon:  # the job number is printed on its first mode only
                job, values = values[0], values[1:]
            if len(values) != 2 + nren + nnon:
                raise BenchmarkDataError(f"request line of job {job} has {len(values)} values")
            modes.setdefault(job, []).append(
                MmMode(
                    duration=values[1], renewable=tuple(values[2 : 2 + nren]), nonrenewable=tuple(values[2 + nren :])
                )
            )
        avail = [v for v in (_ints(x) for x in _section(lines, "RESOURCEAVAILABILITIES")[1:]) if v]
        if len(avail) != 1 or len(avail[0]) != nren + nnon:
            raise BenchmarkDataError("resource availabilities do not match the resource counts")
    except (ValueError, AttributeError) as e:
        raise BenchmarkDataError(f"{name}: not a PSPLIB .mm file ({e})") from None
    except BenchmarkDataError as e:
        raise BenchmarkDataError(f"{name}: {e}") from None
    if sorted(successors) != list(range(1, njobs + 1)) or sorted(modes) != list(range(1, njobs + 1)):
        raise BenchmarkDataError(f"{name}: expected jobs 1..{njobs} in both sections")
    for j, k in nmodes.items():
        if len(modes[j]) != k:
            raise BenchmarkDataError(f"{name}: job {j} announces {k} modes, lists {len(modes[j])}")
    return MmInstance(
        name=name,
        successors=successors,
        modes={j: tuple(ms) for j, ms in modes.items()},
        renewable=tuple(avail[0][:nren]),
        nonrenewable=tuple(avail[0][nren:]),
    )


def to_mission(inst: MmInstance) -> Mission:
    """The instance as a Mission whose optimal objective equals the PSPLIB makespan."""
    first, last = min(inst.successors), max(inst.successors)  # the dummy source and sink
    real = [j for j in sorted(inst.successors) if j not in (first, last)]
    preds: dict[int, list[int]] = {j: [] for j in real}
    for j in real:
        for s in inst.successors[j]:
            if s in preds:
                preds[s].append(j)
    tasks = {}
    for j in real:
        recipes = []
        for k, mode in enumerate(inst.modes[j], start=1):
            needs = {f"R{i}": q for i, q in enumerate(mode.renewable, start=1) if q}
            needs[SITE] = 1
            consumes = {f"N{i}": float(q) for i, q in enumerate(mode.nonrenewable, start=1) if q}
            recipes.append(
                Recipe(name=f"mode{k}", needs=needs, duration=(mode.duration, mode.duration), consumes=consumes)
            )
        tasks[f"job{j}"] = Task(
            name=f"job{j}", recipes=tuple(recipes), after=tuple(f"job{p}" for p in sorted(preds[j]))
        )
    services = {f"R{i}": c for i, c in enumerate(inst.renewable, start=1)}
    services[SITE] = len(real)
    plant = Vehicle(
        name=PLANT,
        kind="rover",
        sysid=1,
        link="udpin://127.0.0.1:14550",
        start=PLANT,
        speed=1.0,
        services=services,
        consumables={f"N{i}": float(c) for i, c in enumerate(inst.nonrenewable, start=1)},
    )
    return Mission(
        name=inst.name,
        origin=Origin(lat=0.0, lon=0.0),
        weights=Weights(time=1.0, reward=0.0, cost=0.0),
        map=Map(points={PLANT: (0.0, 0.0)}),
        vehicles={PLANT: plant},
        tasks=tasks,
        source=inst.name,
    )


def load(path: str | Path) -> Mission:
    """Read a `.mm` file and convert it; raises BenchmarkDataError on unreadable or malformed files."""
    name, text = read_instance(path)
    return to_mission(parse_mm(text, name=name))
