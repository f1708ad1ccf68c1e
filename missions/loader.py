"""Load and validate `mission.yaml`: every mistake reported at once, with its key path and line."""

from __future__ import annotations

import math
import re
import reprlib
from collections.abc import Callable, Iterable, Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any

import networkx as nx

from missions import safe_yaml
from missions.errors import MissionFileError, Problem
from missions.limits import LIMITS, Limits
from missions.model import (
    Colour,
    Event,
    FenceZone,
    Goal,
    Map,
    Mission,
    Origin,
    RallyPoint,
    Recipe,
    Road,
    ServiceCommand,
    Task,
    Vehicle,
    Weights,
    Window,
    time_grid_ms,
    whole_ms,
)

KINDS = ("copter", "rover")
EVENT_KINDS = ("predicted", "identified", "unidentified")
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
}
VEHICLE_KEYS = {
    "kind",
    "sysid",
    "link",
    "start",
    "speed",
    "services",
    "colours",
    "consumables",
    "payloads",
    "altitude",
    "geofence",
    "rally",
    "firmware",
}
FIRMWARES = ("ardupilot", "px4")  # a vehicle's `firmware:`; else it is known from its HEARTBEAT
TASK_KEYS = {"at", "after", "max_latency", "window", "optional", "recipes"}
RECIPE_KEYS = {"name", "needs", "duration", "reward", "cost", "consumes"}
LINK_SCHEMES = ("udpin", "udpout", "tcp", "serial")  # what vehicles.link opens (transport.parse_url)
_PORT = re.compile(r"[0-9]{1,6}")
MAX_RESOLUTION = 3600.0  # seconds: a coarser time grid is surely a mistake
MAX_NAME = 200  # characters in a name (a task, a point, a service): names end up in messages and MAVLink text
MAX_GOAL_DEPTH = 100  # goals under goals
MAX_ENTRIES = 1_000  # services, colours, consumables of a vehicle; needs of a recipe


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


# A further check of a built mission: (key path, message) for each problem (see load_mission).
MissionCheck = Callable[[Mission], Iterable[tuple[str, str]]]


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
    v = _Validator(lines, limits)
    mission = v.mission(data, source)
    checked = mission if mission is not None else v.partial
    if checked is not None:  # every problem at once: the vehicles layer's too
        for check in checks:
            for path, message in check(checked):
                v.err(path, message)
    if v.problems:
        raise MissionFileError(source, v.problems)
    assert mission is not None
    return mission


_join = safe_yaml.join


def _type_name(x: Any) -> str:
    return {
        dict: "a mapping",
        list: "a list",
        str: "text",
        bool: "true/false",
        int: "a number",
        float: "a number",
        type(None): "nothing",
    }.get(type(x), type(x).__name__)


_REPR = reprlib.Repr()
_REPR.maxstring = _REPR.maxother = 60
_REPR.maxlist = _REPR.maxdict = 6
_REPR.maxlevel = 3


def _show(x: Any) -> str:
    """A value as the file wrote it, cut short: an error message never repeats a 10 MB list."""
    return _REPR.repr(x)


def _bound(x: float) -> str:
    """A bound as people write it: 604,800 and 1,000,000, 0.1, 3.4e+38."""
    return f"{int(x):,}" if float(x).is_integer() and abs(x) < 1e15 else f"{x:g}"


def _cut(x: Any, most: int = 80) -> str:
    text = str(x)
    return text if len(text) <= most else text[:most] + f"… ({len(text):,} characters)"


def _close(word: str, options: set[str] | list[str]) -> str:
    import difflib

    if len(options) > 2_000:  # difflib compares with each: seconds for a 400,000-point map
        return ""
    near = difflib.get_close_matches(str(word), list(options), n=1)
    return f" (did you mean '{near[0]}'?)" if near else ""


def _some(names: Iterable[str], most: int = 10) -> str:
    """A few names of a long list, and how many more."""
    names = list(names)
    shown = ", ".join(map(str, names[:most]))
    return shown + (f" and {len(names) - most:,} more" if len(names) > most else "") if names else "none"


def _looks_numeric(x: Any) -> bool:
    if not isinstance(x, str):
        return False
    try:
        float(x.replace("_", ""))
    except ValueError:
        return False
    return True


EARTH_RADIUS = 6_378_137.0  # m, WGS-84, as vehicles.geo converts the local frame


def _latlon(origin: Origin, east: float, north: float) -> tuple[float, float]:
    """Where vehicles.geo.to_latlon puts a point (flat earth around origin); the loader refuses the
    points it would put off the globe (latitude 223 degrees; any east offset at a pole)."""
    lat = origin.lat + math.degrees(north / EARTH_RADIUS)
    cos = math.cos(math.radians(origin.lat))
    lon = origin.lon + (math.degrees(east / (EARTH_RADIUS * cos)) if cos > 1e-9 else (math.inf if east else 0.0))
    return lat, lon


