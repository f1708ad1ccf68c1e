"""Vehicles' capacities: units of a service, colours (internal usage constraints), consumables, and the
fleet-wide redundant cumulatives."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

from ortools.sat.python import cp_model as cp

from missions.model import Colour
from missions.planner.config import CONSUMABLE_SCALE

if TYPE_CHECKING:
    from missions.planner.model import PlanModel

Use = tuple[cp.IntervalVar, dict[str, cp.IntVar], dict[str, float], cp.IntVar]  # interval, units, consumes, takes part


def upper_bound(var: cp.IntVar) -> int:
    """The largest value of an integer variable's domain."""
    # the proto's repeated field does not support negative indexing
    dom = var.proto.domain
    return dom[len(dom) - 1]


def add_capacities(model: PlanModel) -> None:
    """Per vehicle: service units, colours and consumables over the recipes it may serve."""
    m = model.m
    providers: dict[str, int] = {}
    for v in model.mission.vehicles.values():
        for service, have in v.services.items():
            providers[service] = providers.get(service, 0) + (have > 0)
    for vname, v in model.mission.vehicles.items():
        # (interval, {service: units var}) for every recipe this vehicle may serve
        uses: list[Use] = []
        empty = False  # some of them may take no time: no-overlap would forbid those inside others, cumulative not
        for tv in model.tv.values():
            for i, r in enumerate(tv.task.recipes):
                units = {s: u for (j, vn, s), u in tv.units.items() if j == i and vn == vname}
                if units:
                    uses.append((tv.intervals[i], units, r.consumes, tv.takes_part[(i, vname)]))
                    empty = empty or tv.durations[i].proto.domain[0] == 0
        for service, have in v.services.items():
            if any(c.covers(service) and c.capacity <= have for c in v.colours):
                continue  # a colour over this service already keeps its units within `have`
            if model.config.redundant and providers[service] == 1:
                # the sole provider lends need × chosen: the fleet cumulative (constant
                # demands) is this very constraint, and propagates better (PSPLIB plant)
                continue
            items = [(iv, us[service]) for iv, us, _, _ in uses if service in us]
            if sum(upper_bound(u) for _, u in items) > have:
                m.add_cumulative([iv for iv, _ in items], [u for _, u in items], have)
        for colour in v.colours:
            if colour.capacity == 1 and not empty:
                _unary_colour(model, vname, colour, uses)
                continue
            ivs, demands = [], []
            for iv, us, _, _ in uses:
                covered = [u for s, u in us.items() if colour.covers(s)]
                if not covered:
                    continue
                if len(covered) == 1:
                    d = covered[0]
                else:
                    d = m.new_int_var(0, sum(upper_bound(u) for u in covered), f"c[{vname},{colour.name}]")
                    m.add(d == sum(covered))
                ivs.append(iv)
                demands.append(d)
            if sum(upper_bound(d) for d in demands) > colour.capacity:
                m.add_cumulative(ivs, demands, colour.capacity)
        for res, amount in v.consumables.items():
            terms = [round(c[res] * CONSUMABLE_SCALE) * z for _, _, c, z in uses if c.get(res)]
            if terms:
                g = model.guard(f"vehicle '{vname}' has {amount:g} {res}")
                m.add(sum(terms) <= math.floor(amount * CONSUMABLE_SCALE + 1e-9)).only_enforce_if(g)
    if model.config.redundant:
        _redundant(model)


def _unary_colour(
    model: PlanModel,
    vname: str,
    colour: Colour,
    uses: list[Use],
) -> None:
    """Capacity 1: one optional interval per recipe the colour is used in, and a no-overlap.

    Equivalent to the cumulative with variable demands, but no-overlap propagates much
    harder (MSPSP: resources doing one thing at a time).
    """
    m = model.m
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
            # ortools' stub types IntervalVar.*_expr() as object; at run time they are LinearExpr
            m.new_optional_interval_var(iv.start_expr(), iv.size_expr(), iv.end_expr(), lit, f"{iv.name}@{vname}")  # type: ignore[arg-type]
        )
    if len(ivs) > 1:
        m.add_no_overlap(ivs)


def _redundant(model: PlanModel) -> None:
    """Fleet-wide cumulatives on constant demands: implied, but they prune much harder.

    One per service and one over all services (MSPSP: with them CP-SAT proves most optima).
    """
    services = sorted({s for v in model.mission.vehicles.values() for s in v.services})
    for s in services:
        group_cumulative(model, (s,))
    group_cumulative(model, tuple(services))


def group_capacity(model: PlanModel, group: tuple[str, ...]) -> int:
    """Units of `group` the whole fleet can lend at once (a colour bounds the units it covers)."""
    cap = 0
    for v in model.mission.vehicles.values():
        mine = sum(v.services.get(s, 0) for s in group)
        # a colour bounds the units it covers; the others come on top
        bound = min(
            [mine] + [c.capacity + sum(v.services.get(s, 0) for s in group if not c.covers(s)) for c in v.colours]
        )
        cap += bound
    return cap


def group_cumulative(model: PlanModel, group: tuple[str, ...]) -> None:
    """The cumulative of `group`'s units against what the fleet can lend at once, when it can bind."""
    cap = group_capacity(model, group)
    ivs, ds, peak = [], [], 0
    for tv in model.tv.values():
        most = 0
        for i, r in enumerate(tv.task.recipes):
            d = sum(r.needs.get(s, 0) for s in group)
            if d:
                ivs.append(tv.intervals[i])
                ds.append(d)
                most = max(most, d)
        peak += most  # one recipe per task runs, so this is the most the tasks can ask at once
    if peak > cap and len(ivs) > 1:
        model.m.add_cumulative(ivs, ds, cap)
