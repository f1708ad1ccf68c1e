"""An independent checker of plans: re-derives every constraint from the mission, not from the model.

Times are checked as the file writes them (docs/design.md, "Semantics": kept exactly, to the millisecond the
plan JSON carries), goals as docs/design.md words them, and the plan's own `goals` report against both.
"""

from __future__ import annotations

import heapq
import math

from missions.model import Mission, Vehicle
from missions.schedule import Schedule

EPS = 1e-6


def required(mission: Mission) -> set[str]:
    """Tasks every plan must hold: not optional, and under no goal, or reached from a root goal by
    `all` goals only (written here again, apart from the model's own)."""
    parents: dict[str, list[str]] = {}
    for g in mission.goals.values():
        for c in g.children:
            parents.setdefault(c, []).append(g.name)

    def forced(name: str) -> bool:  # some chain of `all` goals from a root reaches it
        ups = parents.get(name, [])
        if not ups:
            return name in mission.goals  # a root goal
        return any(mission.goals[p].op == "all" and forced(p) for p in ups)

    return {n for n, t in mission.tasks.items() if not t.optional and (n not in parents or forced(n))}


def _road_seconds(mission: Mission, v: Vehicle, a: str, b: str) -> float | None:
    """Dijkstra over open roads, written here so that the checker shares nothing with the planner."""
    if a == b:
        return 0.0
    closed = {frozenset(x) for x in mission.map.blocked}
    adj: dict[str, list[tuple[str, float]]] = {}
    for r in mission.map.roads:
        if frozenset((r.a, r.b)) in closed:
            continue
        length = r.length if r.length is not None else mission.map.distance(r.a, r.b)
        adj.setdefault(r.a, []).append((r.b, length))
        adj.setdefault(r.b, []).append((r.a, length))
    best = {a: 0.0}
    heap = [(0.0, a)]
    while heap:
        d, p = heapq.heappop(heap)
        if p == b:
            return d / v.speed
        if d > best.get(p, math.inf):
            continue
        for q, w in adj.get(p, ()):
            if d + w < best.get(q, math.inf):
                best[q] = d + w
                heapq.heappush(heap, (d + w, q))
    return None


def travel_seconds(mission: Mission, v: Vehicle, a: str, b: str) -> float | None:
    if v.kind == "copter":
        return mission.map.distance(a, b) / v.speed
    return _road_seconds(mission, v, a, b)


def _peak(intervals: list[tuple[float, float, float]]) -> float:
    """Largest total demand at any instant of half-open intervals [start, end)."""
    events = []
    for s, e, d in intervals:
        if e > s and d:
            events.append((s, 1, d))
            events.append((e, 0, -d))  # ends sort before starts at the same time
    events.sort()
    level = peak = 0.0
    for _, _, d in events:
        level += d
        peak = max(peak, level)
    return peak


