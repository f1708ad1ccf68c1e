"""Seeded missions for the repair benchmark: regional subteams, with a witness plan feasible by construction.

The map has one region per ten tasks or so, each with a depot and a few sites joined by roads,
and a ring of roads between depots. Each region has its own team (two copters and a rover,
starting at its depot), which deploys together and regroups at its depot at the end; every vehicle does one thing at a time (a `busy` colour over all its
services), so every plan has a plan net. Tasks have alternative recipes, precedence chains inside
a region, loose deadlines and latencies around the witness, and some are optional.

The witness plan (`witness`) staffs each task with its first recipe from its region's team, one
task after the other, travelling between sites. `first_plan` solves each region on its own with
the planner (warm-started from the witness) and puts the regions together: a good first plan
that the whole-mission solver would take far longer to find.
"""

from __future__ import annotations

import math
import random
from collections.abc import Sequence
from dataclasses import dataclass, replace

from missions.errors import PlanningError
from missions.model import (
    Colour,
    Goal,
    Map,
    Mission,
    Origin,
    Recipe,
    Road,
    Task,
    Vehicle,
    Weights,
    Window,
)
from missions.planner import PlannerConfig, objective_value, plan
from missions.schedule import Schedule, ScheduledTask, Status, TravelLeg
from missions.travel import TravelModel

# kind -> recipes (needs, duration range, cost, reward); the first is the witness's
_KINDS: dict[str, tuple[tuple[dict[str, int], tuple[int, int], float, float], ...]] = {
    "photo": (({"cam_eo": 1}, (30, 45), 1.0, 2.0), ({"cam_ir": 1}, (20, 30), 1.5, 3.0)),
    "stereo": (({"cam_eo": 2}, (40, 60), 2.0, 4.0), ({"cam_eo": 1, "cam_ir": 1}, (40, 70), 2.5, 3.0)),
    "sample": (({"sampler": 1}, (40, 80), 2.0, 3.0), ({"cam_ir": 1, "radio": 1}, (60, 90), 3.0, 2.0)),
    "relay": (({"radio": 1}, (30, 60), 0.5, 1.0), ({"cam_eo": 1}, (40, 60), 1.0, 1.0)),
    "mark": (({"marker": 1}, (20, 40), 1.0, 2.0), ({"cam_eo": 1, "radio": 1}, (40, 60), 2.0, 2.0)),
}
# the team's joint tasks at its depot: all three to deploy, any two to regroup
_JOINT: dict[str, tuple[tuple[dict[str, int], tuple[int, int], float, float], ...]] = {
    "deploy": (({"radio": 3}, (10, 20), 0.0, 0.0),),
    "regroup": (({"radio": 2}, (10, 20), 0.0, 0.0),),
}
_SITES = 4  # sites per region, the depot first
_RING = 2500.0  # metres from the origin to each region's depot
_SPREAD = 400.0  # metres from a depot to its sites


@dataclass(frozen=True, kw_only=True)
class RepairCase:
    mission: Mission
    witness: Schedule


def _regions(n_tasks: int) -> int:
    return max(2, round(n_tasks / 10))


def _map(rng: random.Random, regions: int) -> Map:
    points: dict[str, tuple[float, float]] = {}
    roads: list[Road] = []
    for r in range(regions):
        ang = 2 * math.pi * r / regions
        cx, cy = _RING * math.cos(ang), _RING * math.sin(ang)
        names = [f"r{r}d"] + [f"r{r}s{i}" for i in range(1, _SITES)]
        points[names[0]] = (round(cx, 1), round(cy, 1))
        for n in names[1:]:
            a = rng.uniform(0, 2 * math.pi)
            d = rng.uniform(0.3, 1.0) * _SPREAD
            points[n] = (round(cx + d * math.cos(a), 1), round(cy + d * math.sin(a), 1))
        for i in range(len(names)):  # a ring of roads round the region
            roads.append(Road(a=names[i], b=names[(i + 1) % len(names)]))
    for r in range(regions):
        roads.append(Road(a=f"r{r}d", b=f"r{(r + 1) % regions}d"))
    return Map(points=points, roads=tuple(roads))


