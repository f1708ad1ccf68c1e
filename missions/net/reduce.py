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

import itertools
from dataclasses import dataclass

import networkx as nx

from missions.errors import NetError
from missions.net import ids
from missions.net.names import Leaf, Name, Op, format_name
from missions.net.petri import PlanNet

TOP, BOTTOM = "⊤", "⊥"  # virtual transitions before every source and after every sink


@dataclass(frozen=True, kw_only=True)
class Reduction:
    """One rule application: `children` (places) and `absorbed` (transitions) became place `place`."""

    step: int
    rule: str
    place: str
    children: tuple[str, ...]
    absorbed: tuple[str, ...]
    created: tuple[str, ...] = ()  # transitions the rule introduced (choice: the fused entry and exit)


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


class _Work:
    """The net being reduced: adjacency only (mutable, private to `reduce_net`)."""

    def __init__(self, net: PlanNet) -> None:
        self.places = set(net.places)
        self.pre = {t: set(net.pre(t)) for t in net.transitions}
        self.post = {t: set(net.post(t)) for t in net.transitions}
        self.agents = {p: net.place(p).agents for p in net.places}
        self.start = {p: net.place(p).start for p in net.places}
        self.time = {t: net.transition(t).time for t in net.transitions}
        self.branch = {t: net.transition(t).branch for t in net.transitions}
        self.fused: dict[str, set[str]] = {}  # a transition standing for several original ones
        self.exprs: dict[str, Name] = {p: Leaf(id=p) for p in net.places}
        self.rules: dict[str, str] = {}
        self.ids = [0]
        self.steps: list[Reduction] = []
        self._index: tuple[dict[str, set[str]], dict[str, set[str]]] | None = None

    def sub(self, places: set[str], transitions: set[str]) -> _Work:
        """A part of this net (its transitions' arcs cut to those places), sharing names and the log."""
        w = object.__new__(_Work)
        w.places = set(places)
        w.pre = {t: self.pre[t] & places for t in transitions}
        w.post = {t: self.post[t] & places for t in transitions}
        for attr in ("agents", "start", "time", "branch", "fused", "exprs", "rules", "ids", "steps"):
            setattr(w, attr, getattr(self, attr))
        w._index = None
        return w

    def originals(self, ts: set[str]) -> set[str]:
        out: set[str] = set()
        for t in ts:
            out |= self.originals(self.fused[t]) if t in self.fused else {t}
        return out

    def touch(self) -> None:
        self._index = None

    def _idx(self) -> tuple[dict[str, set[str]], dict[str, set[str]]]:
        if self._index is None:
            pin: dict[str, set[str]] = {p: set() for p in self.places}
            pout: dict[str, set[str]] = {p: set() for p in self.places}
            for t, ps in self.post.items():
                for p in ps:
                    pin[p].add(t)
            for t, ps in self.pre.items():
                for p in ps:
                    pout[p].add(t)
            self._index = (pin, pout)
        return self._index

    def pin(self, p: str) -> set[str]:
        return self._idx()[0][p]

    def pout(self, p: str) -> set[str]:
        return self._idx()[1][p]

    def abbreviate(self, rule: str, children: list[str], pin: set[str], pout: set[str], absorbed: set[str]) -> str:
        self.ids[0] += 1
        self.touch()
        rid = f"r:{self.ids[0]}"
        for t in absorbed:
            del self.pre[t], self.post[t]
        for p in children:
            self.places.discard(p)
            for ps in (*self.pre.values(), *self.post.values()):
                ps.discard(p)
        self.places.add(rid)
        for t in pin:
            self.post[t].add(rid)
        for t in pout:
            self.pre[t].add(rid)
        self.agents[rid] = frozenset().union(*(self.agents[c] for c in children))
        self.start[rid] = min(self.start[c] for c in children)
        flat: list[Name] = []
        for c in children:
            e = self.exprs[c]
            # associative rules flatten: seq(seq(a,b),c) is seq(a,b,c)
            if rule in ("seq", "par", "alt") and isinstance(e, Op) and e.rule == rule:
                flat += e.children
            else:
                flat.append(e)
        self.exprs[rid] = Op(rule=rule, children=tuple(flat))  # type: ignore[arg-type]
        self.rules[rid] = rule
        return rid


def reduce_net(net: PlanNet) -> ReductionResult:
    """Reduce the net to one place; every plan net reduces (irreducible parts become blocks)."""
    if not net.places:
        raise NetError("an empty net has nothing to reduce")
    w = _Work(net)
    root = _run(w)
    steps = w.steps
    names = {r.place: format_name(w.exprs[r.place]) for r in steps}
    return ReductionResult(
        steps=tuple(steps), root=root, names=names, blocks=tuple(r.place for r in steps if r.rule == "block")
    )


def _run(w: _Work) -> str:
    """Apply the rules until one place is left; returns it."""
    rules = (_sequential, _parallel, _choice, _arrival, _withdrawal, _courses, _region)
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
            w.steps.append(_block_all(w, len(w.steps) + 1))
    return next(iter(w.places))


