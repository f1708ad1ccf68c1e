"""CP-SAT solver settings: the plain solver, the two-search portfolio, the reproducible re-solve."""

from __future__ import annotations

from ortools.sat.python import cp_model as cp

from missions.planner.config import CANONICAL_DTIME, PlannerConfig
from missions.planner.model import PlanModel


def portfolio(solver: cp.CpSolver, model: PlanModel) -> None:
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


def new_solver(config: PlannerConfig) -> cp.CpSolver:
    s = cp.CpSolver()
    # CP-SAT's own SIGINT handler is left at SIG_DFL after every solve, so the next Ctrl-C killed the process
    # outright: `gcs run` could not make its armed fleet safe (measured: exit by signal 2)
    s.parameters.catch_sigint_signal = False
    s.parameters.max_time_in_seconds = config.time_limit
    s.parameters.num_workers = config.workers
    s.parameters.random_seed = config.seed
    return s


def canonical(model: PlanModel, solver: cp.CpSolver, config: PlannerConfig, seconds: float) -> cp.CpSolver | None:
    """The proven optimum found again by one worker, the objective fixed at its value: the plan then
    depends on the mission, the limits and the seed only, not on which thread found which optimum first.

    Two workers search side by side (see portfolio) and share what they find, so which of several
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
    for i in model.implied_constraints:
        # without the implied constraints and symmetry breaking: the plan the model itself gives
        c = m.proto.constraints[i]
        c.copy_from(type(c)())
    obj = m.proto.objective
    value = round(solver.objective_value / (obj.scaling_factor or 1.0) - obj.offset)
    fix = m.proto.constraints.add()
    fix.linear.vars.extend(obj.vars)
    fix.linear.coeffs.extend(obj.coeffs)
    fix.linear.domain.extend([value, value])
    s = cp.CpSolver()
    s.parameters.catch_sigint_signal = False  # see new_solver
    s.parameters.num_workers = 1
    s.parameters.random_seed = config.seed
    s.parameters.max_time_in_seconds = seconds
    s.parameters.max_deterministic_time = CANONICAL_DTIME  # the same budget, whatever the load
    s.parameters.search_branching = cp.FIXED_SEARCH  # the model's schedule order: finds it soonest
    status = s.solve(m)
    return s if status in (cp.OPTIMAL, cp.FEASIBLE) else None