def _team(rng: random.Random, r: int) -> dict[str, Vehicle]:
    busy = (Colour(name="busy", capacity=1, uses=None),)
    out = {}
    for i in range(2):
        services = {"fly": 1, "cam_eo": 1, "radio": 1}
        if i == 0 or rng.random() < 0.5:
            services["cam_ir"] = 1
        out[f"r{r}uav{i + 1}"] = Vehicle(
            name=f"r{r}uav{i + 1}",
            kind="copter",
            sysid=0,
            link="udpin://127.0.0.1:14550",
            start=f"r{r}d",
            speed=rng.choice((8.0, 10.0, 12.0)),
            services=services,
            colours=busy,
            consumables={"battery": 0.0},
        )
    out[f"r{r}ugv"] = Vehicle(
        name=f"r{r}ugv",
        kind="rover",
        sysid=0,
        link="udpin://127.0.0.1:14550",
        start=f"r{r}d",
        speed=rng.choice((3.0, 4.0, 5.0)),
        services={"drive": 1, "sampler": 1, "marker": 1, "radio": 1, "cam_eo": 1},
        colours=busy,
    )
    return out


def generate(n_tasks: int, seed: int) -> RepairCase:
    """A feasible mission of about `n_tasks` tasks (deploy and regroup included) and its witness plan; the same
    for the same seed."""
    rng = random.Random(f"repair:{seed}:{n_tasks}")
    regions = _regions(n_tasks)
    the_map = _map(rng, regions)
    vehicles: dict[str, Vehicle] = {}
    for r in range(regions):
        vehicles.update(_team(rng, r))
    for i, name in enumerate(vehicles):  # sysids in order
        vehicles[name] = replace(vehicles[name], sysid=i + 1)
    empty = Mission(
        name=f"repair_t{n_tasks}_s{seed}",
        origin=Origin(lat=43.56, lon=1.47),
        weights=Weights(),
        map=the_map,
        vehicles=vehicles,
        tasks={},
    )
    travel = TravelModel(empty)
    free = {v: 0.0 for v in vehicles}
    pos = {v: vehicles[v].start for v in vehicles}
    battery = {v: 0.0 for v in vehicles}
    tasks: dict[str, Task] = {}
    entries: list[ScheduledTask] = []
    legs: list[TravelLeg] = []
    last: dict[int, str] = {}
    ends: dict[str, float] = {}
    jobs = _jobs(rng, regions, n_tasks)
    worked: dict[int, list[str]] = {}
    for name, r, at, kind in jobs:
        joint = kind in _JOINT
        options = _JOINT[kind] if joint else _KINDS[kind]
        needs, (dlo, _), _, _ = options[0]
        team = [v for v in vehicles if v.startswith(f"r{r}")]
        staff, ready = _staff(needs, team, vehicles, travel, free, pos, at, r)
        if kind == "deploy":
            after: tuple[str, ...] = ()
        elif kind == "regroup":
            after = tuple(worked.get(r, ()))
        elif r in last and rng.random() < 0.5:
            after = (last[r],)
        else:
            after = (f"deploy{r}",)
        ready = max([ready, *(ends[p] for p in after)])
        start = float(math.ceil(ready))
        end = start + dlo
        legs += _move(staff, vehicles, travel, free, pos, at, end)
        for vn in staff:
            if vehicles[vn].kind == "copter":
                battery[vn] += dlo
        entries.append(ScheduledTask(task=name, recipe=f"{kind}1", start=start, end=end, agents=staff, at=at))
        ends[name] = end
        if not joint:
            last[r] = name
            worked.setdefault(r, []).append(name)
        optional = not joint and rng.random() < 0.15
        window = Window(end=(0.0, float(math.ceil(end * 1.3 + 600)))) if not joint and rng.random() < 0.25 else Window()
        recipes = _recipes(kind, options, optional)
        tasks[name] = Task(name=name, recipes=recipes, at=at, after=after, window=window, optional=optional)
    _latencies(rng, tasks, entries, ends)
    # budgets: the witness's consumption of its first recipes, with room for the dearest alternative
    for vn, v in vehicles.items():
        if v.consumables:
            vehicles[vn] = replace(v, consumables={"battery": float(math.ceil(battery[vn] * 2 + 200))})
    goals = {"mission": Goal(name="mission", op="all", children=tuple(n for n, t in tasks.items() if not t.optional))}
    mission = Mission(
        name=empty.name,
        origin=empty.origin,
        weights=Weights(time=1.0, reward=1.0, cost=1.0),
        map=the_map,
        vehicles=vehicles,
        tasks=tasks,
        goals=goals,
        source=empty.name,
    )
    return RepairCase(mission=mission, witness=_witness(mission, entries, legs))