def _key(w: _Work, p: str) -> tuple:
    return (w.start[p], p)


def _sequential(w: _Work, n: int) -> Reduction | None:
    for p in sorted(w.places, key=lambda p: _key(w, p)):
        outs = w.pout(p)
        if len(outs) != 1:
            continue
        (t,) = outs
        if w.pre[t] != {p} or len(w.post[t]) != 1:
            continue
        (q,) = w.post[t]
        if q == p or w.pin(q) != {t}:
            continue
        pin, pout = w.pin(p), w.pout(q)
        rid = w.abbreviate("seq", [p, q], pin, pout, {t})
        return Reduction(step=n, rule="seq", place=rid, children=(p, q), absorbed=(t,))
    return None


def _parallel(w: _Work, n: int) -> Reduction | None:
    groups: dict[tuple[frozenset, frozenset], list[str]] = {}
    for p in w.places:
        groups.setdefault((frozenset(w.pin(p)), frozenset(w.pout(p))), []).append(p)
    found = sorted(
        (sorted(g, key=lambda p: _key(w, p)) for g in groups.values() if len(g) > 1), key=lambda g: _key(w, g[0])
    )
    if not found:
        return None
    g = found[0]
    rid = w.abbreviate("par", g, w.pin(g[0]), w.pout(g[0]), set())
    return Reduction(step=n, rule="par", place=rid, children=tuple(g), absorbed=())


def _choice(w: _Work, n: int) -> Reduction | None:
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
        (sorted(c, key=lambda x: _key(w, x[1])) for c in courses.values() if len(c) > 1), key=lambda c: _key(w, c[0][1])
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


def _courses(w: _Work, n: int) -> bool | None:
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
    w: _Work, entries: set[str], joins: set[str], *, branch: str | None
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


def _team(w: _Work, candidates: list[str]) -> str:
    return sorted(candidates, key=lambda p: (-len(w.agents[p]), _key(w, p)))[0]


def _arrival(w: _Work, n: int) -> Reduction | None:
    for t in sorted(w.pre):
        ins = w.pre[t]
        loners = sorted((p for p in ins if not w.pin(p) and w.pout(p) == {t}), key=lambda p: _key(w, p))
        teams = [p for p in ins if w.pin(p)]
        if loners and teams:
            team = _team(w, teams)
            rid = w.abbreviate("arr", [team, *loners], w.pin(team), w.pout(team), set())
            return Reduction(step=n, rule="arr", place=rid, children=(team, *loners), absorbed=())
    return None


def _withdrawal(w: _Work, n: int) -> Reduction | None:
    for t in sorted(w.post):
        outs = w.post[t]
        done = sorted((p for p in outs if not w.pout(p) and w.pin(p) == {t}), key=lambda p: _key(w, p))
        teams = [p for p in outs if w.pout(p)]
        if done and teams:
            team = _team(w, teams)
            rid = w.abbreviate("wdr", [team, *done], w.pin(team), w.pout(team), set())
            return Reduction(step=n, rule="wdr", place=rid, children=(team, *done), absorbed=())
    return None


def _closed_region(w: _Work, tin: str, tout: str, limit: int | None = None) -> tuple[set[str], set[str]] | None:
    """Places and inner transitions strictly between tin and tout, if nothing else enters or leaves.

    Gives up (None) once the region would hold more than `limit` places.
    """
    seeds = {p for p in w.places if not w.pin(p)} if tin == TOP else set(w.post[tin])
    places, inner, todo = set(), set(), list(seeds)
    while todo:
        p = todo.pop()
        if p in places:
            continue
        places.add(p)
        if limit is not None and len(places) > limit:
            return None
        for t in w.pout(p):
            if t == tout or t in inner:
                continue
            if t == tin:
                return None
            inner.add(t)
            todo += list(w.post[t])
    if len(places) < 2:
        return None
    for t in inner:
        if not w.pre[t] <= places:
            return None
    for p in places:
        ins, outs = w.pin(p), w.pout(p)
        # a region is entered only through tin and left only through tout: no source or sink inside
        # unless the region starts at the net's beginning (⊤) or runs to its end (⊥)
        if tin == TOP:
            if not ins <= inner:
                return None
        elif not ins or not ins <= inner | {tin}:
            return None
        if tout == BOTTOM:
            if not outs <= inner:
                return None
        elif not outs or not outs <= inner | {tout}:
            return None
    if tout != BOTTOM and not (w.pre[tout] and w.pre[tout] <= places):
        return None
    if tout == BOTTOM and not any(not w.pout(p) for p in places):
        return None
    return places, inner


