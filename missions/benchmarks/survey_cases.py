"""Seeded survey cases for `gcs bench survey`: a concave area with holes, 2–8 copters of unequal speed and
footprint at a base outside it, and what the rivals and the lower bound make of it.

Rivals: QGroundControl's Survey flies the area with one vehicle (the one that finishes soonest, its own
footprint); Mission Planner's Grid makes one pattern (with the smallest footprint, so that every vehicle's
photos cover) and cuts it into equal waypoint counts (whole rows), one share per vehicle.

Lower bound: vehicle v reaches the area after τ_v (straight to its nearest point) and flies the whole area
alone in W_v seconds (one pattern of its own lanes over the whole area, not over the planner's pieces, so
the bound does not move with the cut). Sharing the area fractionally, x_v ≥ 0 with Σ_v x_v = 1, a plan of
makespan T needs x_v × W_v ≤ max(0, T − τ_v) for every v; the bound is the least such T (an LP, no travel
between shares). With n equal vehicles and no transit it is Σ pattern time ÷ n; it is never below the
shortest transit.
"""

from __future__ import annotations

import itertools
import math
import random
from dataclasses import dataclass

from ortools.linear_solver import pywraplp
from shapely.geometry import Point, Polygon

from missions.model import Area, Footprint, Goal, Map, Mission, Origin, Recipe, Survey, Task, Vehicle, Weights
from missions.schedule import Schedule
from missions.survey.camera import lane_spacing, photo_distance
from missions.survey.coverage import covered_fraction
from missions.survey.expand import expand_surveys
from missions.survey.geometry import region, to_lane_frame
from missions.survey.lanes import Pattern, band_rows, pattern
from missions.survey.pieces import Layout, layout_of
from missions.survey.runs import piece_patterns, runs_of

SERVICE = "cam"


@dataclass(frozen=True, kw_only=True)
class SurveyCase:
    seed: int
    mission: Mission  # expanded: its survey task `map` is pieces


def generate(seed: int, vehicles: int | None = None) -> SurveyCase:
    """Case `seed`: a star-shaped (concave) area of 8–12 vertices, 0–2 holes, 2–8 copters."""
    rng = random.Random(seed)
    n = vehicles or rng.randint(2, 8)
    ring = _star(rng, rng.randint(8, 12), rng.uniform(250, 450))
    shell = Polygon(ring)
    holes: list[tuple[tuple[float, float], ...]] = []
    for _ in range(rng.randint(0, 2)):
        for _ in range(50):
            c = (rng.uniform(-200, 200), rng.uniform(-200, 200))
            hole = _star(rng, 6, rng.uniform(25, 60), centre=c, concave=0.2)
            if shell.buffer(-20).contains(Polygon(hole)) and all(
                Polygon(h).distance(Polygon(hole)) > 20 for h in holes
            ):
                holes.append(hole)
                break
    area = Area(name="field", polygon=ring, holes=tuple(holes))
    base = (shell.bounds[0] - 150.0, shell.bounds[1] - 150.0)
    fleet = {}
    for i in range(n):
        across = rng.uniform(30, 80)
        fleet[f"v{i + 1}"] = Vehicle(
            name=f"v{i + 1}",
            kind="copter",
            sysid=i + 1,
            link="udpin://127.0.0.1:14550",
            start="base",
            speed=round(rng.uniform(6, 15), 1),
            services={"fly": 1, SERVICE: 1},
            sensors={SERVICE: Footprint(across=round(across, 1), along=round(across * 0.75, 1))},
        )
    survey = Survey(area="field", service=SERVICE, side=0.2, front=0.3, angle=float(rng.randrange(0, 180, 15)))
    task = Task(
        name="map", recipes=(Recipe(name="eo", needs={"fly": 1, SERVICE: 1}, duration=(0.0, 0.0)),), survey=survey
    )
    mission = Mission(
        name=f"survey-{seed}",
        origin=Origin(lat=43.565, lon=1.474),
        weights=Weights(time=1.0, reward=0.0, cost=0.0),
        map=Map(points={"base": base}),
        vehicles=fleet,
        tasks={"map": task},
        areas={"field": area},
        goals={"all": Goal(name="all", op="all", children=("map",))},
        resolution=1.0,
    )
    expanded, problems = expand_surveys(mission)
    assert not problems, problems
    return SurveyCase(seed=seed, mission=expanded)


def _star(rng: random.Random, k: int, radius: float, centre=(0.0, 0.0), concave: float = 0.45):
    angles = sorted(rng.uniform(0, 2 * math.pi) for _ in range(k))
    out = []
    for a in angles:
        r = radius * rng.uniform(1 - concave, 1.0)
        out.append((round(centre[0] + r * math.cos(a), 1), round(centre[1] + r * math.sin(a), 1)))
    return tuple(out)


def transit(mission: Mission, vehicle: str, to: tuple[float, float] | None = None) -> float:
    """Seconds from the vehicle's start straight to `to`, else to the area's nearest point."""
    v = mission.vehicles[vehicle]
    start = mission.map.points[v.start]
    if to is not None:
        return math.dist(start, to) / v.speed
    return region(mission.areas["field"]).distance(Point(start)) / v.speed