def check(mission: Mission, s: Schedule) -> list[str]:
    """Every violated constraint of the mission in this schedule, in words; empty when the plan holds."""
    bad: list[str] = []
    done = {t.task: t for t in s.tasks}
    if len(done) != len(s.tasks):
        bad.append("a task is scheduled twice")
    must = required(mission)
    for name in mission.tasks:
        if name not in done and name in must:
            bad.append(f"required task {name} not scheduled")
        if name in done and name in s.dropped:
            bad.append(f"task {name} both scheduled and dropped")
    for st in s.tasks:
        task = mission.tasks[st.task]
        recipe = next((r for r in task.recipes if r.name == st.recipe), None)
        if recipe is None:
            bad.append(f"{st.task}: unknown recipe {st.recipe}")
            continue
        for what, x in (("start", st.start), ("end", st.end)):
            if abs(x * 1000 - round(x * 1000)) > 1e-6:
                bad.append(f"{st.task}: {what} {x!r} is not to the millisecond")
        d = st.end - st.start
        if d < recipe.duration[0] - EPS or d > recipe.duration[1] + EPS:
            bad.append(f"{st.task}: duration {d} outside {recipe.duration}")
        for service, need in recipe.needs.items():
            got = sum(u.get(service, 0) for u in st.agents.values())
            if got != need:
                bad.append(f"{st.task}: {service} {got} units allocated, {need} needed")
        for v, units in st.agents.items():
            for service, n in units.items():
                if service not in recipe.needs:
                    bad.append(f"{st.task}: {v} provides {service}, which the recipe does not need")
                if mission.vehicles[v].services.get(service, 0) < n:
                    bad.append(f"{st.task}: {v} provides {n} {service}, has fewer")
            if not any(units.values()):
                bad.append(f"{st.task}: {v} listed with no units")
        w = task.window
        if w.start and not (w.start[0] - EPS <= st.start <= w.start[1] + EPS):
            bad.append(f"{st.task}: start {st.start} outside window {w.start}")
        if w.end and not (w.end[0] - EPS <= st.end <= w.end[1] + EPS):
            bad.append(f"{st.task}: end {st.end} outside window {w.end}")
        for pred in task.after:
            if pred in done:
                p = done[pred]
                if st.start < p.end - EPS:
                    bad.append(f"{st.task} starts at {st.start} before {pred} ends at {p.end}")
                lat = mission.tasks[pred].max_latency
                if lat is not None and st.start - p.end > lat + EPS:
                    bad.append(f"{st.task} starts {st.start - p.end} s after {pred}, latency {lat}")
    for vname, v in mission.vehicles.items():
        mine = [t for t in s.tasks if vname in t.agents]
        for service, have in v.services.items():
            peak = _peak([(t.start, t.end, t.agents[vname].get(service, 0)) for t in mine])
            if peak > have:
                bad.append(f"{vname}: {peak} units of {service} at once, has {have}")
        for c in v.colours:
            peak = _peak(
                [
                    (t.start, t.end, sum(n for k, n in t.agents[vname].items() if c.uses is None or k in c.uses))
                    for t in mine
                ]
            )
            if peak > c.capacity:
                bad.append(f"{vname}: colour {c.name} at {peak}, capacity {c.capacity}")
        for res, amount in v.consumables.items():
            used = sum(mission.tasks[t.task].recipe(t.recipe).consumes.get(res, 0.0) for t in mine)
            if used > amount + EPS:
                bad.append(f"{vname}: {res} {used} consumed, has {amount}")
        located = sorted((t for t in mine if t.at), key=lambda t: t.start)
        for t in located:
            first = travel_seconds(mission, v, v.start, t.at)
            if first is None:
                bad.append(f"{vname} cannot reach {t.at} for {t.task}")
            elif t.start < first - EPS:
                bad.append(f"{vname} cannot be at {t.at} by {t.start} (needs {first:.1f} s)")
        for i, a in enumerate(located):
            for b in located[i + 1 :]:
                if a.at == b.at:
                    continue
                tt = travel_seconds(mission, v, a.at, b.at)
                if tt is None or b.start < a.end + tt - EPS:
                    bad.append(f"{vname}: {a.task}@{a.at} then {b.task}@{b.at} leaves no time to travel")
    achieved: dict[str, bool] = {t: t in done for t in mission.tasks}

    def ok(name: str) -> bool:
        if name in achieved:
            return achieved[name]
        g = mission.goals[name]
        vals = [ok(c) for c in g.children]
        achieved[name] = all(vals) if g.op == "all" else any(vals)
        return achieved[name]

    for root in mission.root_goals():
        if not ok(root):
            bad.append(f"goal {root} not achieved")
    if s.goals:
        if [g.goal for g in s.goals] != list(mission.goals):
            bad.append(f"goals {[g.goal for g in s.goals]} but the mission has {list(mission.goals)}")
        for g in s.goals:
            if g.goal in mission.goals and g.met != ok(g.goal):
                bad.append(f"goal {g.goal} reported met={g.met}, it is {ok(g.goal)}")
            if any(t not in done for t in g.tasks):
                bad.append(f"goal {g.goal} counts tasks not scheduled: {g.tasks}")
    makespan = max((t.end for t in s.tasks), default=0.0)
    if abs(makespan - s.makespan) > EPS:
        bad.append(f"makespan {s.makespan} but latest end {makespan}")
    wts = mission.weights
    cost = sum(mission.tasks[t.task].recipe(t.recipe).cost for t in s.tasks)
    reward = sum(mission.tasks[t.task].recipe(t.recipe).reward for t in s.tasks)
    obj = wts.time * makespan + wts.cost * cost - wts.reward * reward
    if abs(obj - s.objective) > 1e-6 * max(1.0, abs(obj)):
        bad.append(f"objective {s.objective} but the formula gives {obj}")
    closed = {frozenset(x) for x in mission.map.blocked}
    roads = {frozenset((r.a, r.b)) for r in mission.map.roads} - closed
    for leg in s.travel:
        v = mission.vehicles[leg.agent]
        if leg.path[0] != leg.origin or leg.path[-1] != leg.to:
            bad.append(f"travel {leg}: path does not join its ends")
        if v.kind == "rover":
            for a, b in zip(leg.path, leg.path[1:], strict=False):
                if frozenset((a, b)) not in roads:
                    bad.append(f"travel of {leg.agent}: {a}-{b} is not an open road")
    return bad
