"""Constraints that cut search, not plans: overlapping service-group cumulatives, energetic makespan
bounds, and symmetry breaking among interchangeable vehicles (issue 26, after Young et al. 2017).

The cumulatives and the bounds are implied by the vehicles' capacities (no plan is lost); symmetry
breaking drops plans, but only ones that swap two interchangeable vehicles of a kept plan, so every
objective value stays reachable. All of it is opt-in (`PlannerConfig(implied=True, symmetry=True)`):
measured on MSPSP it proved no more optima, and symmetry breaking slowed proofs against the planner's
start-time search (docs/benchmarks-planner.md). `implied_constraints` records what it adds, so the reproducible
re-solve can search the model without them (its plan is then the one the model alone gives).
"""

from __future__ import annotations

import itertools
from dataclasses import fields, replace
from typing import TYPE_CHECKING

from missions.planner.capacity import group_capacity, group_cumulative
from missions.planner.config import LARGE_MODEL
from missions.schedule import Schedule, ScheduledTask

if TYPE_CHECKING:
    from ortools.sat.python import cp_model as cp

    from missions.planner.model import PlanModel

# Pairs of services are added only while the fleet has at most this many services (66 pairs at 12):
# past it the pairs' cumulatives would grow quadratically for little gain on what the fleet shares.
MAX_GROUP_SERVICES = 16
# Vehicle fields that name a vehicle or its link but do not change what it can do or how it travels.
IDENTITY_FIELDS = frozenset({"name", "sysid", "link", "firmware"})
LEX_TASKS = 64  # positions of the lexicographic order kept between two interchangeable vehicles


def add_implied(model: PlanModel) -> None:
    """Overlapping group cumulatives and energetic bounds; then symmetry breaking (see module doc)."""
    first = len(model.m.proto.constraints)
    # big models (lazy travel, or past LARGE_MODEL constraints) already spend their time in presolve
    light = model.pairs.lazy or first > LARGE_MODEL
    groups = [] if light else service_groups(model)
    for g in groups:
        group_cumulative(model, g)
    services = sorted({s for v in model.mission.vehicles.values() for s in v.services})
    for g in [(s,) for s in services] + groups + [tuple(services)]:
        energy_bound(model, g)
    if model.config.symmetry and not light:
        break_symmetries(model)
    model.implied_constraints.extend(range(first, len(model.m.proto.constraints)))


def service_groups(model: PlanModel) -> list[tuple[str, ...]]:
    """Pairs of services some vehicle offers both of under one colour (a shared provider lends one unit).

    Per-service and fleet-wide cumulatives are in `capacity`; a pair {a, b} says more than the two
    single ones only when some vehicle cannot lend a and b at once (MSPSP: a resource lends one skill),
    so that the pair's capacity is below the sum of the two (a Hall-type condition on the skills).
    """
    vehicles = list(model.mission.vehicles.values())
    services = sorted({s for v in vehicles for s in v.services})
    if len(services) > MAX_GROUP_SERVICES:
        return []
    out: list[tuple[str, ...]] = []
    for i, a in enumerate(services):
        for b in services[i + 1 :]:
            if group_capacity(model, (a, b)) < group_capacity(model, (a,)) + group_capacity(model, (b,)):
                out.append((a, b))
    return out


def energy_bound(model: PlanModel, group: tuple[str, ...]) -> None:
    """capacity × makespan ≥ the units × least duration of every chosen recipe that needs the group.

    Every task runs within [0, makespan] and the fleet lends at most `capacity` units of the group
    at a time, so the area the tasks need fits under capacity × makespan (an energetic bound on
    the objective's makespan, which the cumulatives alone give the search only task by task).
    """
    cap = group_capacity(model, group)
    terms = []
    for tv in model.tv.values():
        for i, r in enumerate(tv.task.recipes):
            area = sum(r.needs.get(s, 0) for s in group) * tv.durations[i].proto.domain[0]
            if area:
                terms.append(area * tv.recipe_on[i])
    if cap > 0 and len(terms) > 1:
        model.m.add(cap * model.makespan >= sum(terms))