def link_problem(url: Any) -> str | None:
    """What is wrong with a vehicle's link URL, or None; the rules of vehicles.link.transport.parse_url
    (which the loader may not import), and a port within 1..65535."""
    forms = "udpin://HOST:PORT, udpout://HOST:PORT, tcp://HOST:PORT or serial://DEVICE:BAUD"
    if not isinstance(url, str):
        return f"expected a link URL ({forms}), got {_type_name(url)} {_show(url)}"
    scheme, sep, rest = url.partition("://")
    if not sep or scheme not in LINK_SCHEMES:
        return f"expected a link URL ({forms}), got {_show(url)}"
    if scheme == "serial":
        device, _, baud = rest.rpartition(":")
        if not device or not _PORT.fullmatch(baud) or int(baud) == 0:
            return f"expected serial://DEVICE:BAUD, e.g. serial:///dev/ttyUSB0:57600, got {_show(url)}"
        return None
    if rest.startswith("["):  # [IPv6]:PORT
        host, close, port = rest[1:].partition("]")
        sep = ":" if close and port.startswith(":") else ""
        port = port[1:]
    else:
        host, sep, port = rest.rpartition(":")
    if not sep or not host or any(c.isspace() or c in "/?#@[]" for c in host):
        return f"expected {scheme}://HOST:PORT, got {_show(url)}"
    if not _PORT.fullmatch(port):
        return f"the port must be a number within 1..65535, got {_show(port)} in {_show(url)}"
    if not 1 <= int(port) <= 65535:
        return f"the port must be within 1..65535, got {int(port)} in {_show(url)}"
    return None