def lower_bound(mission: Mission, layout: Layout) -> float:
    """The least T at which the area can be shared out fractionally within each vehicle's time left after
    its transit (see the module's docstring): bisection on T over a feasibility LP (GLOP)."""
    legs = {f.name: transit(mission, f.name) for f in layout.flyers}
    whole = {f.name: whole_pattern(layout, f.name).length / f.speed for f in layout.flyers}
    lo, hi = min(legs.values()), min(legs[v] + whole[v] for v in legs)
    while hi - lo > 1e-3 * hi:
        mid = (lo + hi) / 2
        if _shares_fit(whole, {v: max(0.0, mid - t) for v, t in legs.items()}):
            hi = mid
        else:
            lo = mid
    return hi


def whole_pattern(layout: Layout, vehicle: str) -> Pattern:
    """The vehicle's own back-and-forth over the whole area (rows from one side to the other)."""
    s, f = layout.survey, layout.flyer(vehicle)
    shape = to_lane_frame(region(layout.area), s.angle)
    holes = Polygon(shape.exterior).difference(shape) if shape.interiors else None
    rows = band_rows(shape, holes, shape.bounds[1], shape.bounds[3], lane_spacing(f.footprint, s.side))
    return pattern(rows, photo_distance(f.footprint, s.front), s.turnaround, s.angle)


def _shares_fit(whole: dict[str, float], left: dict[str, float]) -> bool:
    """Whether fractions x[v] (Σ_v x = 1) fit x[v] × whole[v] ≤ left[v]."""
    lp = pywraplp.Solver.CreateSolver("GLOP")
    x = {v: lp.NumVar(0.0, 1.0, f"x{v}") for v in left}
    lp.Add(sum(x.values()) == 1.0)
    for v, cap in left.items():
        lp.Add(x[v] * whole[v] <= cap)
    return lp.Solve() == pywraplp.Solver.OPTIMAL


def flown(mission: Mission, schedule: Schedule) -> float:
    """The makespan the vehicles fly without waiting: each from its start through its runs' paths in order."""
    lay = layout_of(mission, "map")
    finish = 0.0
    runs = sorted(
        ((r[0].start, i, r) for i, r in enumerate(runs_of(mission, schedule.tasks)["map"])), key=lambda x: x[:2]
    )
    here: dict[str, tuple[float, float]] = {}
    clock: dict[str, float] = {}
    for _, _, run in runs:
        name = next(iter(run[0].agents))
        v = mission.vehicles[name]
        ks = [mission.tasks[st.task].piece[1] for st in run]  # type: ignore[index]
        path = [pt for p in piece_patterns(lay, name, ks) for pt in p.path]
        at = here.get(name, mission.map.points[v.start])
        clock[name] = clock.get(name, 0.0) + (math.dist(at, path[0]) + _length(path)) / v.speed
        here[name] = path[-1]
        finish = max(finish, clock[name])
    return finish


def _length(path: list[tuple[float, float]]) -> float:
    return sum(math.dist(a, b) for a, b in itertools.pairwise(path))


def one_vehicle(mission: Mission, layout: Layout) -> tuple[float, float]:
    """QGC: the one vehicle that finishes soonest flies it all; (makespan, covered)."""
    best = None
    for f in layout.flyers:
        p = layout.pattern(f.name, [k.index for k in layout.pieces])
        t = transit(mission, f.name, p.path[0]) + p.length / f.speed
        if best is None or t < best[0]:
            best = (t, p, f.footprint)
    assert best is not None
    return best[0], covered_fraction(layout.area, [(ph, best[2]) for ph in best[1].photos()])


def equal_waypoints(mission: Mission, layout: Layout) -> tuple[float, float]:
    """Mission Planner: one grid of the smallest footprint cut into equal row counts, one share per vehicle."""
    s = layout.survey
    small = min(layout.flyers, key=lambda f: lane_spacing(f.footprint, s.side))
    shape = to_lane_frame(region(layout.area), s.angle)
    holes = Polygon(shape.exterior).difference(shape) if shape.interiors else None
    rows = band_rows(shape, holes, shape.bounds[1], shape.bounds[3], lane_spacing(small.footprint, s.side))
    n = len(layout.flyers)
    trigger = photo_distance(small.footprint, s.front)
    worst, shots = 0.0, []
    for i, f in enumerate(layout.flyers):
        share = rows[len(rows) * i // n : len(rows) * (i + 1) // n]
        if not share:
            continue
        p: Pattern = pattern(share, trigger, s.turnaround, s.angle)
        worst = max(worst, transit(mission, f.name, p.path[0]) + p.length / f.speed)
        shots += [(ph, small.footprint) for ph in p.photos()]
    return worst, covered_fraction(layout.area, shots)


def layout(case: SurveyCase) -> Layout:
    return layout_of(case.mission, "map")