def _jobs(rng: random.Random, regions: int, n_tasks: int) -> list[tuple[str, int, str, str]]:
    """(name, region, point, kind): each team deploys together at its depot, works, then regroups there."""
    regular = max(regions, n_tasks - 2 * regions)
    jobs = [(f"deploy{r}", r, f"r{r}d", "deploy") for r in range(regions)]
    for k in range(regular):
        r = k % regions
        jobs.append(
            (
                f"t{k + 1:03d}",
                r,
                rng.choice([f"r{r}d"] + [f"r{r}s{i}" for i in range(1, _SITES)]),
                rng.choice(sorted(_KINDS)),
            )
        )
    jobs += [(f"regroup{r}", r, f"r{r}d", "regroup") for r in range(regions)]
    return jobs


def _recipes(
    kind: str, options: Sequence[tuple[dict[str, int], tuple[int, int], float, float]], optional: bool
) -> tuple[Recipe, ...]:
    """The recipes of a job of this kind; an optional one pays three times the reward."""
    return tuple(
        Recipe(
            name=f"{kind}{i + 1}",
            needs=dict(n),
            duration=(float(lo), float(hi)),
            cost=c,
            reward=rw * (3.0 if optional else 1.0),
            consumes={"battery": float(lo)} if any(s in n for s in ("cam_eo", "cam_ir")) else {},
        )
        for i, (n, (lo, hi), c, rw) in enumerate(options)
    )


def _latencies(
    rng: random.Random, tasks: dict[str, Task], entries: list[ScheduledTask], ends: dict[str, float]
) -> None:
    """A loose max_latency on some links, above the witness gap (in place)."""
    succ: dict[str, list[str]] = {}
    for t in tasks.values():
        for p in t.after:
            succ.setdefault(p, []).append(t.name)
    for name, t in list(tasks.items()):
        if name in succ and rng.random() < 0.3:
            gap = max(next(e.start for e in entries if e.task == s) for s in succ[name]) - ends[name]
            tasks[name] = replace(t, max_latency=float(math.ceil(gap + 600)))


def _staff(
    needs: dict[str, int],
    team: list[str],
    vehicles: dict[str, Vehicle],
    travel: TravelModel,
    free: dict[str, float],
    pos: dict[str, str],
    at: str,
    r: int,
) -> tuple[dict[str, dict[str, int]], float]:
    """The witness recipe staffed from the region's team: each unit by the vehicle there first; and when."""
    staff: dict[str, dict[str, int]] = {}
    ready = 0.0
    for service, units in needs.items():
        for _ in range(units):
            best = None
            for vn in team:
                if vn in staff or not vehicles[vn].services.get(service):
                    continue
                t = free[vn] + (travel.seconds(vehicles[vn], pos[vn], at) or 0.0)
                if best is None or t < best[0]:
                    best = (t, vn)
            assert best is not None, f"region {r} cannot staff {service}"  # every team has each service twice
            ready = max(ready, best[0])
            staff[best[1]] = {service: 1}
    return staff, ready


def _move(
    staff: dict[str, dict[str, int]],
    vehicles: dict[str, Vehicle],
    travel: TravelModel,
    free: dict[str, float],
    pos: dict[str, str],
    at: str,
    end: float,
) -> list[TravelLeg]:
    """The witness legs of the staff to `at`; each is then free there at `end`."""
    legs = []
    for vn in staff:
        if pos[vn] != at:
            route = travel.route(vehicles[vn], pos[vn], at)
            secs = travel.seconds(vehicles[vn], pos[vn], at)
            assert route is not None and secs is not None, f"{vn} cannot reach {at}: the generator's map is connected"
            legs.append(
                TravelLeg(
                    agent=vn, origin=pos[vn], to=at, start=free[vn], end=round(free[vn] + secs, 3), path=route.path
                )
            )
        free[vn], pos[vn] = end, at
    return legs