def interchangeable(model: PlanModel) -> list[list[str]]:
    """Groups (two or more, in fleet order) of vehicles that differ only in name and link.

    Equal in kind, speed, services, colours, consumables, fences, where and when they become free,
    and named by no fixed task or reference plan: swapping two of them in a plan gives a plan.
    """
    if model.config.perturbation is not None:
        return []  # the reference plan names its vehicles
    named = {v for f in model.boundary.fixed for v in f.agents}
    by_key: dict[tuple, list[str]] = {}
    for name, v in model.mission.vehicles.items():
        if name in named:
            continue
        key = tuple(repr(getattr(v, f.name)) for f in fields(v) if f.name not in IDENTITY_FIELDS)
        by_key.setdefault((key, model.start_of(name)), []).append(name)
    return [g for g in by_key.values() if len(g) > 1]


def _columns(model: PlanModel, name: str) -> list[cp.IntVar | int]:
    """The vehicle's in-task literals in task order (0 where it can take no part)."""
    return [tv.in_task.get(name, 0) for tv in model.tv.values()]


def break_symmetries(model: PlanModel) -> None:
    """Interchangeable vehicles' task vectors in lexicographically decreasing order, fleet order.

    Any plan sorted that way by swapping interchangeable vehicles is a plan with the same
    objective, so one of every set of swapped plans stays (lex-leader symmetry breaking). The
    order is kept over the first LEX_TASKS tasks either vehicle can do (a prefix: still valid).
    """
    m = model.m
    for group in interchangeable(model):
        for a, b in itertools.pairwise(group):
            pairs = [
                (x, y)
                for x, y in zip(_columns(model, a), _columns(model, b), strict=True)
                if not (isinstance(x, int) and isinstance(y, int))
            ]
            equal: cp.IntVar | None = None  # the prefix so far is equal (None: the empty prefix)
            for k, (x, y) in enumerate(pairs[:LEX_TASKS]):
                m.add(x >= y).only_enforce_if([] if equal is None else [equal])
                if k == min(len(pairs), LEX_TASKS) - 1:
                    break
                same = m.new_bool_var(f"lex_same[{a},{b},{k}]")
                m.add(x == y).only_enforce_if(same)
                m.add(x != y).only_enforce_if(~same)
                if equal is not None:
                    prefix = m.new_bool_var(f"lex_prefix[{a},{b},{k}]")  # prefix ⇔ equal ∧ same
                    m.add_bool_and([equal, same]).only_enforce_if(prefix)
                    m.add_bool_or([~equal, ~same, prefix])
                    same = prefix
                equal = same


def relabel(model: PlanModel, plan: Schedule) -> Schedule:
    """The plan with interchangeable vehicles swapped into the order `break_symmetries` keeps (if on)."""
    if not (model.config.implied and model.config.symmetry):
        return plan
    tasks = list(plan.tasks)
    by_task = {t.task: i for i, t in enumerate(tasks)}
    order = list(model.tv)
    for group in interchangeable(model):
        vectors = {v: tuple(int(v in tasks[by_task[n]].agents) if n in by_task else 0 for n in order) for v in group}
        ranked = sorted(group, key=lambda v: vectors[v], reverse=True)  # stable: ties keep fleet order
        rename = dict(zip(ranked, group, strict=True))
        tasks = [_renamed(t, rename) for t in tasks]
    return replace(plan, tasks=tuple(tasks))


def _renamed(t: ScheduledTask, rename: dict[str, str]) -> ScheduledTask:
    agents = {rename.get(v, v): units for v, units in t.agents.items()}
    return ScheduledTask(task=t.task, recipe=t.recipe, start=t.start, end=t.end, agents=agents, at=t.at)