class _Validator:
    """Walks the raw data, collecting problems; builds model values where the data allows."""

    def __init__(self, lines: dict[str, int], limits: Limits = LIMITS) -> None:
        self.lines = lines
        self.limits = limits
        self.problems: list[Problem] = []
        self.warnings: list[Problem] = []
        self.partial: Mission | None = None  # the mission as far as it validated (for further checks)

    def _problem(self, path: str, message: str) -> Problem:
        return Problem(path=path, message=message, line=safe_yaml.line_of(self.lines, path))

    def err(self, path: str, message: str) -> None:
        self.problems.append(self._problem(path, message))

    def warn(self, path: str, message: str) -> None:
        """Accepted, but the operator should know (the CLI prints these on stderr)."""
        self.warnings.append(self._problem(path, message))

    # --- small typed readers -------------------------------------------------------------
    def mapping(self, x: Any, path: str, what: str = "a mapping") -> dict[str, Any]:
        if x is None:
            return {}
        if not isinstance(x, dict):
            self.err(path, f"expected {what}, got {_type_name(x)}")
            return {}
        return x

    def sized(self, x: dict[Any, Any] | list[Any], path: str, most: int, what: str) -> bool:
        """Whether a section keeps its size limit (else one problem, and the section is not read)."""
        if len(x) > most:
            self.err(path, f"{len(x):,} {what}; a mission file has at most {most:,} (the loader's limit)")
            return False
        return True

    def keys(self, x: dict[str, Any], allowed: set[str], path: str) -> None:
        for k in x:
            if k not in allowed:
                self.err(
                    _join(path, k),
                    f"unknown key '{_cut(k)}'{_close(k, allowed)}; expected one of {', '.join(sorted(allowed))}",
                )

    def number(
        self,
        x: Any,
        path: str,
        *,
        minimum: float | None = None,
        integer: bool = False,
        positive: bool = False,
        maximum: float | None = None,
        unit: str = "",
    ) -> float | None:
        """A finite number within its bounds; `unit` (e.g. " s") is said with them."""
        if isinstance(x, bool) or not isinstance(x, int | float) or (isinstance(x, float) and not math.isfinite(x)):
            hint = ""
            if _looks_numeric(x):  # YAML 1.1 reads 1e5 (no dot, no sign after e) as text
                hint = " (YAML reads it as text: write it with a dot and a signed exponent, e.g. 1.0e+5, or in full)"
            self.err(
                path, f"expected {'a whole number' if integer else 'a number'}, got {_type_name(x)} {_show(x)}{hint}"
            )
            return None
        if integer and not float(x).is_integer():
            self.err(path, f"expected a whole number, got {x!r}")
            return None
        if positive and x <= 0:
            self.err(path, f"must be greater than 0{unit}, got {x:g}")
            return None
        if minimum is not None and x < minimum:
            self.err(path, f"must be at least {_bound(minimum)}{unit}, got {x:g}")
            return None
        if maximum is not None and x > maximum:
            self.err(path, f"must be at most {_bound(maximum)}{unit}, got {x:g}")
            return None
        return int(x) if integer else float(x)

    def seconds(self, x: Any, path: str) -> float | None:
        """A time in seconds: a duration, a window bound, a latency."""
        return self.number(x, path, minimum=0, maximum=self.limits.seconds, unit=" s")

    def text(self, x: Any, path: str) -> str | None:
        if not isinstance(x, str) or not x:
            self.err(path, f"expected a name, got {_type_name(x)} {_show(x)}")
            return None
        if len(x) > MAX_NAME:
            self.err(path, f"a name is at most {MAX_NAME} characters, got {len(x):,}")
            return None
        return x

    def name_list(self, x: Any, path: str) -> list[str]:
        if x is None:
            return []
        if isinstance(x, str):
            x = [x]
        if not isinstance(x, list):
            self.err(path, f"expected a list of names, got {_type_name(x)}")
            return []
        out = []
        for i, item in enumerate(x):
            s = self.text(item, _join(path, i))
            if s is not None:
                out.append(s)
        return out

    def interval(self, x: Any, path: str) -> tuple[float, float] | None:
        if isinstance(x, int | float) and not isinstance(x, bool):
            v = self.seconds(x, path)
            return None if v is None else (v, v)
        if not isinstance(x, list) or len(x) != 2:
            self.err(path, f"expected [min, max], got {_type_name(x)} {_show(x)}")
            return None
        lo = self.seconds(x[0], _join(path, 0))
        hi = self.seconds(x[1], _join(path, 1))
        if lo is None or hi is None:
            return None
        if lo > hi:
            self.err(path, f"min {lo:g} is greater than max {hi:g}")
            return None
        return (lo, hi)

    def units(self, x: Any, path: str, *, integer: bool, allow_zero: bool = False) -> dict[str, Any]:
        """Service units (whole, > 0) or amounts of consumables (>= 0), each within its limit."""
        out: dict[str, Any] = {}
        most = self.limits.units if integer else self.limits.consumable
        d = self.mapping(x, path, "a mapping of name -> amount")
        if not self.sized(d, path, MAX_ENTRIES, "entries"):
            return out
        for k, n in d.items():
            v = self.number(
                n,
                _join(path, k),
                integer=integer,
                minimum=0 if allow_zero else None,
                positive=not allow_zero,
                maximum=most,
            )
            if v is not None:
                out[str(k)] = v
        return out

    # --- sections ------------------------------------------------------------------------
    def mission(self, raw: Any, source: str) -> Mission | None:
        data = self.mapping(raw, "", "a mapping with 'mission', 'vehicles', 'tasks'")
        self.keys(data, TOP_KEYS, "")
        for required in ("mission", "vehicles", "tasks"):
            if required not in data and isinstance(raw, dict):
                self.err("", f"missing required key '{required}'")
        if not self.sizes(data):
            return None  # a section past its limit: reading the rest would only take long
        name = self.text(data.get("mission", "mission"), "mission") or "mission"
        origin = self.origin(data.get("origin"))
        self.origin_ = origin
        weights = self.weights(data.get("weights"))
        mmap = self.map(data.get("map"), origin)
        self.mmap_ = mmap
        self.raw_vehicles = data.get("vehicles") if isinstance(data.get("vehicles"), dict) else {}
        self.raw_tasks = data.get("tasks") if isinstance(data.get("tasks"), dict) else {}
        vehicles = self.vehicles(data.get("vehicles"), mmap)
        tasks = self.tasks(data.get("tasks"), mmap, vehicles)
        goals = self.goals(data.get("goals"), tasks)
        events = self.events(data.get("events"), tasks, vehicles)
        reactions = self.reactions(data.get("reactions"))
        commands = self.commands(data.get("commands"))
        geofence = self.geofence(data.get("geofence"), "geofence", origin, mmap)
        rally = self.rally(data.get("rally"), "rally", origin, mmap)
        self.check_precedence_cycles(tasks)
        self.check_goal_cycles(goals)
        resolution = self.resolution(data.get("resolution"), tasks) if "resolution" in data else None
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
        )
        self.partial = mission  # what did validate: the further checks see it even when others failed
        if self.problems:
            return None
        if resolution is None:
            grid = self.derived_grid(mission)
            if self.problems:
                return None
            mission = replace(mission, resolution=grid)
        return replace(mission, warnings=tuple(self.warnings))

    def sizes(self, data: dict[str, Any]) -> bool:
        """Whether every section keeps its size limit (`missions.limits`), each one past it a problem."""
        L = self.limits
        mmap = data.get("map") if isinstance(data.get("map"), dict) else {}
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
                ok = self.sized(x, path, most, what) and ok
        for name, t in (data.get("tasks") or {}).items() if isinstance(data.get("tasks"), dict) else ():
            if isinstance(t, dict) and isinstance(t.get("recipes"), list):
                ok = self.sized(t["recipes"], f"tasks.{name}.recipes", L.recipes, "recipes") and ok
        return ok

    def resolution(self, raw: Any, tasks: dict[str, Task]) -> float | None:
        """The `resolution:` key: the planner's time step. Bounds off its grid are rounded inward
        (an earliest time up, a latest time down), with a warning; a range with no grid point in it
        is refused, since no plan on that grid could keep it."""
        g = self.number(raw, "resolution", positive=True)
        if g is None:
            return None
        ms = whole_ms(g)
        if ms is None or g > MAX_RESOLUTION:
            self.err(
                "resolution",
                f"expected a time step in seconds, a whole number of milliseconds up to "
                f"{MAX_RESOLUTION:g}, got {_show(raw)}",
            )
            return None
        for name, t in tasks.items():
            p = f"tasks.{name}"
            ranges = [(f"{p}.recipes[{i}].duration", "duration", r.duration) for i, r in enumerate(t.recipes)]
            ranges += [
                (f"{p}.window.{k}", f"window.{k}", w)
                for k, w in (("start", t.window.start), ("end", t.window.end))
                if w
            ]
            for path, what, (lo, hi) in ranges:
                lo_t, hi_t = math.ceil(lo * 1000 / ms - 1e-6), math.floor(hi * 1000 / ms + 1e-6)
                if lo_t > hi_t:
                    self.err(
                        path,
                        f"{what} [{lo:g}, {hi:g}] holds no multiple of resolution {g:g} s; a plan "
                        f"on that grid cannot keep it (write a finer resolution, or widen it)",
                    )
                elif abs(lo_t * ms - lo * 1000) > 1e-6 or abs(hi_t * ms - hi * 1000) > 1e-6:
                    self.warn(
                        path,
                        f"{what} [{lo:g}, {hi:g}] is planned as [{lo_t * ms / 1000:g}, "
                        f"{hi_t * ms / 1000:g}] on the {g:g} s grid (resolution)",
                    )
            if t.max_latency is not None:
                kept = math.floor(t.max_latency * 1000 / ms + 1e-6) * ms
                if abs(kept - t.max_latency * 1000) > 1e-6:
                    self.warn(
                        f"{p}.max_latency",
                        f"max_latency {t.max_latency:g} is planned as {kept / 1000:g} s "
                        f"on the {g:g} s grid (resolution)",
                    )
        return ms / 1000

    def derived_grid(self, mission: Mission) -> float:
        """The time step when the file sets none: every time it writes lies on it (refused otherwise)."""
        for path, x in mission.time_values():
            if whole_ms(x) is None:
                self.err(
                    path,
                    f"{x!r} s is finer than a millisecond, the planner's finest time step; write it "
                    f"to the millisecond, or set a top-level 'resolution:' (bounds are then rounded "
                    f"inward)",
                )
        return time_grid_ms(mission) / 1000

    def origin(self, raw: Any) -> Origin:
        d = self.mapping(raw, "origin")
        self.keys(d, {"lat", "lon", "alt"}, "origin")
        lat = self.number(d.get("lat", 0.0), "origin.lat") or 0.0
        lon = self.number(d.get("lon", 0.0), "origin.lon") or 0.0
        if not -90 <= lat <= 90:
            self.err("origin.lat", f"latitude must be within [-90, 90] degrees, got {lat:g}")
            lat = 0.0
        if not -180 <= lon <= 180:
            self.err("origin.lon", f"longitude must be within [-180, 180] degrees, got {lon:g}")
            lon = 0.0
        lo, hi = self.limits.origin_alt
        alt = self.number(d.get("alt", 0.0), "origin.alt", minimum=lo, maximum=hi, unit=" m") or 0.0
        return Origin(lat=lat, lon=lon, alt=alt)

    def weights(self, raw: Any) -> Weights:
        d = self.mapping(raw, "weights")
        self.keys(d, {"time", "reward", "cost"}, "weights")
        vals = {
            k: self.number(d[k], f"weights.{k}", minimum=0, maximum=self.limits.weight)
            for k in ("time", "reward", "cost")
            if k in d
        }
        return Weights(**{k: v for k, v in vals.items() if v is not None})

    def map(self, raw: Any, origin: Origin) -> Map:
        d = self.mapping(raw, "map")
        self.keys(d, {"points", "roads", "blocked"}, "map")
        points: dict[str, tuple[float, float]] = {}
        most = self.limits.offset_m
        for k, xy in self.mapping(d.get("points"), "map.points").items():
            p = f"map.points.{k}"
            if not isinstance(xy, list) or len(xy) != 2:
                self.err(p, f"expected [east, north] in metres, got {_type_name(xy)} {_show(xy)}")
                continue
            x = self.number(xy[0], _join(p, 0), minimum=-most, maximum=most, unit=" m (east of origin)")
            y = self.number(xy[1], _join(p, 1), minimum=-most, maximum=most, unit=" m (north of origin)")
            if x is not None and y is not None:
                lat, lon = _latlon(origin, x, y)
                if not (-90 <= lat <= 90 and -180 <= lon <= 180):
                    self.err(
                        p,
                        f"[{x:g}, {y:g}] m from origin ({origin.lat:g}, {origin.lon:g}) is at latitude "
                        f"{lat:g}, longitude {lon:g}: beyond [-90, 90] / [-180, 180] degrees",
                    )
            # named even when its position is wrong (the file is refused anyway): no "unknown point" cascade
            points[str(k)] = (x or 0.0, y or 0.0)
        roads = []
        raw_roads = d.get("roads") or []
        if not isinstance(raw_roads, list):
            self.err(
                "map.roads", f"expected a list of [point, point] or [point, point, length], got {_type_name(raw_roads)}"
            )
            raw_roads = []
        for i, r in enumerate(raw_roads):
            p = f"map.roads[{i}]"
            if not isinstance(r, list) or len(r) not in (2, 3):
                self.err(p, f"expected [point, point] or [point, point, length], got {_show(r)}")
                continue
            a, b = self.point_ref(r[0], _join(p, 0), points), self.point_ref(r[1], _join(p, 1), points)
            length = (
                self.number(r[2], _join(p, 2), positive=True, maximum=self.limits.road_m, unit=" m")
                if len(r) == 3
                else None
            )
            if a and b:
                roads.append(Road(a=a, b=b, length=length))
        blocked = []
        raw_blocked = d.get("blocked") or []
        if not isinstance(raw_blocked, list):
            self.err("map.blocked", f"expected a list of [point, point], got {_type_name(raw_blocked)}")
            raw_blocked = []
        road_pairs = {frozenset((r.a, r.b)) for r in roads}
        for i, r in enumerate(raw_blocked):
            p = f"map.blocked[{i}]"
            if not isinstance(r, list) or len(r) != 2:
                self.err(p, f"expected [point, point], got {_show(r)}")
                continue
            a, b = self.point_ref(r[0], _join(p, 0), points), self.point_ref(r[1], _join(p, 1), points)
            if a and b:
                if frozenset((a, b)) not in road_pairs:
                    self.err(p, f"no road between '{a}' and '{b}' to block")
                blocked.append((a, b))
        return Map(points=points, roads=tuple(roads), blocked=tuple(blocked))

    def place(self, x: Any, path: str, origin: Origin, mmap: Map) -> tuple[float, float] | None:
        """A position in degrees: [lat, lon], or the name of a map point."""
        if isinstance(x, str):
            name = self.point_ref(x, path, mmap.points)
            return _latlon(origin, *mmap.points[name]) if name is not None else None
        if not isinstance(x, list) or len(x) != 2:
            self.err(path, f"expected [lat, lon] in degrees or a point of map.points, got {_type_name(x)} {_show(x)}")
            return None
        lat = self.number(x[0], _join(path, 0), minimum=-90, maximum=90, unit=" degrees (latitude)")
        lon = self.number(x[1], _join(path, 1), minimum=-180, maximum=180, unit=" degrees (longitude)")
        return None if lat is None or lon is None else (lat, lon)

    def listed(self, raw: Any, path: str, noun: str, expected: str) -> list[Any]:
        """A list section within its size limit (nothing: an empty one); else a problem and nothing to read."""
        if raw is None:
            return []
        if not isinstance(raw, list):
            self.err(path, f"expected {expected}, got {_type_name(raw)}")
            return []
        return raw if self.sized(raw, path, MAX_ENTRIES, noun) else []

    def geofence(self, raw: Any, path: str, origin: Origin, mmap: Map) -> tuple[FenceZone, ...]:
        """Inclusion and exclusion zones: {polygon: [...], inclusion: true|false} or {circle: {center, radius}, ...}."""
        out = []
        for i, zraw in enumerate(
            self.listed(
                raw,
                path,
                "zones",
                "a list of zones, each {polygon: [[lat, lon], ...], "
                "inclusion: true} or {circle: {center: [lat, lon], radius: M}, "
                "inclusion: false}",
            )
        ):
            p = f"{path}[{i}]"
            z = self.mapping(zraw, p, "a zone {polygon: [...]} or {circle: {...}} with inclusion: true|false")
            self.keys(z, {"polygon", "circle", "inclusion"}, p)
            shapes = [k for k in ("polygon", "circle") if k in z]
            if len(shapes) != 1 and z:
                self.err(
                    p,
                    "a zone is exactly one of 'polygon' or 'circle'"
                    if shapes
                    else "missing 'polygon' ([[lat, lon], ...]) or 'circle' ({center: [lat, lon], radius: M})",
                )
            inclusion = z.get("inclusion")
            if "inclusion" not in z and z:
                self.err(p, "missing required key 'inclusion' (true: stay inside, false: keep out)")
            elif "inclusion" in z and not isinstance(inclusion, bool):
                self.err(f"{p}.inclusion", f"expected true (stay inside) or false (keep out), got {_show(inclusion)}")
                inclusion = None
            zone = (
                self._polygon(z["polygon"], f"{p}.polygon")
                if shapes == ["polygon"]
                else self._circle(z["circle"], f"{p}.circle")
                if shapes == ["circle"]
                else None
            )
            if zone is not None and isinstance(inclusion, bool):
                out.append(replace(zone, inclusion=inclusion))
        return tuple(out)

    def _polygon(self, raw: Any, path: str) -> FenceZone | None:
        if not isinstance(raw, list) or len(raw) < 3:
            self.err(
                path,
                f"a polygon needs at least 3 vertices ([lat, lon] or point names), got "
                f"{len(raw) if isinstance(raw, list) else _type_name(raw)}"
                f"{'' if isinstance(raw, list) else ' ' + _show(raw)}",
            )
            return None
        if not self.sized(raw, path, MAX_ENTRIES, "vertices"):
            return None
        vertices = [self.place(x, _join(path, j), self.origin_, self.mmap_) for j, x in enumerate(raw)]
        if any(v is None for v in vertices):
            return None
        ring = tuple(v for v in vertices if v is not None)
        # twice the area in degrees²: a polygon whose vertices lie on one line encloses nothing
        area = sum(a[0] * b[1] - b[0] * a[1] for a, b in zip(ring, ring[1:] + ring[:1], strict=True))
        if abs(area) < 1e-14:
            self.err(path, "the polygon's vertices lie on one line: it encloses nothing")
            return None
        return FenceZone(inclusion=True, polygon=ring)

    def _circle(self, raw: Any, path: str) -> FenceZone | None:
        c = self.mapping(raw, path, "{center: [lat, lon], radius: M}")
        self.keys(c, {"center", "radius"}, path)
        for key in ("center", "radius"):
            if key not in c and c:
                self.err(path, f"missing required key '{key}'")
        center = self.place(c["center"], f"{path}.center", self.origin_, self.mmap_) if "center" in c else None
        radius = (
            self.number(c["radius"], f"{path}.radius", positive=True, maximum=self.limits.offset_m, unit=" m")
            if "radius" in c
            else None
        )
        return FenceZone(inclusion=True, center=center, radius=radius) if center and radius else None

    def rally(self, raw: Any, path: str, origin: Origin, mmap: Map) -> tuple[RallyPoint, ...]:
        """Rally points: [lat, lon, alt] or {at: POINT or [lat, lon], alt: M} (alt above home)."""
        out = []
        for i, r in enumerate(
            self.listed(
                raw, path, "rally points", "a list of rally points, each [lat, lon, alt] or {at: POINT, alt: M}"
            )
        ):
            p = f"{path}[{i}]"
            if isinstance(r, list) and len(r) == 3:
                at, alt_raw, alt_path = self.place(r[:2], p, origin, mmap), r[2], _join(p, 2)
            elif isinstance(r, dict):
                self.keys(r, {"at", "alt"}, p)
                for key in ("at", "alt"):
                    if key not in r:
                        self.err(p, f"missing required key '{key}'")
                at = self.place(r["at"], f"{p}.at", origin, mmap) if "at" in r else None
                alt_raw, alt_path = r.get("alt"), f"{p}.alt"
            else:
                self.err(p, f"expected [lat, lon, alt] or {{at: POINT, alt: M}}, got {_type_name(r)} {_show(r)}")
                continue
            has_alt = isinstance(r, list) or "alt" in r
            alt = (
                self.number(alt_raw, alt_path, minimum=0, maximum=self.limits.altitude_max, unit=" m above home")
                if has_alt
                else None
            )
            if at is not None and alt is not None:
                out.append(RallyPoint(lat=at[0], lon=at[1], alt=alt))
        return tuple(out)

    def point_ref(self, x: Any, path: str, points: dict[str, Any]) -> str | None:
        name = self.text(x, path)
        if name is not None and name not in points:
            self.err(path, f"unknown point '{name}'{_close(name, points.keys())}; map.points has {_some(points)}")
            return None
        return name

    def vehicles(self, raw: Any, mmap: Map) -> dict[str, Vehicle]:
        out: dict[str, Vehicle] = {}
        d = self.mapping(raw, "vehicles")
        if isinstance(raw, dict) and not d:
            self.err("vehicles", "at least one vehicle is needed")
        seen_sysid: dict[tuple[str, int], str] = {}
        for name, vraw in d.items():
            p = f"vehicles.{name}"
            v = self.mapping(vraw, p)
            self.keys(v, VEHICLE_KEYS, p)
            kind = v.get("kind")
            if kind not in KINDS:
                self.err(
                    f"{p}.kind", f"expected one of {', '.join(KINDS)}, got {_show(kind)}{_close(str(kind), KINDS)}"
                )
            sysid = self.number(v.get("sysid"), f"{p}.sysid", integer=True)
            if sysid is not None and not 1 <= sysid <= 254:
                self.err(f"{p}.sysid", f"a MAVLink system id is within 1..254, got {sysid}")
            link = v.get("link", "udpin://127.0.0.1:14550")
            bad_link = link_problem(link)
            if bad_link:
                self.err(f"{p}.link", bad_link)
            elif sysid is not None:
                other = seen_sysid.get((link, int(sysid)))
                if other:
                    self.err(f"{p}.sysid", f"sysid {sysid} is already used by vehicle '{other}' on link {link}")
                seen_sysid[(link, int(sysid))] = str(name)
            start = self.point_ref(v.get("start"), f"{p}.start", mmap.points) if "start" in v else None
            if "start" not in v:
                self.err(p, "missing required key 'start' (a point of map.points)")
            speed = self.number(
                v.get("speed", 5.0),
                f"{p}.speed",
                positive=True,
                minimum=self.limits.speed_min,
                maximum=self.limits.speed_max,
                unit=" m/s",
            )
            services = self.units(v.get("services"), f"{p}.services", integer=True)
            if not services:
                self.err(f"{p}.services", "a vehicle needs at least one service, e.g. {fly: 1}")
            colours = []
            for cname, craw in self.mapping(v.get("colours"), f"{p}.colours").items():
                cp = f"{p}.colours.{cname}"
                c = self.mapping(craw, cp)
                self.keys(c, {"capacity", "uses"}, cp)
                cap = self.number(
                    c.get("capacity"), f"{cp}.capacity", integer=True, minimum=0, maximum=self.limits.units
                )
                uses_raw = c.get("uses", "all")
                uses: tuple[str, ...] | None = None
                if uses_raw != "all":
                    uses = tuple(self.name_list(uses_raw, f"{cp}.uses"))
                    for i, s in enumerate(uses):
                        if s not in services:
                            self.err(
                                f"{cp}.uses[{i}]",
                                f"'{s}' is not one of this vehicle's services ({', '.join(services)})",
                            )
                if cap is not None:
                    colours.append(Colour(name=str(cname), capacity=int(cap), uses=uses))
            consumables = self.units(v.get("consumables"), f"{p}.consumables", integer=False, allow_zero=True)
            altitude = (
                self.number(
                    v["altitude"],
                    f"{p}.altitude",
                    positive=True,
                    maximum=self.limits.altitude_max,
                    unit=" m above home",
                )
                if v.get("altitude") is not None
                else None
            )
            # a vehicle's own geofence or rally points replace the mission's ([] for none)
            fence = self.geofence(v["geofence"], f"{p}.geofence", self.origin_, mmap) if "geofence" in v else None
            rally = self.rally(v["rally"], f"{p}.rally", self.origin_, mmap) if "rally" in v else None
            firmware = v.get("firmware")
            if firmware is not None and str(firmware).lower() not in FIRMWARES:
                self.err(
                    f"{p}.firmware",
                    f"expected one of {', '.join(FIRMWARES)}, got {_show(firmware)}"
                    f"{_close(str(firmware).lower(), FIRMWARES)}",
                )
                firmware = None
            if kind in KINDS and sysid is not None and not bad_link and start and speed:
                out[str(name)] = Vehicle(
                    name=str(name),
                    kind=kind,
                    sysid=int(sysid),
                    link=link,
                    start=start,
                    speed=speed,
                    services=services,
                    colours=tuple(colours),
                    consumables=consumables,
                    altitude=altitude,
                    geofence=fence,
                    rally=rally,
                    firmware=str(firmware).lower() if firmware is not None else None,
                )
        return out

    def tasks(self, raw: Any, mmap: Map, vehicles: dict[str, Vehicle]) -> dict[str, Task]:
        out: dict[str, Task] = {}
        d = self.mapping(raw, "tasks")
        if isinstance(raw, dict) and not d:
            self.err("tasks", "at least one task is needed")
        # from the raw file, so that one bad vehicle does not make every recipe look wrong
        offered: dict[str, float] = {}
        for v in self.raw_vehicles.values():
            services = v.get("services") if isinstance(v, dict) else None
            for s, n in services.items() if isinstance(services, dict) else ():
                have = n if isinstance(n, int | float) and not isinstance(n, bool) else 0
                offered[str(s)] = offered.get(str(s), 0) + have
        for name, traw in d.items():
            p = f"tasks.{name}"
            t = self.mapping(traw, p)
            self.keys(t, TASK_KEYS, p)
            at = self.point_ref(t["at"], f"{p}.at", mmap.points) if t.get("at") is not None else None
            after = self.name_list(t.get("after"), f"{p}.after")
            for i, a in enumerate(after):
                if a not in d:
                    self.err(f"{p}.after[{i}]", f"unknown task '{a}'{_close(a, set(d))}")
                elif a == name:
                    self.err(f"{p}.after[{i}]", "a task cannot come after itself")
            lat = self.seconds(t["max_latency"], f"{p}.max_latency") if t.get("max_latency") is not None else None
            window = self.window(t.get("window"), f"{p}.window")
            optional = t.get("optional", False)
            if not isinstance(optional, bool):
                self.err(f"{p}.optional", f"expected true or false, got {_show(optional)}")
                optional = False
            recipes = self.recipes(t.get("recipes"), f"{p}.recipes", offered)
            if at is not None or t.get("at") is None:
                out[str(name)] = Task(
                    name=str(name),
                    recipes=tuple(recipes),
                    at=at,
                    after=tuple(after),
                    max_latency=lat,
                    window=window,
                    optional=bool(optional),
                )
        return out

    def window(self, raw: Any, path: str) -> Window:
        d = self.mapping(raw, path)
        self.keys(d, {"start", "end"}, path)
        start = self.interval(d["start"], f"{path}.start") if d.get("start") is not None else None
        end = self.interval(d["end"], f"{path}.end") if d.get("end") is not None else None
        if start and end and end[1] < start[0]:
            self.err(path, f"the latest end {end[1]:g} is before the earliest start {start[0]:g}")
        return Window(start=start, end=end)

    def recipes(self, raw: Any, path: str, offered: dict[str, float]) -> list[Recipe]:
        if not isinstance(raw, list) or not raw:
            self.err(
                path,
                "expected a non-empty list of recipes, each {name, needs, duration}"
                if raw in (None, [])
                else f"expected a list of recipes, got {_type_name(raw)}",
            )
            return []
        out, names = [], set()
        for i, rraw in enumerate(raw):
            p = f"{path}[{i}]"
            r = self.mapping(rraw, p)
            self.keys(r, RECIPE_KEYS, p)
            name = self.text(r.get("name"), f"{p}.name")
            if name in names:
                self.err(f"{p}.name", f"recipe name '{name}' is used twice in this task")
            names.add(name)
            needs = self.units(r.get("needs"), f"{p}.needs", integer=True)
            if not needs and "needs" in r:
                self.err(f"{p}.needs", "a recipe needs at least one service unit")
            elif "needs" not in r:
                self.err(p, "missing required key 'needs' (service -> units)")
            # a recipe this fleet cannot serve is unusable, not wrong: the file may serve another fleet
            for s, n in needs.items():
                if s not in offered:
                    self.warn(
                        f"{p}.needs.{s}",
                        f"no vehicle offers service '{s}'{_close(s, set(offered))}; "
                        f"recipe '{name}' cannot be used with this fleet",
                    )
                elif offered[s] < n:
                    self.warn(
                        f"{p}.needs.{s}",
                        f"{n} {s} needed, the fleet has {offered[s]:g}; recipe '{name}' cannot be used with this fleet",
                    )
            duration = self.interval(r.get("duration"), f"{p}.duration") if "duration" in r else None
            if "duration" not in r:
                self.err(p, "missing required key 'duration' ([min, max] seconds)")
            reward = self.number(r.get("reward", 0), f"{p}.reward", minimum=0, maximum=self.limits.amount)
            cost = self.number(r.get("cost", 0), f"{p}.cost", minimum=0, maximum=self.limits.amount)
            consumes = self.units(r.get("consumes"), f"{p}.consumes", integer=False, allow_zero=True)
            if name and needs and duration and reward is not None and cost is not None:
                out.append(
                    Recipe(name=name, needs=needs, duration=duration, reward=reward, cost=cost, consumes=consumes)
                )
        return out

    def goals(self, raw: Any, tasks: dict[str, Task]) -> dict[str, Goal]:
        out: dict[str, Goal] = {}
        d = self.mapping(raw, "goals")
        for name, graw in d.items():
            p = f"goals.{name}"
            g = self.mapping(graw, p, "{all: [...]} or {any: [...]}")
            ops = [k for k in g if k in ("all", "any")]
            self.keys(g, {"all", "any"}, p)
            if len(ops) != 1:
                if g:
                    self.err(p, "expected exactly one of 'all' or 'any'")
                continue
            op = ops[0]
            children = self.name_list(g[op], f"{p}.{op}")
            if not children:
                self.err(f"{p}.{op}", "a goal needs at least one child (a goal or a task)")
            for i, c in enumerate(children):
                if c not in self.raw_tasks and c not in d:
                    self.err(f"{p}.{op}[{i}]", f"unknown task or goal '{c}'{_close(c, set(self.raw_tasks) | set(d))}")
            out[str(name)] = Goal(name=str(name), op=op, children=tuple(children))
        return out

    def events(self, raw: Any, tasks: dict[str, Task], vehicles: dict[str, Vehicle]) -> tuple[Event, ...]:
        if raw is None:
            return ()
        if not isinstance(raw, list):
            self.err("events", f"expected a list of events, got {_type_name(raw)}")
            return ()
        out = []
        offered = {
            s
            for v in self.raw_vehicles.values()
            if isinstance(v, dict)
            for s in (v.get("services") if isinstance(v.get("services"), dict) else {})
        }
        for i, eraw in enumerate(raw):
            p = f"events[{i}]"
            e = self.mapping(eraw, p)
            self.keys(e, {"name", "kind", "affects", "task", "alternative"}, p)
            name = self.text(e.get("name"), f"{p}.name")
            kind = e.get("kind")
            if kind not in EVENT_KINDS:
                self.err(f"{p}.kind", f"expected one of {', '.join(EVENT_KINDS)}, got {_show(kind)}")
            aff = self.mapping(e.get("affects"), f"{p}.affects")
            self.keys(aff, {"service", "vehicle"}, f"{p}.affects")
            service, vehicle = aff.get("service"), aff.get("vehicle")
            if service is not None and service not in offered:
                self.warn(
                    f"{p}.affects.service",
                    f"no vehicle offers service '{service}'"
                    f"{_close(str(service), offered)}; the event cannot happen "
                    f"with this fleet",
                )
            if vehicle is not None and vehicle not in self.raw_vehicles:
                self.err(f"{p}.affects.vehicle", f"unknown vehicle '{vehicle}'{_close(str(vehicle), set(vehicles))}")
            task = e.get("task")
            if task is not None and task not in self.raw_tasks:
                self.err(f"{p}.task", f"unknown task '{task}'{_close(str(task), set(tasks))}")
            alternative = self.name_list(e.get("alternative"), f"{p}.alternative")
            for j, a in enumerate(alternative):
                if a not in self.raw_tasks:
                    self.err(f"{p}.alternative[{j}]", f"unknown task '{a}'")
            if kind == "predicted" and task is None:
                self.err(p, "a predicted event names the 'task' whose outcome is uncertain")
            if name and kind in EVENT_KINDS:
                out.append(
                    Event(
                        name=name,
                        kind=kind,
                        affects_service=service,
                        affects_vehicle=vehicle,
                        task=task,
                        alternative=tuple(alternative),
                    )
                )
        return tuple(out)

    def reactions(self, raw: Any) -> dict[str, str]:
        d = self.mapping(raw, "reactions")
        self.keys(d, set(KINDS), "reactions")
        out = {"copter": "BRAKE", "rover": "HOLD"}
        for k, mode in d.items():
            if self.text(mode, f"reactions.{k}"):
                out[str(k)] = str(mode).upper()
        return out

    def commands(self, raw: Any) -> dict[str, ServiceCommand]:
        out = {}
        for service, craw in self.mapping(raw, "commands", "a mapping of service -> {command, params}").items():
            p = f"commands.{service}"
            c = self.mapping(craw, p)
            self.keys(c, {"command", "params", "end_params"}, p)
            name = self.text(c.get("command"), f"{p}.command")
            params = self._params(c.get("params"), f"{p}.params")
            end = self._params(c["end_params"], f"{p}.end_params") if c.get("end_params") is not None else None
            if name:
                out[str(service)] = ServiceCommand(service=str(service), command=name, params=params, end_params=end)
        return out

    def _params(self, raw: Any, path: str) -> tuple[float | None, ...]:
        if raw is None:
            return ()
        if not isinstance(raw, list) or len(raw) > 7:
            self.err(path, f"expected a list of up to 7 numbers (param1..7, null for unset), got {_show(raw)}")
            return ()
        most = self.limits.param
        return tuple(
            None if x is None else self.number(x, _join(path, i), minimum=-most, maximum=most)
            for i, x in enumerate(raw)
        )

    def check_precedence_cycles(self, tasks: dict[str, Task]) -> None:
        g = nx.DiGraph((a, t.name) for t in tasks.values() for a in t.after if a in tasks)
        try:
            cycle = nx.find_cycle(g)
        except nx.NetworkXNoCycle:
            return
        names = [u for u, _ in cycle] + [cycle[0][0]]
        self.err(f"tasks.{cycle[0][1]}.after", f"precedence cycle: {' -> '.join(names)}")

    def check_goal_cycles(self, goals: dict[str, Goal]) -> None:
        g = nx.DiGraph((name, c) for name, goal in goals.items() for c in goal.children if c in goals)
        try:
            cycle = nx.find_cycle(g)
        except nx.NetworkXNoCycle:
            # the planner and the plan's goal report walk the goal tree recursively: keep it shallow
            longest = nx.dag_longest_path(g) if g.number_of_edges() else []
            if len(longest) > MAX_GOAL_DEPTH:
                self.err(
                    f"goals.{longest[0]}",
                    f"goals nested {len(longest)} deep ({' -> '.join(longest[:4])} …); "
                    f"a goal tree is at most {MAX_GOAL_DEPTH} deep",
                )
            return
        names = [u for u, _ in cycle] + [cycle[0][0]]
        self.err(f"goals.{cycle[0][0]}", f"goal cycle: {' -> '.join(names)}")
