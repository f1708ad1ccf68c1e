"""Travel between task points: getting there first, and the pairwise order with travel time, lazily on big missions.

Tasks at different points that one vehicle does are done one after the other with its travel time
between them, which is exact because travel times are metric. Beyond `PlannerConfig.lazy_pairs`
pairs they enter the model only when a solution breaks them (see `solve.plan`).
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import TYPE_CHECKING

from ortools.sat.python import cp_model as cp

from missions.schedule import ScheduledTask

if TYPE_CHECKING:
    from missions.planner.model import PlanModel, TaskVars


def add_arrivals(model: PlanModel, located: list[TaskVars]) -> None:
    """Get there first: a vehicle in a located task starts it no sooner than it can arrive."""
    m = model.m
    for tv in located:
        if model.boundary.fixed_are_past and tv.task.name in model.fixed_names:
            continue  # done (or under way) before the vehicles are where vehicle_at says
        for vname, x in tv.in_task.items():
            v = model.mission.vehicles[vname]
            where, ready = model.start_of(vname)
            assert tv.task.at is not None  # located: every task here has a point
            tt = 0.0 if where is None else model.travel.seconds(v, where, tv.task.at)
            if tt is None:
                m.add(x == 0)
                continue
            earliest = model.up(ready + tt)
            if earliest > 0:
                m.add(tv.start >= earliest).only_enforce_if(x)


class TravelPairs:
    """The (task, task, vehicle) travel pairs of a model: all of them, or those added so far when `lazy`."""

    def __init__(self, model: PlanModel, located: list[TaskVars]) -> None:
        self.model, self.m = model, model.m
        self.located = located
        # travel literals, kept so a hint can set them too: (a first?, a, b) and (someone does both, a, b, vehicles)
        self.orders: list[tuple[cp.IntVar, TaskVars, TaskVars]] = []
        self.shares: list[tuple[cp.IntVar, TaskVars, TaskVars, list[str]]] = []
        self.before = _precedes(model)
        # travel times depend on the vehicle only through its kind and speed: cache per class
        fences: dict[object, int] = {}  # and their geofence, when vehicles have their own
        self._class = {
            n: (v.kind, v.speed, fences.setdefault(v.geofence, len(fences))) for n, v in model.mission.vehicles.items()
        }
        self._times: dict[tuple[tuple[str, float, int], str, str], int | None] = {}
        self._out = {tv.task.name: {n: x.Not() for n, x in tv.in_task.items()} for tv in located}
        # pairs of located tasks at different points some vehicle could share: each needs an order
        pairs = 0
        for a_i, a in enumerate(located):
            for b in located[a_i + 1 :]:
                if a.task.at != b.task.at and not a.in_task.keys().isdisjoint(b.in_task.keys()):
                    pairs += 1
        # Beyond LAZY_PAIRS the pairwise model is too big to build and search (generated 200 × 40:
        # 600k constraints, no solution in 60 s); then plan() adds a pair only once a solution
        # breaks it, and accepts only solutions that break none, so the plan stays exact.
        self.lazy = not model.explain and not model.boundary.fixed and pairs > model.config.lazy_pairs
        self.added: set[tuple[str, str, str]] = set()  # (task, task, vehicle) pairs in the model
        self._order_of: dict[tuple[str, str], cp.IntVar] = {}
        if not self.lazy:
            self.add_all()

    def steps(self, vname: str, p: str, q: str) -> int | None:
        """The vehicle's travel time from p to q in grid steps (None: it cannot go), cached per vehicle class."""
        key = (self._class[vname], p, q)
        if key not in self._times:
            model = self.model
            self._times[key] = model.travel.steps(model.mission.vehicles[vname], p, q, model.step)
        return self._times[key]

    def add_all(self) -> None:
        """Every pair not in the model yet: the lazy model becomes the full one."""
        located = self.located
        for a_i, a in enumerate(located):
            for b in located[a_i + 1 :]:
                if a.task.at == b.task.at:
                    continue
                names = [n for n in a.in_task if n in b.in_task and (a.task.name, b.task.name, n) not in self.added]
                if names:
                    self.add(a, b, names)

    def add(self, a: TaskVars, b: TaskVars, vehicles: Iterable[str] | None = None) -> None:
        """Tasks a and b at different points: a vehicle doing both (any, or any of `vehicles`) does
        one, travels, then the other."""
        m = self.m
        shared = sorted(a.in_task.keys() & b.in_task.keys())
        if vehicles is not None:
            shared = [n for n in shared if n in set(vehicles)]
        self.added.update((a.task.name, b.task.name, n) for n in shared)
        if not shared:
            return
        # Vehicles with the same travel times between the two points share one literal
        # "some of them does both" (a clause each) and one pair of constraints: on
        # generated missions this cuts the travel constraints several-fold.
        groups: dict[tuple[int, int], list[str]] = {}
        not_a, not_b = self._out[a.task.name], self._out[b.task.name]
        assert a.task.at is not None and b.task.at is not None  # only located tasks pair up
        for vname in shared:
            ab, ba = self.steps(vname, a.task.at, b.task.at), self.steps(vname, b.task.at, a.task.at)
            if ab is None or ba is None:
                m.add_bool_or([not_a[vname], not_b[vname]])
                continue
            groups.setdefault((ab, ba), []).append(vname)
        if not groups:
            return
        # a precedence already orders them (when both are done): no order literal needed
        before = self.before
        order = (
            "ab"
            if b.task.name in before.get(a.task.name, ())
            else "ba"
            if a.task.name in before.get(b.task.name, ())
            else None
        )
        a_first = self._order_of.get((a.task.name, b.task.name))
        if order is None and a_first is None:
            a_first = m.new_bool_var(f"order[{a.task.name},{b.task.name}]")
            self._order_of[(a.task.name, b.task.name)] = a_first
            self.orders.append((a_first, a, b))
        for (ab, ba), names in groups.items():
            if len(names) == 1:
                both = [a.in_task[names[0]], b.in_task[names[0]]]
            else:
                y = m.new_bool_var(f"share[{a.task.name},{b.task.name},{ab},{ba}]")
                for vname in names:
                    m.add_bool_or([not_a[vname], not_b[vname], y])
                self.shares.append((y, a, b, names))
                both = [y]
            if order != "ba":
                m.add(a.end + ab <= b.start).only_enforce_if([a_first, *both] if a_first is not None else both)
            if order != "ab":
                m.add(b.end + ba <= a.start).only_enforce_if([a_first.Not(), *both] if a_first is not None else both)

    def broken(self, tasks: Iterable[ScheduledTask]) -> list[tuple[str, str, str]]:
        """When some vehicle does two tasks (sorted by start) without time to travel, the
        (task, task, vehicle) pairs to add."""
        index = {name: i for i, name in enumerate(self.model.tv)}
        mine: dict[str, list[ScheduledTask]] = {}
        for st in tasks:
            if st.at is not None:
                for vname in st.agents:
                    mine.setdefault(vname, []).append(st)
        out: set[tuple[str, str, str]] = set()
        broken = False
        for vname, sts in mine.items():
            for i, a in enumerate(sts):
                for b in sts[i + 1 :]:
                    if a.at == b.at:
                        continue
                    pair = (a.task, b.task, vname) if index[a.task] < index[b.task] else (b.task, a.task, vname)
                    if pair in self.added:
                        continue
                    out.add(pair)
                    assert a.at is not None and b.at is not None  # mine holds located tasks only
                    tt = self.steps(vname, a.at, b.at)
                    broken = broken or tt is None or b.start < a.end + tt  # sorted by start: a first
        # every pair each vehicle does in a broken solution, not only the broken ones: the
        # search tends to keep who does what, so this saves rounds (generated 200 × 40)
        return sorted(out) if broken else []


def _precedes(model: PlanModel) -> dict[str, set[str]]:
    """For each task, the tasks that must follow it whenever both are done (direct `after` only).

    Only direct links count: a dropped task in between lifts a transitive order.
    """
    out: dict[str, set[str]] = {}
    for tv in model.tv.values():
        for pred in tv.task.after:
            out.setdefault(pred, set()).add(tv.task.name)
    return out
