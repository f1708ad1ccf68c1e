"""The CP-SAT team planner: build a model from a Mission, solve it, extract an immutable Schedule.

Times are whole steps of the mission's time grid (`missions.model.time_grid_ms`: the file's
`resolution`, else the coarsest step, at most 1 s, on which every duration, window and latency of
the file lies), so plans keep the file's times exactly; travel is rounded up to the grid, and a bound
off the grid (only with an explicit `resolution`) is rounded inward. One optional interval per (task, recipe) shares the
task's start and end; service units are integer allocations per vehicle; vehicles' units, colours
and consumables are cumulative / linear constraints; moving between points is a pairwise
disjunction with the vehicle's travel time, which is exact because travel times are metric.
On big missions the pairs enter the model lazily: a solution that breaks one is rejected and
the pairs its vehicles share are added, a few rounds, then all of them (see plan()).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field

from ortools.sat.python import cp_model as cp

from missions.errors import PlanningError
from missions.model import Colour, Mission, Task, time_grid_ms
from missions.schedule import GoalMet, Schedule, ScheduledTask, Status, TravelLeg
from missions.travel import TravelModel, down_steps, up_steps

SCALE = 1000  # objective coefficients are weights × values on a 1/1000 grid
CONSUMABLE_SCALE = 100
LARGE_MODEL = 20_000  # constraints; beyond this presolve is kept light (see plan())
# CP-SAT keeps integers within ±2^62 and sums the objective's terms in them: the horizon (in time
# steps) stays far below, so that makespan × the time weight (× 10^6) cannot overflow either
MAX_STEPS = 2**40
LAZY_ROUNDS = 2  # rounds of lazily added travel pairs before the rest is added at once (see plan())
# The one-worker re-solve that makes a parallel optimum reproducible (see _canonical) gets this much
# deterministic time (CP-SAT's machine-independent work count, about a second of one core), and at
# least CANONICAL_SECONDS of wall time even when the search used the whole time limit.
CANONICAL_DTIME = 0.1
CANONICAL_SECONDS = 1.0


@dataclass(frozen=True, kw_only=True)
class PlannerConfig:
    """Solver settings; tests pin `workers` and `seed`."""

    time_limit: float = 10.0
    workers: int = 2
    seed: int = 0
    redundant: bool = True  # per-service and fleet-wide cumulatives (they matter on MSPSP)
    explain: bool = True  # on infeasibility, find which constraints conflict
    on_solution: Callable[[float, float], None] | None = None  # (seconds, objective) per improvement
    lazy_pairs: int = 5_000  # travel pairs beyond which they enter the model only when a solution breaks them
    # the same plan for the same mission, limits and seed, however the threads ran (see _canonical)
    reproducible: bool = True
    perturbation: Perturbation | None = None  # minimal perturbation: also minimise the distance to a plan


@dataclass(frozen=True, kw_only=True)
class Perturbation:
    """Penalties, in objective units, for departing from `reference` (plan stability, Fox et al. 2006).

    `per_change` for each (task, vehicle) pair added to or removed from the reference's staffing, a
    task the plan drops counting as all its vehicles removed; `per_second` for each second a task's
    start moves from the reference's. Tasks the reference does not schedule cost nothing.
    """

    reference: Schedule
    per_change: float = 1.0
    per_second: float = 0.01


@dataclass(frozen=True, kw_only=True)
class Boundary:
    """What repair fixes: tasks already decided, and when and where each vehicle becomes free."""

    fixed: tuple[ScheduledTask, ...] = ()
    not_before: float = 0.0  # no unfixed task starts earlier
    vehicle_at: dict[str, tuple[str | None, float]] = field(default_factory=dict)  # name -> (point, time)
    # The fixed tasks came before `vehicle_at` (a branch at a choice point: they are the plan so far,
    # and `vehicle_at` is where each vehicle is after them), so only the unfixed tasks start from it.
    # Otherwise (repair) the fixed tasks are still ahead of the vehicles and must be reachable too.
    fixed_are_past: bool = False


@dataclass
class _TaskVars:
    task: Task
    present: cp.IntVar
    start: cp.IntVar
    end: cp.IntVar
    recipe_on: list[cp.IntVar]
    intervals: list[cp.IntervalVar]
    durations: list[cp.IntVar]
    units: dict[tuple[int, str, str], cp.IntVar]  # (recipe index, vehicle, service) -> units
    takes_part: dict[tuple[int, str], cp.IntVar]  # (recipe index, vehicle) -> bool
    in_task: dict[str, cp.IntVar] = field(default_factory=dict)  # vehicle -> bool, any recipe


class _Model:
    """One CP-SAT model of a mission; `guards` maps assumption literals to plain-words constraints."""

    def __init__(
        self,
        mission: Mission,
        config: PlannerConfig,
        boundary: Boundary | None,
        hint: Schedule | None,
        explain: bool,
        travel: TravelModel | None = None,
    ) -> None:
        self.mission, self.config = mission, config
        self.boundary = boundary or Boundary()
        self.travel = travel or TravelModel(mission)
        self.m = cp.CpModel()
        self.explain = explain
        self.step = time_grid_ms(mission)  # milliseconds per time step of the model
        self.required = mission.required_tasks()
        self.fixed_names = {f.task for f in self.boundary.fixed}
        self.guards: dict[int, str] = {}  # literal index -> the constraint it enforces, in words
        self.guard_lits: list[cp.IntVar] = []
        self.unreachable: dict[str, list[str]] = {}
        self.horizon = self._horizon()
        if self.horizon > MAX_STEPS:
            raise PlanningError(
                f"mission '{mission.name}': its horizon (every duration, window and travel time together) is "
                f"{self.seconds(self.horizon):,.0f} s, {self.horizon:,} steps of {self.step} ms; the planner "
                f"counts at most {MAX_STEPS:,} steps (shorten the times, or set a coarser 'resolution:')",
                status="invalid",
            )
        self.tv: dict[str, _TaskVars] = {}
        # travel literals, kept so a hint can set them too: (a first?, a, b) and (someone does both, a, b, vehicles)
        self.orders: list[tuple[cp.IntVar, _TaskVars, _TaskVars]] = []
        self.shares: list[tuple[cp.IntVar, _TaskVars, _TaskVars, list[str]]] = []
        self._build()
        if hint is None and not self.boundary.fixed and not explain:
            hint = self._greedy()
        if hint is not None:
            self._hint(hint)

    # --- helpers -------------------------------------------------------------------------
    def guard(self, words: str) -> list[cp.IntVar]:
        """An enforcement literal when explaining infeasibility, else nothing (always enforced)."""
        if not self.explain:
            return []
        lit = self.m.new_bool_var(f"guard[{len(self.guards)}]")
        self.guards[lit.index] = words
        self.guard_lits.append(lit)
        return [lit]

    def up(self, seconds: float) -> int:
        """Seconds to grid steps, rounded up (an earliest time, a duration's minimum, travel)."""
        return up_steps(seconds, self.step)

    def down(self, seconds: float) -> int:
        """Seconds to grid steps, rounded down (a latest time, a duration's maximum, a latency)."""
        return down_steps(seconds, self.step)

    def near(self, seconds: float) -> int:
        """Seconds to the nearest grid step (hints)."""
        return round(seconds * 1000 / self.step)

    def seconds(self, steps: int) -> float:
        """Grid steps to seconds, to the millisecond."""
        return steps * self.step / 1000

    def fixed_steps(self, f: ScheduledTask) -> tuple[int, int]:
        """A fixed task's start and end in steps: exact on the grid, else the steps that cover it."""
        s, e = f.start * 1000 / self.step, f.end * 1000 / self.step
        return (
            round(s) if abs(s - round(s)) < 1e-6 else math.floor(s),
            round(e) if abs(e - round(e)) < 1e-6 else math.ceil(e),
        )

    def _start_of(self, name: str) -> tuple[str | None, float]:
        v = self.mission.vehicles[name]
        return self.boundary.vehicle_at.get(name, (v.start, 0.0))

    def _horizon(self) -> int:
        total = 0.0
        for t in self.mission.tasks.values():
            total += max(r.duration[1] for r in t.recipes)
        # the longest leg between the points a vehicle can be at: its start (or where the boundary has
        # it) and the tasks' points; the other points of the map cost nothing (5,000 unused points
        # took 25 s as all pairs of all points)
        used = sorted({t.at for t in self.mission.tasks.values() if t.at is not None})
        longest = 0.0
        for name, v in self.mission.vehicles.items():
            where = self._start_of(name)[0]
            for a in ([where] if where is not None else []) + used:
                for b in used:
                    s = self.travel.seconds(v, a, b)
                    if s is not None:
                        longest = max(longest, s)
        located = sum(1 for t in self.mission.tasks.values() if t.at)
        windows = [w for t in self.mission.tasks.values() for w in (t.window.start, t.window.end) if w]
        latest_window = max((w[1] for w in windows), default=0.0)
        fixed_end = max((f.end for f in self.boundary.fixed), default=0.0)
        ready = max((tm for _, tm in self.boundary.vehicle_at.values()), default=0.0)
        base = max(latest_window, fixed_end, ready, self.boundary.not_before)
        return self.up(base + total + longest * (located + 1)) + 1

    # --- the model -----------------------------------------------------------------------
    def _build(self) -> None:
        m, mission = self.m, self.mission
        fixed = {f.task: f for f in self.boundary.fixed}
        for name, task in mission.tasks.items():
            self.tv[name] = self._task(task, fixed.get(name))
        self._vehicle_capacities()
        self._travel()
        self._precedence()
        self._goals()
        makespan = m.new_int_var(0, self.horizon, "makespan")
        for v in self.tv.values():
            m.add(makespan >= v.end).only_enforce_if(v.present)
        self.makespan = makespan
        w = mission.weights
        # on a 1/SCALE grid of objective units: the time term per step is w.time × step seconds, so
        # both terms are counted in step/d and 1000/d units, d = gcd(step, 1000) (1 s grid: as ever)
        d = math.gcd(self.step, 1000)
        self.objective_unit = d / (SCALE * 1000)
        terms = [round(w.time * SCALE) * (self.step // d) * makespan]
        for v in self.tv.values():
            for i, r in enumerate(v.task.recipes):
                coef = round((w.cost * r.cost - w.reward * r.reward) * SCALE) * (1000 // d)
                if coef:
                    terms.append(coef * v.recipe_on[i])
        if self.config.perturbation is not None:
            terms += self._perturbation(self.config.perturbation, d)
        m.minimize(sum(terms))
        # Branch on the earliest start first (schedule generation order): with the default
        # search this proved more MSPSP optima in the same time and does not slow PSPLIB.
        m.add_decision_strategy([v.start for v in self.tv.values()], cp.CHOOSE_LOWEST_MIN, cp.SELECT_MIN_VALUE)

    def _perturbation(self, p: Perturbation, d: int) -> list:
        """Objective terms for the distance to the reference plan (on the objective's 1/SCALE grid)."""
        m, out = self.m, []
        change = round(p.per_change * SCALE) * (1000 // d)
        shift = round(p.per_second * SCALE) * (self.step // d)
        for st in p.reference.tasks:
            tv = self.tv.get(st.task)
            if tv is None or st.task in self.fixed_names:
                continue
            for vname, x in tv.in_task.items():
                out.append(change * ((1 - x) if vname in st.agents else x))
            if shift:
                gap = m.new_int_var(0, self.horizon, f"shift[{st.task}]")
                m.add(gap >= tv.start - self.near(st.start)).only_enforce_if(tv.present)
                m.add(gap >= self.near(st.start) - tv.start).only_enforce_if(tv.present)
                out.append(shift * gap)
        return out

    def _task(self, task: Task, fixed: ScheduledTask | None) -> _TaskVars:
        m, H = self.m, self.horizon
        name = task.name
        present = m.new_bool_var(f"present[{name}]")
        lo = 0 if fixed else self.up(self.boundary.not_before)
        start = m.new_int_var(lo, H, f"start[{name}]")
        end = m.new_int_var(lo, H, f"end[{name}]")
        tv = _TaskVars(
            task=task,
            present=present,
            start=start,
            end=end,
            recipe_on=[],
            intervals=[],
            durations=[],
            units={},
            takes_part={},
        )
        if fixed:
            fs, fe = self.fixed_steps(fixed)
            m.add(present == 1)
            m.add(start == fs)
            m.add(end == fe)
        elif name in self.required:
            why = (
                "not optional, and under no goal"
                if not any(name in g.children for g in self.mission.goals.values())
                else "not optional, and a root goal needs it through 'all' goals"
            )
            m.add(present == 1).only_enforce_if(self.guard(f"task '{name}' is required ({why})"))
        for i, r in enumerate(task.recipes):
            on = m.new_bool_var(f"recipe[{name},{r.name}]")
            dlo, dhi = self.up(r.duration[0]), self.down(r.duration[1])
            if dlo > dhi:  # no whole number of steps within the duration (only off an explicit resolution)
                m.add(on == 0)
                dhi = dlo
            if fixed:
                dlo = dhi = fe - fs
                if r.name != fixed.recipe:
                    m.add(on == 0)
            dur = m.new_int_var(dlo, dhi, f"dur[{name},{r.name}]")
            iv = m.new_optional_interval_var(start, dur, end, on, f"iv[{name},{r.name}]")
            tv.recipe_on.append(on)
            tv.durations.append(dur)
            tv.intervals.append(iv)
            self._allocate(tv, i, fixed if fixed and r.name == fixed.recipe else None)
        m.add(sum(tv.recipe_on) == present)
        # vehicle in the task through whichever recipe is chosen
        by_vehicle: dict[str, list[cp.IntVar]] = {}
        for (_, v), z in tv.takes_part.items():
            by_vehicle.setdefault(v, []).append(z)
        for v, zs in by_vehicle.items():
            x = m.new_bool_var(f"in[{name},{v}]")
            m.add(x == sum(zs))
            tv.in_task[v] = x
        self._windows(tv)
        return tv

    def _allocate(self, tv: _TaskVars, i: int, fixed: ScheduledTask | None) -> None:
        """Service units of recipe i drawn from the vehicles that offer them and can get there."""
        m, task = self.m, tv.task
        r = task.recipes[i]
        on = tv.recipe_on[i]
        vehicles_used: dict[str, list[cp.IntVar]] = {}
        for service, need in r.needs.items():
            supply = []
            for vname, v in self.mission.vehicles.items():
                have = v.services.get(service, 0)
                if have <= 0:
                    continue
                if task.at is not None:
                    where, _ = self._start_of(vname)
                    if where is not None and self.travel.seconds(v, where, task.at) is None:
                        self.unreachable.setdefault(task.name, []).append(vname)
                        continue
                cap = min(need, have)
                u = self.m.new_int_var(0, cap, f"u[{task.name},{r.name},{vname},{service}]")
                if fixed is not None:
                    m.add(u == fixed.agents.get(vname, {}).get(service, 0))
                tv.units[(i, vname, service)] = u
                supply.append(u)
                vehicles_used.setdefault(vname, []).append(u)
            if sum(_ub(u) for u in supply) < need:
                m.add(on == 0)
            m.add(sum(supply) == need * on)
        for vname, us in vehicles_used.items():
            z = m.new_bool_var(f"z[{task.name},{r.name},{vname}]")
            for u in us:
                m.add(u <= _ub(u) * z)
            m.add(sum(us) >= z)
            tv.takes_part[(i, vname)] = z

    def _windows(self, tv: _TaskVars) -> None:
        w, name = tv.task.window, tv.task.name
        if w.start:
            g = self.guard(f"task '{name}' window.start [{w.start[0]:g}, {w.start[1]:g}]")
            self.m.add(tv.start >= self.up(w.start[0])).only_enforce_if([tv.present, *g])
            self.m.add(tv.start <= self.down(w.start[1])).only_enforce_if([tv.present, *g])
        if w.end:
            g = self.guard(f"task '{name}' window.end [{w.end[0]:g}, {w.end[1]:g}]")
            self.m.add(tv.end >= self.up(w.end[0])).only_enforce_if([tv.present, *g])
            self.m.add(tv.end <= self.down(w.end[1])).only_enforce_if([tv.present, *g])

    def _vehicle_capacities(self) -> None:
        m = self.m
        providers: dict[str, int] = {}
        for v in self.mission.vehicles.values():
            for service, have in v.services.items():
                providers[service] = providers.get(service, 0) + (have > 0)
        for vname, v in self.mission.vehicles.items():
            # (interval, {service: units var}) for every recipe this vehicle may serve
            uses: list[tuple[cp.IntervalVar, dict[str, cp.IntVar], dict[str, float], cp.IntVar]] = []
            empty = False  # some of them may take no time: no-overlap would forbid those inside others, cumulative not
            for tv in self.tv.values():
                for i, r in enumerate(tv.task.recipes):
                    units = {s: u for (j, vn, s), u in tv.units.items() if j == i and vn == vname}
                    if units:
                        uses.append((tv.intervals[i], units, r.consumes, tv.takes_part[(i, vname)]))
                        empty = empty or tv.durations[i].proto.domain[0] == 0
            for service, have in v.services.items():
                if any(c.covers(service) and c.capacity <= have for c in v.colours):
                    continue  # a colour over this service already keeps its units within `have`
                if self.config.redundant and providers[service] == 1:
                    # the sole provider lends need × chosen: the fleet cumulative (constant
                    # demands) is this very constraint, and propagates better (PSPLIB plant)
                    continue
                items = [(iv, us[service]) for iv, us, _, _ in uses if service in us]
                if sum(_ub(u) for _, u in items) > have:
                    m.add_cumulative([iv for iv, _ in items], [u for _, u in items], have)
            for colour in v.colours:
                if colour.capacity == 1 and not empty:
                    self._unary_colour(vname, colour, uses)
                    continue
                ivs, demands = [], []
                for iv, us, _, _ in uses:
                    covered = [u for s, u in us.items() if colour.covers(s)]
                    if not covered:
                        continue
                    if len(covered) == 1:
                        d = covered[0]
                    else:
                        d = m.new_int_var(0, sum(_ub(u) for u in covered), f"c[{vname},{colour.name}]")
                        m.add(d == sum(covered))
                    ivs.append(iv)
                    demands.append(d)
                if sum(_ub(d) for d in demands) > colour.capacity:
                    m.add_cumulative(ivs, demands, colour.capacity)
            for res, amount in v.consumables.items():
                terms = [round(c[res] * CONSUMABLE_SCALE) * z for _, _, c, z in uses if c.get(res)]
                if terms:
                    g = self.guard(f"vehicle '{vname}' has {amount:g} {res}")
                    m.add(sum(terms) <= math.floor(amount * CONSUMABLE_SCALE + 1e-9)).only_enforce_if(g)
        if self.config.redundant:
            self._redundant()

    def _unary_colour(
        self,
        vname: str,
        colour: Colour,
        uses: list[tuple[cp.IntervalVar, dict[str, cp.IntVar], dict[str, float], cp.IntVar]],
    ) -> None:
        """Capacity 1: one optional interval per recipe the colour is used in, and a no-overlap.

        Equivalent to the cumulative with variable demands, but no-overlap propagates much
        harder (MSPSP: resources doing one thing at a time).
        """
        m = self.m
        ivs = []
        for iv, us, _, z in uses:
            covered = [u for s, u in us.items() if colour.covers(s)]
            if not covered:
                continue
            m.add(sum(covered) <= 1)  # a single task cannot exceed the colour either
            if len(covered) == len(us):
                lit = z  # every unit it lends is under the colour: in the colour iff taking part
            else:
                lit = m.new_bool_var(f"col[{vname},{colour.name},{iv.name}]")
                m.add(sum(covered) == lit)
            ivs.append(
                m.new_optional_interval_var(iv.start_expr(), iv.size_expr(), iv.end_expr(), lit, f"{iv.name}@{vname}")
            )
        if len(ivs) > 1:
            m.add_no_overlap(ivs)

    def _redundant(self) -> None:
        """Fleet-wide cumulatives on constant demands: implied, but they prune much harder.

        One per service and one over all services (MSPSP: with them CP-SAT proves most optima).
        """
        services = sorted({s for v in self.mission.vehicles.values() for s in v.services})
        for s in services:
            self._group_cumulative((s,))
        self._group_cumulative(tuple(services))

    def _group_cumulative(self, group: tuple[str, ...]) -> None:
        """Units of `group` the whole fleet can lend at once; adds the cumulative when it can bind."""
        cap = 0
        for v in self.mission.vehicles.values():
            mine = sum(v.services.get(s, 0) for s in group)
            # a colour bounds the units it covers; the others come on top
            bound = min(
                [mine] + [c.capacity + sum(v.services.get(s, 0) for s in group if not c.covers(s)) for c in v.colours]
            )
            cap += bound
        ivs, ds, peak = [], [], 0
        for tv in self.tv.values():
            most = 0
            for i, r in enumerate(tv.task.recipes):
                d = sum(r.needs.get(s, 0) for s in group)
                if d:
                    ivs.append(tv.intervals[i])
                    ds.append(d)
                    most = max(most, d)
            peak += most  # one recipe per task runs, so this is the most the tasks can ask at once
        if peak > cap and len(ivs) > 1:
            self.m.add_cumulative(ivs, ds, cap)

    def _travel(self) -> None:
        """Get there first; tasks at different points are done one after the other with travel."""
        m = self.m
        located = [tv for tv in self.tv.values() if tv.task.at is not None]
        for tv in located:
            if self.boundary.fixed_are_past and tv.task.name in self.fixed_names:
                continue  # done (or under way) before the vehicles are where vehicle_at says
            for vname, x in tv.in_task.items():
                v = self.mission.vehicles[vname]
                where, ready = self._start_of(vname)
                tt = 0.0 if where is None else self.travel.seconds(v, where, tv.task.at)
                if tt is None:
                    m.add(x == 0)
                    continue
                earliest = self.up(ready + tt)
                if earliest > 0:
                    m.add(tv.start >= earliest).only_enforce_if(x)
        self._before = self._precedes()
        # travel times depend on the vehicle only through its kind and speed: cache per class
        fences: dict[object, int] = {}  # and their geofence, when vehicles have their own
        cls = {
            n: (v.kind, v.speed, fences.setdefault(v.geofence, len(fences))) for n, v in self.mission.vehicles.items()
        }
        times: dict[tuple[tuple[str, float, int], str, str], int | None] = {}

        def secs(vname: str, p: str, q: str) -> int | None:
            key = (cls[vname], p, q)
            if key not in times:
                times[key] = self.travel.steps(self.mission.vehicles[vname], p, q, self.step)
            return times[key]

        self._secs = secs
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
        self.lazy = not self.explain and not self.boundary.fixed and pairs > self.config.lazy_pairs
        self.added: set[tuple[str, str, str]] = set()  # (task, task, vehicle) pairs in the model
        self._order_of: dict[tuple[str, str], cp.IntVar] = {}
        self._located = located
        if not self.lazy:
            self.add_all_pairs()

    def add_all_pairs(self) -> None:
        """Every pair not in the model yet: the lazy model becomes the full one."""
        located = self._located
        for a_i, a in enumerate(located):
            for b in located[a_i + 1 :]:
                if a.task.at == b.task.at:
                    continue
                names = [n for n in a.in_task if n in b.in_task and (a.task.name, b.task.name, n) not in self.added]
                if names:
                    self.add_pair(a, b, names)

    def add_pair(self, a: _TaskVars, b: _TaskVars, vehicles: Iterable[str] | None = None) -> None:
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
        for vname in shared:
            ab, ba = self._secs(vname, a.task.at, b.task.at), self._secs(vname, b.task.at, a.task.at)
            if ab is None or ba is None:
                m.add_bool_or([not_a[vname], not_b[vname]])
                continue
            groups.setdefault((ab, ba), []).append(vname)
        if not groups:
            return
        # a precedence already orders them (when both are done): no order literal needed
        before = self._before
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

    def broken_pairs(self, tasks: Iterable[ScheduledTask]) -> list[tuple[str, str, str]]:
        """When some vehicle does two tasks (sorted by start) without time to travel, the
        (task, task, vehicle) pairs to add."""
        index = {name: i for i, name in enumerate(self.tv)}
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
                    tt = self._secs(vname, a.at, b.at)
                    broken = broken or tt is None or b.start < a.end + tt  # sorted by start: a first
        # every pair each vehicle does in a broken solution, not only the broken ones: the
        # search tends to keep who does what, so this saves rounds (generated 200 × 40)
        return sorted(out) if broken else []

    def _precedes(self) -> dict[str, set[str]]:
        """For each task, the tasks that must follow it whenever both are done (direct `after` only).

        Only direct links count: a dropped task in between lifts a transitive order.
        """
        out: dict[str, set[str]] = {}
        for tv in self.tv.values():
            for pred in tv.task.after:
                out.setdefault(pred, set()).add(tv.task.name)
        return out

    def _precedence(self) -> None:
        m = self.m
        for tv in self.tv.values():
            for pred in tv.task.after:
                p = self.tv[pred]
                g = self.guard(f"task '{tv.task.name}' after '{pred}'")
                m.add(tv.start >= p.end).only_enforce_if([p.present, tv.present, *g])
                if p.task.max_latency is not None:
                    g = self.guard(f"max_latency {p.task.max_latency:g} s of '{pred}' before '{tv.task.name}'")
                    m.add(tv.start - p.end <= self.down(p.task.max_latency)).only_enforce_if(
                        [p.present, tv.present, *g]
                    )

    def _goals(self) -> None:
        m, goals = self.m, self.mission.goals
        achieved: dict[str, cp.IntVar] = {name: tv.present for name, tv in self.tv.items()}

        def lit(name: str) -> cp.IntVar:
            if name in achieved:
                return achieved[name]
            g = goals[name]
            kids = [lit(c) for c in g.children]
            a = m.new_bool_var(f"goal[{name}]")
            if g.op == "all":
                m.add_min_equality(a, kids)
            else:
                m.add_max_equality(a, kids)
            achieved[name] = a
            return a

        for root in self.mission.root_goals():
            m.add(lit(root) == 1).only_enforce_if(
                self.guard(f"goal '{root}' ({goals[root].op} of {', '.join(goals[root].children)})")
            )

    def _greedy(self) -> Schedule | None:
        """A quick list schedule to start the search from (a hint, never a constraint).

        Tasks in precedence order, each by the first recipe it can staff, every vehicle doing
        one task at a time and travelling between points. Required tasks first; when that
        breaks a window or a latency, optional ones too where they fit, which keeps successors
        nearer their predecessors (generated 200 × 40: skipping them broke a latency). On
        generated missions of 100+ tasks CP-SAT otherwise spends most of its time looking for
        a first solution.
        """
        first = self._list_schedule(optional=False)
        if first is None or self._holds(first):
            return first
        second = self._list_schedule(optional=True)
        return second if second is not None and self._holds(second) else first

    def _holds(self, s: Schedule) -> bool:
        """Whether a list schedule keeps every window and latency (what it does not build in)."""
        done = {t.task: t for t in s.tasks}
        for st in s.tasks:
            task = self.mission.tasks[st.task]
            w = task.window
            if w.start and not w.start[0] <= st.start <= w.start[1]:
                return False
            if w.end and not w.end[0] <= st.end <= w.end[1]:
                return False
            for pred in task.after:
                lat = self.mission.tasks[pred].max_latency
                if pred in done and lat is not None and st.start - done[pred].end > lat:
                    return False
        return True

    def _list_schedule(self, *, optional: bool) -> Schedule | None:
        mission = self.mission
        free = {n: self._start_of(n) for n in mission.vehicles}  # name -> (point, time free)
        used: dict[str, dict[str, float]] = {n: {} for n in mission.vehicles}
        done: dict[str, ScheduledTask] = {}
        order = list(_topological(mission))
        for name in order:
            task = mission.tasks[name]
            if name not in self.required and not optional:
                continue
            ready = max([done[p].end for p in task.after if p in done] + [self.boundary.not_before])
            if task.window.start:
                ready = max(ready, task.window.start[0])
            best: ScheduledTask | None = None
            for r in task.recipes:
                st = self._staff(task, r, ready, free, used)
                if st is not None and (best is None or st.end < best.end):
                    best = st
                    if not task.window.end or st.end <= task.window.end[1]:
                        break
            if name not in self.required and (best is None or (task.window.end and best.end > task.window.end[1])):
                continue  # skipped, as the solver may
            if best is None:
                return None  # nothing sensible to suggest; let the solver search
            done[name] = best
            r = task.recipe(best.recipe)
            for vname in best.agents:
                free[vname] = (task.at if task.at is not None else free[vname][0], best.end)
                for res, q in r.consumes.items():
                    used[vname][res] = used[vname].get(res, 0.0) + q
        tasks = tuple(done.values())
        makespan = max((t.end for t in tasks), default=0.0)
        return Schedule(
            mission=mission.name, status="feasible", objective=0.0, makespan=makespan, solve_seconds=0.0, tasks=tasks
        )

    def _staff(
        self, task: Task, r, ready: float, free: dict[str, tuple[str | None, float]], used: dict[str, dict[str, float]]
    ) -> ScheduledTask | None:
        """Units of recipe r from the vehicles that can start it earliest, or None if it cannot be staffed."""
        if self.up(r.duration[0]) > self.down(r.duration[1]):
            return None
        agents: dict[str, dict[str, int]] = {}
        start = ready
        for service, need in r.needs.items():
            for _ in range(need):
                best: tuple[float, str] | None = None
                for vname, v in self.mission.vehicles.items():
                    mine = agents.get(vname, {})
                    if mine.get(service, 0) >= v.services.get(service, 0):
                        continue
                    trial = {**mine, service: mine.get(service, 0) + 1}
                    if any(sum(n for s, n in trial.items() if c.covers(s)) > c.capacity for c in v.colours):
                        continue
                    if any(
                        used[vname].get(res, 0.0) + q > v.consumables[res] + 1e-9
                        for res, q in r.consumes.items()
                        if res in v.consumables
                    ):
                        continue
                    where, at = free[vname]
                    tt = 0.0 if task.at is None or where is None else self.travel.seconds(v, where, task.at)
                    if tt is None:
                        continue
                    t = self.seconds(self.up(at + tt))
                    if best is None or t < best[0]:
                        best = (t, vname)
                if best is None:
                    return None
                start = max(start, best[0])
                agents.setdefault(best[1], {})[service] = agents.get(best[1], {}).get(service, 0) + 1
        first = self.up(start)
        return ScheduledTask(
            task=task.name,
            recipe=r.name,
            start=self.seconds(first),
            end=self.seconds(first + self.up(r.duration[0])),
            agents=agents,
            at=task.at,
        )

    def _hint(self, hint: Schedule) -> None:
        """Warm start from a previous plan (repair): same recipes, times and vehicles where possible."""
        self.hint_tasks(hint.tasks)

    def hint_tasks(self, tasks: Iterable[ScheduledTask]) -> None:
        """Hint every variable the scheduled tasks decide (absent tasks: not present)."""
        m = self.m
        chosen = {t.task: t for t in tasks}
        for name, tv in self.tv.items():
            st = chosen.get(name)
            m.add_hint(tv.present, st is not None)
            if st is None:
                continue
            m.add_hint(tv.start, self.near(st.start))
            m.add_hint(tv.end, self.near(st.end))
            for i, r in enumerate(tv.task.recipes):
                m.add_hint(tv.recipe_on[i], r.name == st.recipe)
            for (i, vname, service), u in tv.units.items():
                on = tv.task.recipes[i].name == st.recipe
                m.add_hint(u, st.agents.get(vname, {}).get(service, 0) if on else 0)
            for (i, vname), z in tv.takes_part.items():
                m.add_hint(z, tv.task.recipes[i].name == st.recipe and vname in st.agents)
            for vname, x in tv.in_task.items():
                m.add_hint(x, vname in st.agents)
            for i, r in enumerate(tv.task.recipes):
                if r.name == st.recipe:
                    m.add_hint(tv.durations[i], self.near(st.end) - self.near(st.start))
        # the travel literals too: a complete hint is taken as a first solution at once
        for a_first, a, b in self.orders:
            sa, sb = chosen.get(a.task.name), chosen.get(b.task.name)
            m.add_hint(a_first, sa is not None and sb is not None and sa.start <= sb.start)
        for y, a, b, names in self.shares:
            sa, sb = chosen.get(a.task.name), chosen.get(b.task.name)
            m.add_hint(y, sa is not None and sb is not None and any(n in sa.agents and n in sb.agents for n in names))
        m.add_hint(self.makespan, self.near(max((t.end for t in chosen.values()), default=0.0)))


class _Progress(cp.CpSolverSolutionCallback):
    """Reports improvements; on a lazy travel model it also rejects solutions that break a pair not yet added."""

    def __init__(self, started: float, report: Callable[[float, float], None] | None, model: _Model) -> None:
        super().__init__()
        self.started, self.report, self.model = started, report, model
        self.first: float | None = None
        self.best: tuple[list[ScheduledTask], list[str]] | None = None  # last solution that breaks nothing
        self.broken: list[tuple[str, str, str]] = []
        self.reported: float | None = None

    def on_solution_callback(self) -> None:
        now = time.perf_counter() - self.started
        if self.model.lazy:
            tasks, dropped = _scheduled(self.model, self.value, self.boolean_value)
            broken = self.model.broken_pairs(tasks)
            if broken:
                # plan() adds these pairs and solves again from the best plan so far (searching on
                # from a broken incumbent could waste the rest of the time limit)
                self.broken = broken
                self.stop_search()
                return
            self.best = (tasks, dropped)
        if self.first is None:
            self.first = now
        objective = self.objective_value * self.model.objective_unit
        if self.report and (self.reported is None or objective < self.reported):  # a new round repeats its hint
            self.reported = objective
            self.report(now, objective)


def _topological(mission: Mission) -> Iterable[str]:
    """Task names, every task after those it lists in `after` (the loader rejects cycles)."""
    # depth first with an explicit stack: a chain of 5,000 tasks each after the last is a file the
    # loader accepts, and would pass Python's recursion limit
    seen: set[str] = set()
    out: list[str] = []
    for root in mission.tasks:
        if root in seen:
            continue
        seen.add(root)
        stack = [(root, iter(mission.tasks[root].after))]
        while stack:
            name, preds = stack[-1]
            for p in preds:
                if p not in seen:
                    seen.add(p)
                    stack.append((p, iter(mission.tasks[p].after)))
                    break
            else:
                stack.pop()
                out.append(name)
    return out


def _ub(var: cp.IntVar) -> int:
    # the proto's repeated field does not support negative indexing
    dom = var.proto.domain
    return dom[len(dom) - 1]


def plan(
    mission: Mission,
    config: PlannerConfig | None = None,
    *,
    boundary: Boundary | None = None,
    hint: Schedule | None = None,
) -> Schedule:
    """Solve the mission into a Schedule; raises PlanningError when infeasible or out of time."""
    config = config or PlannerConfig()
    started = time.perf_counter()
    travel = TravelModel(mission)  # distances found once, for the static check and the model
    static = _static_conflicts(mission, boundary, travel)
    if static:  # a required task no recipe of which this fleet can serve: no need to search
        raise PlanningError(f"mission '{mission.name}' is infeasible", status="infeasible", conflicts=static)
    model = _Model(mission, config, boundary, hint, explain=False, travel=travel)
    solver = _solver(config)
    if len(model.m.proto.constraints) > LARGE_MODEL:
        # Big travel models (generated 100 tasks × 20 vehicles: ~100k constraints) spend most of
        # the time limit in presolve; a light presolve reaches the greedy start much sooner.
        solver.parameters.cp_model_probing_level = 0
        solver.parameters.symmetry_level = 0
        solver.parameters.max_presolve_iterations = 1
    elif config.workers >= 2 and not model.lazy:
        _portfolio(solver, model)
    progress = _Progress(started, config.on_solution, model)
    solving = time.perf_counter()
    status = solver.solve(model.m, progress)
    rounds = 0
    while progress.broken:
        # lazy travel: the solution broke pairs not in the model yet; add them, restart from the best plan
        by_pair: dict[tuple[str, str], list[str]] = {}
        for a, b, vname in progress.broken:
            by_pair.setdefault((a, b), []).append(vname)
        for (a, b), names in by_pair.items():
            model.add_pair(model.tv[a], model.tv[b], names)
        rounds += 1
        if rounds == LAZY_ROUNDS:
            # the relaxation stays weak (generated 200 × 40: rejected solutions 20–45 % better than
            # the plans): after a few rounds, which found a first plan fast, the full model
            model.add_all_pairs()
        if progress.best is not None:
            model.m.clear_hints()
            model.hint_tasks(progress.best[0])
        left = config.time_limit - (time.perf_counter() - solving)
        if left <= 0:
            break  # progress.broken stays set: the last solve's solution is not a plan
        progress.broken = []
        solver.parameters.max_time_in_seconds = left
        status = solver.solve(model.m, progress)
    seconds = time.perf_counter() - started
    if model.lazy and status != cp.INFEASIBLE:
        # only the solutions the callback accepted are plans; optimal when the last solve proved it
        if progress.best is None:
            status = cp.UNKNOWN
        else:
            proven = status == cp.OPTIMAL and not progress.broken
            return _extract(
                model,
                solver,
                "optimal" if proven else "feasible",
                seconds,
                first=progress.first,
                found=progress.best,
                reproducible=proven and config.workers == 1,
            )
    if status == cp.OPTIMAL and config.workers >= 2 and config.reproducible and not model.lazy:
        left = config.time_limit - (time.perf_counter() - solving)
        canon = _canonical(model, solver, config, max(left, CANONICAL_SECONDS))
        return _extract(
            model,
            solver,
            "optimal",
            time.perf_counter() - started,
            first=progress.first,
            values=canon,
            reproducible=canon is not None,
        )
    if status in (cp.OPTIMAL, cp.FEASIBLE):
        # one worker searches in one order: its optimum is the same every time (a time limit is not)
        return _extract(
            model,
            solver,
            "optimal" if status == cp.OPTIMAL else "feasible",
            seconds,
            first=progress.first,
            reproducible=status == cp.OPTIMAL and config.workers == 1,
        )
    if status == cp.INFEASIBLE:
        conflicts = explain_infeasibility(mission, config, boundary, travel) if config.explain else ()
        raise PlanningError(f"mission '{mission.name}' is infeasible", status="infeasible", conflicts=conflicts)
    raise PlanningError(
        f"no plan found for mission '{mission.name}' within {config.time_limit:g} s "
        f"(solver status {solver.status_name(status)}); try a longer --time-limit",
        status="unknown",
    )


def explain_infeasibility(
    mission: Mission, config: PlannerConfig, boundary: Boundary | None = None, travel: TravelModel | None = None
) -> tuple[str, ...]:
    """Name a set of constraints that cannot hold together, in the operator's words."""
    travel = travel or TravelModel(mission)
    static = _static_conflicts(mission, boundary, travel)
    if static:
        return static
    model = _Model(mission, config, boundary, None, explain=True, travel=travel)
    model.m.add_assumptions(model.guard_lits)
    solver = _solver(PlannerConfig(time_limit=max(5.0, config.time_limit), workers=1, seed=config.seed))
    status = solver.solve(model.m)
    if status != cp.INFEASIBLE:
        return ("the constraints conflict only in combination; no smaller explanation was found in time",)
    core = solver.sufficient_assumptions_for_infeasibility()
    words = [model.guards[i] for i in core if i in model.guards]
    if not words:
        return ("vehicle capacities (service units and colours) cannot hold every required task at once",)
    return tuple(words)


def _static_conflicts(
    mission: Mission, boundary: Boundary | None = None, travel: TravelModel | None = None
) -> tuple[str, ...]:
    """Conflicts visible without solving: a required task no recipe of which the fleet can serve,
    naming the services each recipe misses."""
    boundary = boundary or Boundary()
    fixed = {f.task for f in boundary.fixed}
    travel = travel or TravelModel(mission)
    out = []
    for name in mission.required_tasks():
        t = mission.tasks[name]
        if name in fixed:
            continue
        reasons = []
        for r in t.recipes:
            short = []
            for s, need in r.needs.items():
                offered = sum(v.services.get(s, 0) for v in mission.vehicles.values())
                have = sum(
                    v.services.get(s, 0)
                    for n, v in mission.vehicles.items()
                    if t.at is None or _can_reach(travel, v, boundary.vehicle_at.get(n, (v.start, 0.0))[0], t.at)
                )
                if not offered:
                    short.append(f"{s} (no vehicle offers it)")
                elif have < need:
                    fenced = [
                        f"{n}: {why}"
                        for n, v in mission.vehicles.items()
                        if v.services.get(s, 0)
                        and (why := travel.blocked(v, boundary.vehicle_at.get(n, (v.start, 0.0))[0], t.at))
                    ]
                    short.append(
                        f"{s} {need} needed, {have} can get there"
                        + (f" (geofence: {'; '.join(fenced)})" if fenced else "")
                    )
            if not short:
                break
            reasons.append(f"recipe '{r.name}' needs " + "; ".join(short))
        else:
            out.append(f"task '{t.name}' is required and no recipe of it can be served: " + " | ".join(reasons))
    return tuple(sorted(out))


def _can_reach(travel: TravelModel, v, where: str | None, to: str) -> bool:
    return where is None or travel.seconds(v, where, to) is not None


def _portfolio(solver: cp.CpSolver, model: _Model) -> None:
    """Two full searches instead of one and the LNS portfolio: the schedule-order strategy alone
    (`fixed`) next to the default LP search.

    With 2 workers CP-SAT runs one full search and gives the other thread to LNS, which improves
    plans but proves nothing; on MSPSP the fixed schedule-order search proves most optima the
    default search does not (60 s each: 32 of 32 proven, median 1.0 s, against 23 and 4.6-11.9 s
    with the LNS thread; PSPLIB j30 keeps 27 proven). Once every start is set, that search takes
    vehicles into tasks first (who does what is then decided by the search, not by the default
    heuristic). A single worker searches as before (tests pin workers=1, seed 0).
    """
    solver.parameters.subsolvers.extend(["fixed", "default_lp"])
    solver.parameters.num_full_subsolvers = 2
    takes_part = [z for tv in model.tv.values() for z in tv.takes_part.values()]
    if takes_part:
        model.m.add_decision_strategy(takes_part, cp.CHOOSE_FIRST, cp.SELECT_MAX_VALUE)


def _solver(config: PlannerConfig) -> cp.CpSolver:
    s = cp.CpSolver()
    # CP-SAT's own SIGINT handler is left at SIG_DFL after every solve, so the next Ctrl-C killed the process
    # outright: `gcs run` could not make its armed fleet safe (measured: exit by signal 2)
    s.parameters.catch_sigint_signal = False
    s.parameters.max_time_in_seconds = config.time_limit
    s.parameters.num_workers = config.workers
    s.parameters.random_seed = config.seed
    return s


def _canonical(model: _Model, solver: cp.CpSolver, config: PlannerConfig, seconds: float) -> cp.CpSolver | None:
    """The proven optimum found again by one worker, the objective fixed at its value: the plan then
    depends on the mission, the limits and the seed only, not on which thread found which optimum first.

    Two workers search side by side (see _portfolio) and share what they find, so which of several
    optimal plans comes out depended on thread timing (issue 11: other item sets from one file, most
    under load). CP-SAT's deterministic parallel mode (`interleave_search`) synchronises its workers
    only every unit of deterministic time: on MSPSP it proved 29 of 32 optima in 60 s instead of 32,
    medians 3× longer; a lexicographic tie-break term makes every proof harder. This re-solve keeps
    the portfolio's proofs and adds one presolve and a search that knows the optimum: on the bundled
    examples and generated missions up to 25 × 6 it needs at most 0.008 of the 0.1 deterministic
    seconds of CANONICAL_DTIME.
    A mission whose re-solve does not fit the budget keeps the portfolio's plan (stats: reproducible
    false); so does one whose optimum is not proven in the time limit.
    """
    m = model.m.clone()
    obj = m.proto.objective
    value = round(solver.objective_value / (obj.scaling_factor or 1.0) - obj.offset)
    fix = m.proto.constraints.add()
    fix.linear.vars.extend(obj.vars)
    fix.linear.coeffs.extend(obj.coeffs)
    fix.linear.domain.extend([value, value])
    s = cp.CpSolver()
    s.parameters.catch_sigint_signal = False  # see _solver
    s.parameters.num_workers = 1
    s.parameters.random_seed = config.seed
    s.parameters.max_time_in_seconds = seconds
    s.parameters.max_deterministic_time = CANONICAL_DTIME  # the same budget, whatever the load
    s.parameters.search_branching = cp.FIXED_SEARCH  # the model's schedule order: finds it soonest
    status = s.solve(m)
    return s if status in (cp.OPTIMAL, cp.FEASIBLE) else None


def _scheduled(
    model: _Model, value: Callable[[cp.IntVar], int], boolean: Callable[[cp.IntVar], bool]
) -> tuple[list[ScheduledTask], list[str]]:
    """The tasks a solution schedules (by start) and the names of those it drops."""
    tasks: list[ScheduledTask] = []
    dropped: list[str] = []
    fixed = {f.task: f for f in model.boundary.fixed}
    for name, tv in model.tv.items():
        if not boolean(tv.present):
            dropped.append(name)
            continue
        i = next(i for i, on in enumerate(tv.recipe_on) if boolean(on))
        agents: dict[str, dict[str, int]] = {}
        for (j, vname, service), u in tv.units.items():
            if j == i:
                n = value(u)
                if n:
                    agents.setdefault(vname, {})[service] = n
        if name in fixed:  # its times as given, to the millisecond, even off the grid
            start, end = fixed[name].start, fixed[name].end
        else:
            start, end = model.seconds(value(tv.start)), model.seconds(value(tv.end))
        tasks.append(
            ScheduledTask(task=name, recipe=tv.task.recipes[i].name, start=start, end=end, agents=agents, at=tv.task.at)
        )
    tasks.sort(key=lambda t: (t.start, t.end, t.task))
    return tasks, dropped


def _extract(
    model: _Model,
    solver: cp.CpSolver,
    status: Status,
    seconds: float,
    *,
    first: float | None,
    found: tuple[list[ScheduledTask], list[str]] | None = None,
    values: cp.CpSolver | None = None,
    reproducible: bool = False,
) -> Schedule:
    """The schedule of `found`, or of the solution in `values` (else `solver`); figures from `solver`."""
    mission = model.mission
    at = values or solver
    tasks, dropped = found if found is not None else _scheduled(model, at.value, at.boolean_value)
    travel = _legs(model, tasks)
    makespan = max((t.end for t in tasks), default=0.0)
    return Schedule(
        mission=mission.name,
        status=status,
        objective=objective_value(mission, tasks, makespan),
        makespan=makespan,
        solve_seconds=seconds,
        tasks=tuple(tasks),
        dropped=tuple(sorted(dropped)),
        travel=travel,
        goals=goals_met(mission, tasks),
        stats={
            "best_bound": solver.best_objective_bound * model.objective_unit,
            "first_solution_seconds": first,
            "conflicts": solver.num_conflicts,
            "branches": solver.num_branches,
            "time_step": model.step / 1000,
            "reproducible": reproducible,
        },
    )


def goals_met(mission: Mission, tasks: Iterable[ScheduledTask]) -> tuple[GoalMet, ...]:
    """Each goal of the mission (in its order): met or not, and by which scheduled tasks."""
    scheduled = {t.task for t in tasks}
    memo: dict[str, tuple[bool, tuple[str, ...]]] = {}

    def value(name: str) -> tuple[bool, tuple[str, ...]]:
        if name in mission.tasks:
            return (True, (name,)) if name in scheduled else (False, ())
        if name not in memo:
            g = mission.goals[name]
            kids = [value(c) for c in g.children]
            met = all(k[0] for k in kids) if g.op == "all" else any(k[0] for k in kids)
            counted = [k[1] for k in kids if g.op == "all" or k[0]]
            memo[name] = (met, tuple(dict.fromkeys(t for ts in counted for t in ts)))
        return memo[name]

    return tuple(GoalMet(goal=n, op=g.op, met=value(n)[0], tasks=value(n)[1]) for n, g in mission.goals.items())


def objective_value(mission: Mission, tasks: Iterable[ScheduledTask], makespan: float) -> float:
    """DESIGN.md's objective: time × makespan + cost × Σ cost − reward × Σ reward."""
    w = mission.weights
    cost = reward = 0.0
    for st in tasks:
        r = mission.tasks[st.task].recipe(st.recipe)
        cost += r.cost
        reward += r.reward
    return w.time * makespan + w.cost * cost - w.reward * reward


def _legs(model: _Model, tasks: list[ScheduledTask]) -> tuple[TravelLeg, ...]:
    """Chain each vehicle from where it starts through the points of its located tasks."""
    legs = []
    past = model.fixed_names if model.boundary.fixed_are_past else set()
    for vname, v in model.mission.vehicles.items():
        where, free_at = model._start_of(vname)
        # a branch: the fixed tasks are behind the vehicle, except one still running where it is
        free_at = max(
            [free_at]
            + [t.end for t in tasks if t.task in past and vname in t.agents and t.at == where and t.end > free_at]
        )
        mine = [t for t in tasks if vname in t.agents and t.at is not None and t.task not in past]
        for t in mine:  # already sorted by start
            if where is None:
                where = t.at
            if t.at != where:
                route = model.travel.route(v, where, t.at)
                assert route is not None  # the model only lets a vehicle go where it can
                secs = model.travel.seconds(v, where, t.at) or 0.0
                arrive = math.ceil((free_at + secs) * 1000 - 1e-6) / 1000  # to the millisecond, rounded up
                legs.append(TravelLeg(agent=vname, origin=where, to=t.at, start=free_at, end=arrive, path=route.path))
                where = t.at
            free_at = max(free_at, t.end) if t.at == where else t.end
        # tasks without a point do not move the vehicle
    legs.sort(key=lambda leg: (leg.start, leg.agent))
    return tuple(legs)