def _region(w: _Work, n: int) -> bool | None:
    """The smallest closed region with inner transitions: a transfer if an agent changes subteam in it."""
    best: tuple[tuple[int, bool], str, str, set[str], set[str]] | None = None
    # late entries first and near exits first find small regions early, which bound the search
    by_time = sorted(w.pre, key=lambda t: (w.time.get(t, 0.0), t))
    for tin in [*reversed(by_time), TOP]:
        ahead = _reachable(w, tin)
        for tout in [*(t for t in by_time if t in ahead), BOTTOM]:
            if tin == tout:
                continue
            # a smaller region wins; at equal size a transfer wins over a block
            found = _closed_region(w, tin, tout, None if best is None else best[0][0])
            if found is None or not found[1]:
                continue
            if tin == TOP and tout == BOTTOM and len(found[0]) == len(w.places) and not _transfer(w, *found):
                continue  # the whole net with no transfer in it: left to the block fallback
            rank = (len(found[0]), not _transfer(w, *found))
            if best is None or rank < best[0]:
                best = (rank, tin, tout, *found)
    if best is None:
        return None
    _, tin, tout, places, inner = best
    rule = "xfer" if _transfer(w, places, inner) else "block"
    if rule == "xfer" and len(places) > SPLIT_ABOVE:
        places, inner = _split(w, places, inner)
    children = sorted(places, key=lambda p: _key(w, p))
    pin = set() if tin == TOP else {tin}
    pout = set() if tout == BOTTOM else {tout}
    rid = w.abbreviate(rule, children, pin, pout, inner)
    w.steps.append(
        Reduction(step=len(w.steps) + 1, rule=rule, place=rid, children=tuple(children), absorbed=tuple(sorted(inner)))
    )
    return True


SPLIT_ABOVE = 6  # a transfer region of more places is split into the parts that interact most


def _split(w: _Work, places: set[str], inner: set[str]) -> tuple[set[str], set[str]]:
    """The parts of a big transfer region, each abbreviated as a transfer of its own, inner parts first.

    A region the other rules leave whole can span the team and the mission; abbreviated as one
    place it puts every task directly under it and a repair there involves everyone. The parts are
    the communities (Louvain, seeded) of the graph linking the places that meet at an inner
    transition: the vehicles and time spans that really interact. Each level of the community
    dendrogram nests in the next, so the parts unfold into a hierarchy. Returns the region's
    remaining places (parts and loose places) and inner transitions.
    """
    g = nx.Graph()
    g.add_nodes_from(sorted(places))
    for t in sorted(inner):
        touched = sorted(w.pre[t] | w.post[t])
        for a, b in itertools.combinations(touched, 2):
            # a transition meeting many places is a weaker tie between each pair of them
            g.add_edge(a, b, weight=g.get_edge_data(a, b, {"weight": 0.0})["weight"] + 1.0 / (len(touched) - 1))
    current = {p: p for p in places}
    inner = set(inner)
    for partition in nx.community.louvain_partitions(g, weight="weight", seed=0):
        ids_now = set(current.values())
        for community in sorted(partition, key=lambda c: min(_key(w, p) for p in c)):
            ids = {current[p] for p in community}
            if len(ids) < 2 or len(ids) >= len(ids_now):
                continue
            part_inner = {t for t in inner if w.pre[t] and w.post[t] and (w.pre[t] | w.post[t]) <= ids}
            kids = sorted(ids, key=lambda p: _key(w, p))
            pin = set().union(*(w.pin(p) for p in kids)) - part_inner
            pout = set().union(*(w.pout(p) for p in kids)) - part_inner
            rid = w.abbreviate("xfer", kids, pin, pout, part_inner)
            w.steps.append(
                Reduction(
                    step=len(w.steps) + 1,
                    rule="xfer",
                    place=rid,
                    children=tuple(kids),
                    absorbed=tuple(sorted(part_inner)),
                )
            )
            inner -= part_inner
            for p in community:
                current[p] = rid
    return set(current.values()), inner


def _reachable(w: _Work, tin: str) -> set[str]:
    """Transitions reachable forward from tin (from the sources for ⊤)."""
    todo = [p for p in w.places if not w.pin(p)] if tin == TOP else list(w.post[tin])
    seen_p: set[str] = set()
    seen_t: set[str] = set()
    while todo:
        p = todo.pop()
        if p in seen_p:
            continue
        seen_p.add(p)
        for t in w.pout(p):
            if t not in seen_t:
                seen_t.add(t)
                todo += w.post[t]
    return seen_t


def _transfer(w: _Work, places: set[str], inner: set[str]) -> bool:
    """Some place is fed by a split and feeds a join inside the region, and nothing in it is a choice."""
    if any(len(w.pout(p)) > 1 for p in places):
        return False
    for p in places:
        ins, outs = w.pin(p) & inner, w.pout(p) & inner
        if len(ins) == 1 and len(outs) == 1:
            (a,), (b,) = ins, outs
            if len(w.post[a]) > 1 and len(w.pre[b]) > 1:
                return True
    return False


def _block_all(w: _Work, n: int) -> Reduction:
    children = sorted(w.places, key=lambda p: _key(w, p))
    inner = set(w.pre)
    rid = w.abbreviate("block", children, set(), set(), inner)
    return Reduction(step=n, rule="block", place=rid, children=tuple(children), absorbed=tuple(sorted(inner)))
