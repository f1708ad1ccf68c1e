"""The CP-SAT model of a mission: task, recipe and allocation variables, windows, precedence, goals, objective.

Times are whole steps of the mission's time grid (`missions.model.time_grid_ms`: the file's
`resolution`, else the coarsest step, at most 1 s, on which every duration, window and latency of
the file lies), so plans keep the file's times exactly; travel is rounded up to the grid, and a bound
off the grid (only with an explicit `resolution`) is rounded inward. One optional interval per (task, recipe) shares the
task's start and end; service units are integer allocations per vehicle; vehicles' units, colours
and consumables are cumulative / linear constraints (`capacity.py`); moving between points is a pairwise
disjunction with the vehicle's travel time (`travel_pairs.py`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from ortools.sat.python import cp_model as cp

from missions.errors import PlanningError
from missions.model import Mission, Task, time_grid_ms
from missions.planner.capacity import add_capacities, upper_bound
from missions.planner.config import MAX_STEPS, SCALE, Boundary, Perturbation, PlannerConfig
from missions.planner.implied import add_implied
from missions.planner.survey_groups import add_survey_groups
from missions.planner.travel_pairs import TravelPairs, add_arrivals
from missions.schedule import ScheduledTask
from missions.travel import TravelModel, down_steps, up_steps


@dataclass
class TaskVars:
    """The variables of one task."""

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


class PlanModel:
    """One CP-SAT model of a mission; `guards` maps assumption literals to plain-words constraints.

    Built whole in `__init__` (tasks, capacities, travel, precedence, goals, objective); the lazy
    travel pairs (`pairs`) may add constraints later, and the solver reads `m`.
    """

    def __init__(
        self,
        mission: Mission,
        config: PlannerConfig,
        boundary: Boundary | None,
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
        self.tv: dict[str, TaskVars] = {}
        fixed = {f.task: f for f in self.boundary.fixed}
        for name, task in mission.tasks.items():
            self.tv[name] = self._task(task, fixed.get(name))
        add_capacities(self)
        located = [tv for tv in self.tv.values() if tv.task.at is not None]
        add_arrivals(self, located)
        self.pairs = TravelPairs(self, located)
        self._precedence()
        add_survey_groups(self)
        self._goals()
        self.makespan = self.m.new_int_var(0, self.horizon, "makespan")
        self.implied_constraints: list[int] = []  # indices of what implied.py adds (the re-solve drops them)
        if config.implied and not explain:
            add_implied(self)
        # on a 1/SCALE grid of objective units: the time term per step is w.time × step seconds, so
        # both terms are counted in step/d and 1000/d units, d = gcd(step, 1000) (1 s grid: as ever)
        d = math.gcd(self.step, 1000)
        self.objective_unit = d / (SCALE * 1000)
        self._objective(d)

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

    def start_of(self, name: str) -> tuple[str | None, float]:
        """Where and when a vehicle becomes free: the boundary's, else its start at time 0."""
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
            where = self.start_of(name)[0]
            for a in ([where] if where is not None else []) + used:
                for b in used:
                    s = self.travel.seconds(v, a, b)
                    if s is not None:
                        longest = max(longest, s)
        located = sum(1 for t in self.mission.tasks.values() if t.at)
        tasks = (*self.mission.tasks.values(), *self.mission.surveys.values())  # a survey's window is its own
        windows = [w for t in tasks for w in (t.window.start, t.window.end) if w]
        latest_window = max((w[1] for w in windows), default=0.0)
        fixed_end = max((f.end for f in self.boundary.fixed), default=0.0)
        ready = max((tm for _, tm in self.boundary.vehicle_at.values()), default=0.0)
        base = max(latest_window, fixed_end, ready, self.boundary.not_before)
        return self.up(base + total + longest * (located + 1)) + 1

    # --- the model -----------------------------------------------------------------------
    def _objective(self, d: int) -> None:
        """Makespan, recipe costs and rewards (and the perturbation), then the search order."""
        m, mission, makespan = self.m, self.mission, self.makespan
        for v in self.tv.values():
            m.add(makespan >= v.end).only_enforce_if(v.present)
        w = mission.weights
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

    def _task(self, task: Task, fixed: ScheduledTask | None) -> TaskVars:
        m, H = self.m, self.horizon
        name = task.name
        present = m.new_bool_var(f"present[{name}]")
        lo = 0 if fixed else self.up(self.boundary.not_before)
        start = m.new_int_var(lo, H, f"start[{name}]")
        end = m.new_int_var(lo, H, f"end[{name}]")
        tv = TaskVars(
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

    def _allocate(self, tv: TaskVars, i: int, fixed: ScheduledTask | None) -> None:
        """Service units of recipe i drawn from the vehicles that offer them and can get there."""
        m, task = self.m, tv.task
        r = task.recipes[i]
        on = tv.recipe_on[i]
        vehicles_used: dict[str, list[cp.IntVar]] = {}
        for service, need in r.needs.items():
            supply = []
            for vname, v in self.mission.vehicles.items():
                have = v.services.get(service, 0)
                if have <= 0 or not r.open_to(vname):
                    continue
                if task.at is not None:
                    where, _ = self.start_of(vname)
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
            if sum(upper_bound(u) for u in supply) < need:
                m.add(on == 0)
            m.add(sum(supply) == need * on)
        for vname, us in vehicles_used.items():
            z = m.new_bool_var(f"z[{task.name},{r.name},{vname}]")
            for u in us:
                m.add(u <= upper_bound(u) * z)
            m.add(sum(us) >= z)
            tv.takes_part[(i, vname)] = z

    def _windows(self, tv: TaskVars) -> None:
        w, name = tv.task.window, tv.task.name
        if w.start:
            g = self.guard(f"task '{name}' window.start [{w.start[0]:g}, {w.start[1]:g}]")
            self.m.add(tv.start >= self.up(w.start[0])).only_enforce_if([tv.present, *g])
            self.m.add(tv.start <= self.down(w.start[1])).only_enforce_if([tv.present, *g])
        if w.end:
            g = self.guard(f"task '{name}' window.end [{w.end[0]:g}, {w.end[1]:g}]")
            self.m.add(tv.end >= self.up(w.end[0])).only_enforce_if([tv.present, *g])
            self.m.add(tv.end <= self.down(w.end[1])).only_enforce_if([tv.present, *g])

    def _precedence(self) -> None:
        m = self.m
        for tv in self.tv.values():
            for pred in tv.task.after:
                p = self.tv[pred]
                g = self.guard(f"task '{tv.task.name}' after '{pred}'")
                m.add(tv.start >= p.end).only_enforce_if([p.present, tv.present, *g])
                if p.task.max_latency is not None and tv.task.piece is None:  # a survey piece: survey_groups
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
