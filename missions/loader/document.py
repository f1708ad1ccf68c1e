"""The whole file: its top-level keys and section sizes, origin, weights, the time grid, and the cycles
no section sees alone; `read_document` reads every section into a Mission."""

from __future__ import annotations

import math
from dataclasses import replace
from typing import Any

import networkx as nx

from missions.loader.areas import read_areas
from missions.loader.events import read_commands, read_events, read_reactions
from missions.loader.places import read_geofence, read_map, read_rally
from missions.loader.reader import Reader, show
from missions.loader.tasks import read_goals, read_tasks
from missions.loader.telemetry import read_telemetry
from missions.loader.vehicles import read_vehicles
from missions.model import Goal, Mission, Origin, Task, Weights, time_grid_ms, whole_ms
from missions.survey import expand_surveys

TOP_KEYS = {
    "mission",
    "origin",
    "weights",
    "map",
    "vehicles",
    "goals",
    "tasks",
    "events",
    "reactions",
    "commands",
    "resolution",
    "geofence",
    "rally",
    "areas",
    "telemetry",
}
MAX_RESOLUTION = 3600.0  # seconds: a coarser time grid is surely a mistake
MAX_GOAL_DEPTH = 100  # goals under goals


def read_document(rd: Reader, raw: Any, source: str) -> Mission | None:
    """Every section of the file; the Mission, or None when a problem was found (they are in `rd`)."""
    data = rd.mapping(raw, "", "a mapping with 'mission', 'vehicles', 'tasks'")
    rd.keys(data, TOP_KEYS, "")
    for required in ("mission", "vehicles", "tasks"):
        if required not in data and isinstance(raw, dict):
            rd.err("", f"missing required key '{required}'")
    if not _sizes(rd, data):
        return None  # a section past its limit: reading the rest would only take long
    name = rd.text(data.get("mission", "mission"), "mission") or "mission"
    origin = read_origin(rd, data.get("origin"))
    weights = read_weights(rd, data.get("weights"))
    mmap = read_map(rd, data.get("map"), origin)
    rd.raw_vehicles = raw_vehicles if isinstance(raw_vehicles := data.get("vehicles"), dict) else {}
    rd.raw_tasks = raw_tasks if isinstance(raw_tasks := data.get("tasks"), dict) else {}
    vehicles = read_vehicles(rd, data.get("vehicles"), mmap, origin)
    areas = read_areas(rd, data.get("areas"), origin)
    tasks = read_tasks(rd, data.get("tasks"), mmap, vehicles, areas)
    goals = read_goals(rd, data.get("goals"), tasks)
    events = read_events(rd, data.get("events"), tasks, vehicles)
    reactions = read_reactions(rd, data.get("reactions"))
    commands = read_commands(rd, data.get("commands"))
    geofence = read_geofence(rd, data.get("geofence"), "geofence", origin, mmap)
    rally = read_rally(rd, data.get("rally"), "rally", origin, mmap)
    telemetry = read_telemetry(rd, data.get("telemetry"), vehicles)
    check_precedence_cycles(rd, tasks)
    check_goal_cycles(rd, goals)
    resolution = _resolution(rd, data.get("resolution"), tasks) if "resolution" in data else None
    mission = Mission(
        name=name,
        origin=origin,
        weights=weights,
        map=mmap,
        vehicles=vehicles,
        tasks=tasks,
        goals=goals,
        events=events,
        reactions=reactions,
        commands=commands,
        source=source,
        resolution=resolution,
        geofence=geofence,
        rally=rally,
        areas=areas,
        telemetry=telemetry,
    )
    rd.partial = mission  # what did validate: the further checks see it even when others failed
    if rd.problems:
        return None
    mission = _surveys(rd, mission)
    if rd.problems:
        return None
    if resolution is None:
        grid = _derived_grid(rd, mission)
        if rd.problems:
            return None
        mission = replace(mission, resolution=grid)
    return replace(mission, warnings=tuple(rd.warnings))


def _surveys(rd: Reader, mission: Mission) -> Mission:
    """Survey tasks replaced by their pieces (missions.survey.expand); events may not name a survey task."""
    named = {n for n, t in mission.tasks.items() if t.survey is not None}
    for i, e in enumerate(mission.events):
        for key, names in (("task", [e.task]), ("alternative", list(e.alternative))):
            for n in names:
                if n in named:
                    rd.err(f"events[{i}].{key}", f"an event cannot name survey task '{n}' yet")
    if rd.problems:
        return mission
    expanded, problems = expand_surveys(mission)
    for path, message in problems:
        rd.err(path, message)
    return expanded


def _sizes(rd: Reader, data: dict[str, Any]) -> bool:
    """Whether every section keeps its size limit (`missions.limits`), each one past it a problem."""
    L = rd.limits
    mmap = raw_map if isinstance(raw_map := data.get("map"), dict) else {}
    sections = [
        (data.get("vehicles"), "vehicles", L.vehicles, "vehicles"),
        (data.get("tasks"), "tasks", L.tasks, "tasks"),
        (data.get("goals"), "goals", L.goals, "goals"),
        (data.get("events"), "events", L.events, "events"),
        (mmap.get("points"), "map.points", L.points, "points"),
        (mmap.get("roads"), "map.roads", L.roads, "roads"),
        (mmap.get("blocked"), "map.blocked", L.roads, "blocked roads"),
    ]
    ok = True
    for x, path, most, what in sections:
        if isinstance(x, dict | list):
            ok = rd.sized(x, path, most, what) and ok
    for name, t in (data.get("tasks") or {}).items() if isinstance(data.get("tasks"), dict) else ():
        if isinstance(t, dict) and isinstance(t.get("recipes"), list):
            ok = rd.sized(t["recipes"], f"tasks.{name}.recipes", L.recipes, "recipes") and ok
    return ok


