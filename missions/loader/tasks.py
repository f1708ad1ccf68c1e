"""The `tasks:` (with their windows and recipes) and `goals:` sections."""

from __future__ import annotations

from typing import Any, cast

from missions.loader.areas import read_survey
from missions.loader.reader import Reader, show, type_name
from missions.loader.suggest import did_you_mean
from missions.model import Area, Goal, GoalOp, Map, Recipe, Task, Vehicle, Window

TASK_KEYS = {"at", "after", "max_latency", "window", "optional", "recipes", "survey"}
RECIPE_KEYS = {"name", "needs", "duration", "reward", "cost", "consumes"}


def read_tasks(
    rd: Reader, raw: Any, mmap: Map, vehicles: dict[str, Vehicle], areas: dict[str, Area] | None = None
) -> dict[str, Task]:
    out: dict[str, Task] = {}
    d = rd.mapping(raw, "tasks")
    if isinstance(raw, dict) and not d:
        rd.err("tasks", "at least one task is needed")
    # from the raw file, so that one bad vehicle does not make every recipe look wrong
    offered: dict[str, float] = {}
    for v in rd.raw_vehicles.values():
        services = v.get("services") if isinstance(v, dict) else None
        for s, n in services.items() if isinstance(services, dict) else ():
            have = n if isinstance(n, int | float) and not isinstance(n, bool) else 0
            offered[str(s)] = offered.get(str(s), 0) + have
    for name, traw in d.items():
        p = f"tasks.{name}"
        t = rd.mapping(traw, p)
        rd.keys(t, TASK_KEYS, p)
        at = rd.point_ref(t["at"], f"{p}.at", mmap.points) if t.get("at") is not None else None
        after = rd.name_list(t.get("after"), f"{p}.after")
        for i, a in enumerate(after):
            if a not in d:
                rd.err(f"{p}.after[{i}]", f"unknown task '{a}'{did_you_mean(a, set(d))}")
            elif a == name:
                rd.err(f"{p}.after[{i}]", "a task cannot come after itself")
        lat = rd.seconds(t["max_latency"], f"{p}.max_latency") if t.get("max_latency") is not None else None
        window = _window(rd, t.get("window"), f"{p}.window")
        optional = t.get("optional", False)
        if not isinstance(optional, bool):
            rd.err(f"{p}.optional", f"expected true or false, got {show(optional)}")
            optional = False
        survey = read_survey(rd, t["survey"], f"{p}.survey", areas or {}) if "survey" in t else None
        if "survey" in t:
            _survey_task(rd, t, p, survey)
        recipes = _recipes(rd, t.get("recipes"), f"{p}.recipes", offered, surveyed="survey" in t)
        if survey is not None:
            for i, r in enumerate(recipes):
                if survey.service not in r.needs:
                    rd.err(f"{p}.recipes[{i}].needs", f"a survey recipe needs its service '{survey.service}'")
        if at is not None or t.get("at") is None:
            out[str(name)] = Task(
                name=str(name),
                recipes=tuple(recipes),
                at=at,
                after=tuple(after),
                max_latency=lat,
                window=window,
                optional=bool(optional),
                survey=survey,
            )
    return out


def _survey_task(rd: Reader, t: dict[str, Any], p: str, survey: Any) -> None:
    """What a survey task may not have: a point (it covers its area)."""
    if t.get("at") is not None:
        rd.err(f"{p}.at", "a survey task has no point: it covers its area")


def _window(rd: Reader, raw: Any, path: str) -> Window:
    d = rd.mapping(raw, path)
    rd.keys(d, {"start", "end"}, path)
    start = rd.interval(d["start"], f"{path}.start") if d.get("start") is not None else None
    end = rd.interval(d["end"], f"{path}.end") if d.get("end") is not None else None
    if start and end and end[1] < start[0]:
        rd.err(path, f"the latest end {end[1]:g} is before the earliest start {start[0]:g}")
    return Window(start=start, end=end)


def _recipes(rd: Reader, raw: Any, path: str, offered: dict[str, float], surveyed: bool = False) -> list[Recipe]:
    if not isinstance(raw, list) or not raw:
        rd.err(
            path,
            "expected a non-empty list of recipes, each {name, needs, duration}"
            if raw in (None, [])
            else f"expected a list of recipes, got {type_name(raw)}",
        )
        return []
    out, names = [], set()
    for i, rraw in enumerate(raw):
        p = f"{path}[{i}]"
        r = rd.mapping(rraw, p)
        rd.keys(r, RECIPE_KEYS, p)
        name = rd.text(r.get("name"), f"{p}.name")
        if name in names:
            rd.err(f"{p}.name", f"recipe name '{name}' is used twice in this task")
        names.add(name)
        needs = rd.units(r.get("needs"), f"{p}.needs", integer=True)
        if not needs and "needs" in r:
            rd.err(f"{p}.needs", "a recipe needs at least one service unit")
        elif "needs" not in r:
            rd.err(p, "missing required key 'needs' (service -> units)")
        # a recipe this fleet cannot serve is unusable, not wrong: the file may serve another fleet
        for s, n in needs.items():
            if s not in offered:
                rd.warn(
                    f"{p}.needs.{s}",
                    f"no vehicle offers service '{s}'{did_you_mean(s, set(offered))}; "
                    f"recipe '{name}' cannot be used with this fleet",
                )
            elif offered[s] < n:
                rd.warn(
                    f"{p}.needs.{s}",
                    f"{n} {s} needed, the fleet has {offered[s]:g}; recipe '{name}' cannot be used with this fleet",
                )
        duration = rd.interval(r.get("duration"), f"{p}.duration") if "duration" in r else None
        if surveyed:  # a piece's duration follows from the vehicle that flies it (missions.survey)
            if "duration" in r:
                rd.err(f"{p}.duration", "a survey recipe has no duration: it follows from the pattern")
            duration = (0.0, 0.0)
        elif "duration" not in r:
            rd.err(p, "missing required key 'duration' ([min, max] seconds)")
        reward = rd.number(r.get("reward", 0), f"{p}.reward", minimum=0, maximum=rd.limits.amount)
        cost = rd.number(r.get("cost", 0), f"{p}.cost", minimum=0, maximum=rd.limits.amount)
        consumes = rd.units(r.get("consumes"), f"{p}.consumes", integer=False, allow_zero=True)
        if name and needs and duration and reward is not None and cost is not None:
            out.append(Recipe(name=name, needs=needs, duration=duration, reward=reward, cost=cost, consumes=consumes))
    return out


def read_goals(rd: Reader, raw: Any, tasks: dict[str, Task]) -> dict[str, Goal]:
    out: dict[str, Goal] = {}
    d = rd.mapping(raw, "goals")
    for name, graw in d.items():
        p = f"goals.{name}"
        g = rd.mapping(graw, p, "{all: [...]} or {any: [...]}")
        ops = [k for k in g if k in ("all", "any")]
        rd.keys(g, {"all", "any"}, p)
        if len(ops) != 1:
            if g:
                rd.err(p, "expected exactly one of 'all' or 'any'")
            continue
        op = cast(GoalOp, ops[0])  # one of the two, filtered above
        children = rd.name_list(g[op], f"{p}.{op}")
        if not children:
            rd.err(f"{p}.{op}", "a goal needs at least one child (a goal or a task)")
        for i, c in enumerate(children):
            if c not in rd.raw_tasks and c not in d:
                rd.err(f"{p}.{op}[{i}]", f"unknown task or goal '{c}'{did_you_mean(c, set(rd.raw_tasks) | set(d))}")
        out[str(name)] = Goal(name=str(name), op=op, children=tuple(children))
    return out