def _witness(mission: Mission, entries: list[ScheduledTask], legs: list[TravelLeg]) -> Schedule:
    """The witness plan the generator staffed, as a feasible schedule."""
    entries.sort(key=lambda e: (e.start, e.end, e.task))
    makespan = max(e.end for e in entries)
    return Schedule(
        mission=mission.name,
        status="feasible",
        objective=objective_value(mission, entries, makespan),
        makespan=makespan,
        solve_seconds=0.0,
        tasks=tuple(entries),
        travel=tuple(sorted(legs, key=lambda leg: (leg.start, leg.agent))),
    )


def first_plan(case: RepairCase, config: PlannerConfig) -> Schedule:
    """Each region planned alone with its own team (its witness part where the planner finds nothing), merged;
    then each region again, free to use the slack the slowest region leaves it.

    Only the latest region's end counts in the mission's makespan: alone, a region that finishes
    early drops optional tasks that the mission would do for free (generated 100 tasks: a
    whole-team replan after any failure gained 10-20 % by adding them, whatever the failure). The
    second pass plans each region for reward and cost alone, every task ending by that makespan.
    """
    m, witness = case.mission, case.witness
    regions = sorted({v.start for v in m.vehicles.values()})
    parts: dict[str, tuple[Mission, Schedule]] = {}
    statuses: set[str] = set()  # the regions' solve statuses, or 'witness' where a solve failed
    for depot in regions:
        prefix = depot[:-1]  # "r3d" -> "r3"
        team = {n: v for n, v in m.vehicles.items() if v.start == depot}
        mine = {n: t for n, t in m.tasks.items() if t.at and t.at.startswith(prefix) and t.at[len(prefix)] in "ds"}
        part = replace(
            witness,
            tasks=tuple(t for t in witness.tasks if t.task in mine),
            travel=tuple(leg for leg in witness.travel if leg.agent in team),
        )
        sub = replace(
            m,
            name=f"{m.name} {prefix}",
            tasks=mine,
            vehicles=team,
            goals={
                "mission": Goal(name="mission", op="all", children=tuple(n for n, t in mine.items() if not t.optional))
            },
        )
        try:
            part = plan(sub, config, hint=part)
            statuses.add(part.status)
        except PlanningError:
            statuses.add("witness")
        parts[depot] = (sub, part)
    makespan = max(p.makespan for _, p in parts.values())
    for depot, (sub, part) in parts.items():
        if part.makespan >= makespan:
            continue
        by_then = {
            n: replace(
                t,
                window=replace(
                    t.window,
                    end=(
                        t.window.end[0] if t.window.end else 0.0,
                        min(t.window.end[1] if t.window.end else makespan, makespan),
                    ),
                ),
            )
            for n, t in sub.tasks.items()
        }
        slack = replace(sub, tasks=by_then, weights=replace(sub.weights, time=0.0))
        try:
            better = plan(slack, config, hint=part)
        except PlanningError:
            continue
        if objective_value(slack, better.tasks, better.makespan) < objective_value(slack, part.tasks, part.makespan):
            parts[depot] = (sub, better)
    tasks = sorted((t for _, p in parts.values() for t in p.tasks), key=lambda e: (e.start, e.end, e.task))
    legs = [leg for _, p in parts.values() for leg in p.travel]
    makespan = max(e.end for e in tasks)
    status: Status = "optimal" if statuses == {"optimal"} else "feasible"
    return Schedule(
        mission=m.name,
        status=status,
        objective=objective_value(m, tasks, makespan),
        makespan=makespan,
        solve_seconds=0.0,
        tasks=tuple(tasks),
        dropped=tuple(sorted(set(m.tasks) - {t.task for t in tasks})),
        travel=tuple(sorted(legs, key=lambda leg: (leg.start, leg.agent))),
        stats={"regions": statuses},
    )