def _resolution(rd: Reader, raw: Any, tasks: dict[str, Task]) -> float | None:
    """The `resolution:` key: the planner's time step. Bounds off its grid are rounded inward
    (an earliest time up, a latest time down), with a warning; a range with no grid point in it
    is refused, since no plan on that grid could keep it."""
    g = rd.number(raw, "resolution", positive=True)
    if g is None:
        return None
    ms = whole_ms(g)
    if ms is None or g > MAX_RESOLUTION:
        rd.err(
            "resolution",
            f"expected a time step in seconds, a whole number of milliseconds up to "
            f"{MAX_RESOLUTION:g}, got {show(raw)}",
        )
        return None
    for name, t in tasks.items():
        p = f"tasks.{name}"
        ranges = [(f"{p}.recipes[{i}].duration", "duration", r.duration) for i, r in enumerate(t.recipes)]
        ranges += [
            (f"{p}.window.{k}", f"window.{k}", w) for k, w in (("start", t.window.start), ("end", t.window.end)) if w
        ]
        for path, what, (lo, hi) in ranges:
            lo_t, hi_t = math.ceil(lo * 1000 / ms - 1e-6), math.floor(hi * 1000 / ms + 1e-6)
            if lo_t > hi_t:
                rd.err(
                    path,
                    f"{what} [{lo:g}, {hi:g}] holds no multiple of resolution {g:g} s; a plan "
                    f"on that grid cannot keep it (write a finer resolution, or widen it)",
                )
            elif abs(lo_t * ms - lo * 1000) > 1e-6 or abs(hi_t * ms - hi * 1000) > 1e-6:
                rd.warn(
                    path,
                    f"{what} [{lo:g}, {hi:g}] is planned as [{lo_t * ms / 1000:g}, "
                    f"{hi_t * ms / 1000:g}] on the {g:g} s grid (resolution)",
                )
        if t.max_latency is not None:
            kept = math.floor(t.max_latency * 1000 / ms + 1e-6) * ms
            if abs(kept - t.max_latency * 1000) > 1e-6:
                rd.warn(
                    f"{p}.max_latency",
                    f"max_latency {t.max_latency:g} is planned as {kept / 1000:g} s on the {g:g} s grid (resolution)",
                )
    return ms / 1000


def _derived_grid(rd: Reader, mission: Mission) -> float:
    """The time step when the file sets none: every time it writes lies on it (refused otherwise)."""
    for path, x in mission.time_values():
        if whole_ms(x) is None:
            rd.err(
                path,
                f"{x!r} s is finer than a millisecond, the planner's finest time step; write it "
                f"to the millisecond, or set a top-level 'resolution:' (bounds are then rounded "
                f"inward)",
            )
    return time_grid_ms(mission) / 1000


def read_origin(rd: Reader, raw: Any) -> Origin:
    d = rd.mapping(raw, "origin")
    rd.keys(d, {"lat", "lon", "alt"}, "origin")
    lat = rd.number(d.get("lat", 0.0), "origin.lat") or 0.0
    lon = rd.number(d.get("lon", 0.0), "origin.lon") or 0.0
    if not -90 <= lat <= 90:
        rd.err("origin.lat", f"latitude must be within [-90, 90] degrees, got {lat:g}")
        lat = 0.0
    if not -180 <= lon <= 180:
        rd.err("origin.lon", f"longitude must be within [-180, 180] degrees, got {lon:g}")
        lon = 0.0
    lo, hi = rd.limits.origin_alt
    alt = rd.number(d.get("alt", 0.0), "origin.alt", minimum=lo, maximum=hi, unit=" m") or 0.0
    return Origin(lat=lat, lon=lon, alt=alt)


def read_weights(rd: Reader, raw: Any) -> Weights:
    d = rd.mapping(raw, "weights")
    rd.keys(d, {"time", "reward", "cost"}, "weights")
    vals = {
        k: rd.number(d[k], f"weights.{k}", minimum=0, maximum=rd.limits.weight)
        for k in ("time", "reward", "cost")
        if k in d
    }
    return Weights(**{k: v for k, v in vals.items() if v is not None})


def check_precedence_cycles(rd: Reader, tasks: dict[str, Task]) -> None:
    g = nx.DiGraph((a, t.name) for t in tasks.values() for a in t.after if a in tasks)
    try:
        cycle = nx.find_cycle(g)
    except nx.NetworkXNoCycle:
        return
    names = [u for u, _ in cycle] + [cycle[0][0]]
    rd.err(f"tasks.{cycle[0][1]}.after", f"precedence cycle: {' -> '.join(names)}")


def check_goal_cycles(rd: Reader, goals: dict[str, Goal]) -> None:
    g = nx.DiGraph((name, c) for name, goal in goals.items() for c in goal.children if c in goals)
    try:
        cycle = nx.find_cycle(g)
    except nx.NetworkXNoCycle:
        # the planner and the plan's goal report walk the goal tree recursively: keep it shallow
        longest = nx.dag_longest_path(g) if g.number_of_edges() else []
        if len(longest) > MAX_GOAL_DEPTH:
            rd.err(
                f"goals.{longest[0]}",
                f"goals nested {len(longest)} deep ({' -> '.join(longest[:4])} …); "
                f"a goal tree is at most {MAX_GOAL_DEPTH} deep",
            )
        return
    names = [u for u, _ in cycle] + [cycle[0][0]]
    rd.err(f"goals.{cycle[0][0]}", f"goal cycle: {' -> '.join(names)}")
