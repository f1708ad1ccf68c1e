"""Build → solve → extract: `plan()` solves a mission into a Schedule, with lazy travel rounds on big missions.

On big missions the travel pairs enter the model lazily: a solution that breaks one is rejected and
the pairs its vehicles share are added, a few rounds, then all of them.
"""

from __future__ import annotations

import time
from collections.abc import Callable

from ortools.sat.python import cp_model as cp

from missions.errors import PlanningError
from missions.model import Mission
from missions.planner.config import CANONICAL_SECONDS, LARGE_MODEL, LAZY_ROUNDS, Boundary, PlannerConfig
from missions.planner.explain import explain_infeasibility, static_conflicts
from missions.planner.extract import extract, scheduled
from missions.planner.greedy import greedy_start
from missions.planner.hints import hint_tasks
from missions.planner.implied import relabel
from missions.planner.model import PlanModel
from missions.planner.solver import canonical, new_solver, portfolio
from missions.schedule import Schedule, ScheduledTask
from missions.travel import TravelModel


class _Progress(cp.CpSolverSolutionCallback):
    """Reports improvements; on a lazy travel model it also rejects solutions that break a pair not yet added."""

    def __init__(self, started: float, report: Callable[[float, float], None] | None, model: PlanModel) -> None:
        super().__init__()
        self.started, self.report, self.model = started, report, model
        self.first: float | None = None
        self.best: tuple[list[ScheduledTask], list[str]] | None = None  # last solution that breaks nothing
        self.broken: list[tuple[str, str, str]] = []
        self.reported: float | None = None

    def on_solution_callback(self) -> None:
        now = time.perf_counter() - self.started
        if self.model.pairs.lazy:
            tasks, dropped = scheduled(self.model, self.value, self.boolean_value)
            broken = self.model.pairs.broken(tasks)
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
    static = static_conflicts(mission, boundary, travel)
    if static:  # a required task no recipe of which this fleet can serve: no need to search
        raise PlanningError(f"mission '{mission.name}' is infeasible", status="infeasible", conflicts=static)
    model = build(mission, config, boundary, hint, travel)
    solver = new_solver(config)
    if len(model.m.proto.constraints) > LARGE_MODEL:
        # Big travel models (generated 100 tasks × 20 vehicles: ~100k constraints) spend most of
        # the time limit in presolve; a light presolve reaches the greedy start much sooner.
        solver.parameters.cp_model_probing_level = 0
        solver.parameters.symmetry_level = 0
        solver.parameters.max_presolve_iterations = 1
    elif config.workers >= 2 and not model.pairs.lazy:
        portfolio(solver, model)
    progress = _Progress(started, config.on_solution, model)
    solving = time.perf_counter()
    status = solver.solve(model.m, progress)
    if progress.broken:
        status = _lazy_rounds(model, solver, progress, status, solving + config.time_limit)
    return _outcome(model, solver, status, progress, config, started, solving, travel)


def build(
    mission: Mission, config: PlannerConfig, boundary: Boundary | None, hint: Schedule | None, travel: TravelModel
) -> PlanModel:
    """The model, hinted with `hint`, else (nothing fixed) with the greedy start."""
    model = PlanModel(mission, config, boundary, explain=False, travel=travel)
    if hint is None and not model.boundary.fixed:
        hint = greedy_start(model)
    if hint is not None:
        hint_tasks(model, relabel(model, hint).tasks)  # into the vehicles' order symmetry breaking keeps
    return model


def _lazy_rounds(
    model: PlanModel, solver: cp.CpSolver, progress: _Progress, status: cp.CpSolverStatus, deadline: float
) -> cp.CpSolverStatus:
    """Lazy travel: while the solution breaks pairs not in the model yet, add them and restart from the best plan.

    Solves until `deadline` (perf_counter); returns the last solve's status.
    """
    rounds = 0
    while progress.broken:
        by_pair: dict[tuple[str, str], list[str]] = {}
        for a, b, vname in progress.broken:
            by_pair.setdefault((a, b), []).append(vname)
        for (a, b), names in by_pair.items():
            model.pairs.add(model.tv[a], model.tv[b], names)
        rounds += 1
        if rounds == LAZY_ROUNDS:
            # the relaxation stays weak (generated 200 × 40: rejected solutions 20–45 % better than
            # the plans): after a few rounds, which found a first plan fast, the full model
            model.pairs.add_all()
        if progress.best is not None:
            model.m.clear_hints()
            hint_tasks(model, progress.best[0])
        remaining = deadline - time.perf_counter()
        if remaining <= 0:
            break  # progress.broken stays set: the last solve's solution is not a plan
        progress.broken = []
        solver.parameters.max_time_in_seconds = remaining
        status = solver.solve(model.m, progress)
    return status


def _outcome(
    model: PlanModel,
    solver: cp.CpSolver,
    status: cp.CpSolverStatus,
    progress: _Progress,
    config: PlannerConfig,
    started: float,
    solving: float,
    travel: TravelModel,
) -> Schedule:
    """The schedule of the search's outcome, or the PlanningError that says why there is none."""
    mission = model.mission
    seconds = time.perf_counter() - started
    if model.pairs.lazy and status != cp.INFEASIBLE:
        # only the solutions the callback accepted are plans; optimal when the last solve proved it
        if progress.best is None:
            status = cp.UNKNOWN
        else:
            proven = status == cp.OPTIMAL and not progress.broken
            return extract(
                model,
                solver,
                "optimal" if proven else "feasible",
                seconds,
                first=progress.first,
                found=progress.best,
                reproducible=proven and config.workers == 1,
            )
    if status == cp.OPTIMAL and config.workers >= 2 and config.reproducible and not model.pairs.lazy:
        left = config.time_limit - (time.perf_counter() - solving)
        canon = canonical(model, solver, config, max(left, CANONICAL_SECONDS))
        return extract(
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
        return extract(
            model,
            solver,
            "optimal" if status == cp.OPTIMAL else "feasible",
            seconds,
            first=progress.first,
            reproducible=status == cp.OPTIMAL and config.workers == 1,
        )
    if status == cp.INFEASIBLE:
        conflicts = explain_infeasibility(mission, config, model.boundary, travel) if config.explain else ()
        raise PlanningError(f"mission '{mission.name}' is infeasible", status="infeasible", conflicts=conflicts)
    raise PlanningError(
        f"no plan found for mission '{mission.name}' within {config.time_limit:g} s "
        f"(solver status {solver.status_name(status)}); try a longer --time-limit",
        status="unknown",
    )
