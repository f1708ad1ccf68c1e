"""The six reduction rules of the paper, iterated until the plan net is one place.

Each rule finds its activity pattern and abbreviates it as one place; the log of reductions is
what the hierarchical team plan unfolds (`missions.net.hierarchy`). Rules, tried in this order:

- sequential (`seq`): p → t → q, t taking only p and giving only q, q fed only by t;
- parallel (`par`): places with the same input and the same output transitions;
- choice (`alt`): two or more courses p → t → r → t' → Q leaving the same places and joining the same places;
- arrival (`arr`): a place nothing feeds (an agent on its own so far) joining a team's activity;
- withdrawal (`wdr`): a place nothing follows (an agent done) leaving a team's activity;
- agent transfer (`xfer`): the smallest closed region between one transition and another in which
  an agent leaves one subteam for another (a place fed by a split and feeding a join). A region of
  more than `SPLIT_ABOVE` places is first split into the parts whose vehicles meet most, each a
  transfer of its own, so that it does not stand as one catch-all place over the whole team.

Choice needs each course to be one place: when a predicted event's courses are wider (several
vehicles decide together, from several choice places), each course is first reduced on its own
(with the same rules) and its entries and exits fused, so that the choice rule then applies.
What none of them reduces is abbreviated as a named `block` and reported.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

from missions.errors import NetError
from missions.net import ids
from missions.net.names import format_name
from missions.net.petri import PlanNet
from missions.net.reduce_rules import (
    arrival,
    block_all,
    parallel,
    region,
    sequential,
    withdrawal,
)
from missions.net.reduce_work import Reduction, Work, place_key

__all__ = ["Reduction", "ReductionResult", "reduce_net"]


@dataclass(frozen=True, kw_only=True)
class ReductionResult:
    """The reductions applied, in order, and the place the net reduced to."""

    steps: tuple[Reduction, ...]
    root: str
    blocks: tuple[str, ...]  # reduced places that are irreducible blocks
    names: dict[str, str]  # reduced place id -> its algebraic name

    @property
    def irreducible(self) -> bool:
        return bool(self.blocks)

    def by_place(self) -> dict[str, Reduction]:
        return {r.place: r for r in self.steps}


def reduce_net(net: PlanNet) -> ReductionResult:
    """Reduce the net to one place; every plan net reduces (irreducible parts become blocks)."""
    if not net.places:
        raise NetError("an empty net has nothing to reduce")
    w = Work(net)
    root = _run(w)
    steps = w.steps
    names = {r.place: format_name(w.exprs[r.place]) for r in steps}
    return ReductionResult(
        steps=tuple(steps), root=root, names=names, blocks=tuple(r.place for r in steps if r.rule == "block")
    )


def _run(w: Work) -> str:
    """Apply the rules until one place is left; returns it."""
    rules = (sequential, parallel, _choice, arrival, withdrawal, _courses, region)
    guard = 4 * (len(w.places) + len(w.pre)) + 10
    while len(w.places) > 1:
        guard -= 1
        if guard < 0:
            raise NetError("reduction does not terminate (a bug): the net keeps changing")
        for rule in rules:
            step = rule(w, len(w.steps) + 1)
            if step is True:
                break  # the rule logged its own steps
            if step is not None:
                w.steps.append(step)
                break
        else:
            w.steps.append(block_all(w, len(w.steps) + 1))
    return next(iter(w.places))


def _choice(w: Work, n: int) -> Reduction | None:
    courses: dict[tuple[frozenset, frozenset], list[tuple[str, str, str]]] = {}
    for r in w.places:
        ins, outs = w.pin(r), w.pout(r)
        if len(ins) != 1 or len(outs) != 1:
            continue
        (t1,), (t2,) = ins, outs
        if w.post[t1] != {r} or w.pre[t2] != {r} or not w.pre[t1]:
            continue
        courses.setdefault((frozenset(w.pre[t1]), frozenset(w.post[t2])), []).append((t1, r, t2))
    found = sorted(
        (sorted(c, key=lambda x: place_key(w, x[1])) for c in courses.values() if len(c) > 1),
        key=lambda c: place_key(w, c[0][1]),
    )
    if not found:
        return None
    c = found[0]
    before, after = set(w.pre[c[0][0]]), set(w.post[c[0][2]])
    absorbed = {t for t1, _, t2 in c for t in (t1, t2)}
    originals = w.originals(absorbed)
    rid = w.abbreviate("alt", [r for _, r, _ in c], set(), set(), absorbed)
    tin, tout = ids.transition(rid, "in"), ids.transition(rid, "out")
    w.time[tin] = min(w.time.get(t1, 0.0) for t1, _, _ in c)
    w.time[tout] = max(w.time.get(t2, 0.0) for _, _, t2 in c)
    w.pre[tin], w.post[tin] = before, {rid}
    w.pre[tout], w.post[tout] = {rid}, after
    w.branch[tin] = w.branch[tout] = None
    w.touch()
    return Reduction(
        step=n,
        rule="alt",
        place=rid,
        children=tuple(r for _, r, _ in c),
        absorbed=tuple(sorted(originals)),
        created=(tin, tout),
    )


def _courses(w: Work, n: int) -> Literal[True] | None:
    """The two courses of a predicted event, each reduced on its own to one place, so that choice applies.

    The alternative course is what the event's transitions produce; the main course what the main
    transitions out of the same choice places lead to; both end in the places they share (the
    vehicles' end places). Each course's entries and exits fuse into one transition.
    """
    for event in sorted({b for t, b in w.branch.items() if b is not None and t in w.pre}):
        alt_ts = {t for t in w.pre if w.branch.get(t) == event}
        produced = set().union(*(w.post[t] for t in alt_ts))
        joins = {p for p in produced if any(w.branch.get(t) != event for t in w.pin(p))}
        alt_places = produced - joins
        choice = {p for t in alt_ts for p in w.pre[t]} - alt_places
        if not alt_places or not choice:
            continue
        main_entries = {t for p in choice for t in w.pout(p) if w.branch.get(t) is None}
        main = _course(w, main_entries, joins, branch=None)
        alt = _course(w, {t for t in alt_ts if w.pre[t] & choice}, joins, branch=event)
        if main is None or alt is None or main[0] & alt[0]:
            continue
        for (places, course_ts, entries, exits), tag in ((main, None), (alt, event)):
            # transitions that only leave the course are cut off: the places before them end the sub-net
            # entries taking from the course too (a vehicle that went ahead) keep those arcs inside it
            inside = course_ts | {t for t in entries if w.pre[t] & places}
            sub = w.sub(places, {t for t in inside if w.post[t] - joins})
            one = _run(sub)
            w.ids[0] += 1
            tin, tout = ids.transition(f"c{w.ids[0]}", "in"), ids.transition(f"c{w.ids[0]}", "out")
            before = set().union(*(w.pre[t] for t in entries)) - places
            after = set().union(*(w.post[t] & joins for t in exits))
            for t in course_ts | entries:
                del w.pre[t], w.post[t]
            w.places -= places
            w.places.add(one)
            for ps in (*w.pre.values(), *w.post.values()):
                ps -= places
            w.pre[tin], w.post[tin] = before, {one}
            w.pre[tout], w.post[tout] = {one}, after
            w.fused[tin], w.fused[tout] = set(entries), set(exits)
            w.time[tin] = min(w.time.get(t, 0.0) for t in entries)
            w.time[tout] = max(w.time.get(t, 0.0) for t in exits)
            w.branch[tin] = w.branch[tout] = tag
            w.touch()
        return True
    return None


def _course(
    w: Work, entries: set[str], joins: set[str], *, branch: str | None
) -> tuple[set[str], set[str], set[str], set[str]] | None:
    """(places, transitions, entries, exits) of the course from `entries` to `joins`, if nothing else
    enters it; exits are its transitions that put something in a join place."""
    places: set[str] = set()
    course_ts: set[str] = set()
    todo = [p for t in entries for p in w.post[t] if p not in joins]
    while todo:
        p = todo.pop()
        if p in places:
            continue
        places.add(p)
        for t in w.pout(p):
            if w.branch.get(t) != branch:
                return None
            if t in entries:
                continue  # an entry may also take from the course (a vehicle that went ahead)
            if t not in course_ts:
                course_ts.add(t)
                todo += [q for q in w.post[t] if q not in joins]
    exits = {t for t in course_ts | entries if w.post[t] & joins}
    if not exits or not places:
        return None
    for t in course_ts:
        if not w.pre[t] <= places:
            return None
    for p in places:
        if not w.pin(p) <= entries | course_ts:
            return None
    return places, course_ts, set(entries), exits
