"""The rules that abbreviate a pattern of the net where they find it: sequential, parallel, arrival, withdrawal,
agent transfer (closed regions, split when large), and the irreducible block."""

from __future__ import annotations

import itertools
from collections.abc import Callable
from typing import Literal

import networkx as nx

from missions.net.reduce_work import BOTTOM, TOP, Reduction, Work, place_key


def sequential(w: Work, n: int) -> Reduction | None:
    for p in sorted(w.places, key=lambda p: place_key(w, p)):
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


def parallel(w: Work, n: int) -> Reduction | None:
    groups: dict[tuple[frozenset, frozenset], list[str]] = {}
    for p in w.places:
        groups.setdefault((frozenset(w.pin(p)), frozenset(w.pout(p))), []).append(p)
    found = sorted(
        (sorted(g, key=lambda p: place_key(w, p)) for g in groups.values() if len(g) > 1),
        key=lambda g: place_key(w, g[0]),
    )
    if not found:
        return None
    g = found[0]
    rid = w.abbreviate("par", g, w.pin(g[0]), w.pout(g[0]), set())
    return Reduction(step=n, rule="par", place=rid, children=tuple(g), absorbed=())


def team_of(w: Work, candidates: list[str]) -> str:
    return sorted(candidates, key=lambda p: (-len(w.agents[p]), place_key(w, p)))[0]


def arrival(w: Work, n: int) -> Reduction | None:
    """Places nothing feeds (agents on their own so far) joining a team's activity."""
    return _join(w, n, "arr", w.pre, w.pin, w.pout)


def withdrawal(w: Work, n: int) -> Reduction | None:
    """Places nothing follows (agents done) leaving a team's activity."""
    return _join(w, n, "wdr", w.post, w.pout, w.pin)


def _join(
    w: Work,
    n: int,
    rule: str,
    arcs: dict[str, set[str]],
    outer: Callable[[str], set[str]],
    inner: Callable[[str], set[str]],
) -> Reduction | None:
    """Arrival read forwards, withdrawal backwards: at a transition's `arcs` side, the places with
    nothing on their `outer` side and only that transition on their `inner` side join a team's place."""
    for t in sorted(arcs):
        places = arcs[t]
        alone = sorted((p for p in places if not outer(p) and inner(p) == {t}), key=lambda p: place_key(w, p))
        teams = [p for p in places if outer(p)]
        if alone and teams:
            team = team_of(w, teams)
            rid = w.abbreviate(rule, [team, *alone], w.pin(team), w.pout(team), set())
            return Reduction(step=n, rule=rule, place=rid, children=(team, *alone), absorbed=())
    return None


def closed_region(w: Work, tin: str, tout: str, limit: int | None = None) -> tuple[set[str], set[str]] | None:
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


def region(w: Work, n: int) -> Literal[True] | None:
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
            found = closed_region(w, tin, tout, None if best is None else best[0][0])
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
    children = sorted(places, key=lambda p: place_key(w, p))
    pin = set() if tin == TOP else {tin}
    pout = set() if tout == BOTTOM else {tout}
    rid = w.abbreviate(rule, children, pin, pout, inner)
    w.steps.append(
        Reduction(step=len(w.steps) + 1, rule=rule, place=rid, children=tuple(children), absorbed=tuple(sorted(inner)))
    )
    return True


SPLIT_ABOVE = 6  # a transfer region of more places is split into the parts that interact most


def _split(w: Work, places: set[str], inner: set[str]) -> tuple[set[str], set[str]]:
    """The parts of a big transfer region, each abbreviated as a transfer of its own, inner parts first.

    A region the other rules leave whole can span the team and the mission; abbreviated as one
    place it puts every task directly under it and a repair there involves everyone. The parts are
    the communities (Louvain, seeded) of the graph linking the places that meet at an inner
    transition: the vehicles and time spans that really interact. Each level of the community
    dendrogram nests in the next, so the parts unfold into a hierarchy. Returns the region's
    remaining places (parts and loose places) and inner transitions.
    """
    g: nx.Graph[str] = nx.Graph()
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
        for community in sorted(partition, key=lambda c: min(place_key(w, p) for p in c)):
            ids = {current[p] for p in community}
            if len(ids) < 2 or len(ids) >= len(ids_now):
                continue
            part_inner = {t for t in inner if w.pre[t] and w.post[t] and (w.pre[t] | w.post[t]) <= ids}
            kids = sorted(ids, key=lambda p: place_key(w, p))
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


def _reachable(w: Work, tin: str) -> set[str]:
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


def _transfer(w: Work, places: set[str], inner: set[str]) -> bool:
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


def block_all(w: Work, n: int) -> Reduction:
    children = sorted(w.places, key=lambda p: place_key(w, p))
    inner = set(w.pre)
    rid = w.abbreviate("block", children, set(), set(), inner)
    return Reduction(step=n, rule="block", place=rid, children=tuple(children), absorbed=tuple(sorted(inner)))
