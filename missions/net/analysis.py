"""Analysis of a plan net: its incidence matrix, the state equation, P-invariants per colour, and the invariant
check (every colour conserved, the reachable markings explored up to a limit)."""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from fractions import Fraction

import numpy as np

from missions.errors import NetError
from missions.net.petri import Marking, PlanNet, enabled_transitions, fire


@dataclass(frozen=True, kw_only=True)
class Incidence:
    """Pre/Post per colour (colour × place × transition) and C = Post − Pre."""

    places: tuple[str, ...]
    transitions: tuple[str, ...]
    colours: tuple[str, ...]
    pre: np.ndarray
    post: np.ndarray

    @property
    def C(self) -> np.ndarray:
        return self.post - self.pre

    def total(self) -> np.ndarray:
        """The uncoloured (P/T) incidence matrix: colours summed."""
        return self.C.sum(axis=0)

    def vector(self, marking: Marking) -> np.ndarray:
        """A marking as a colour × place 0/1 array."""
        m = np.zeros((len(self.colours), len(self.places)), dtype=np.int64)
        pi = {p: i for i, p in enumerate(self.places)}
        ci = {c: i for i, c in enumerate(self.colours)}
        for p, cs in marking.items():
            for c in cs:
                m[ci[c], pi[p]] += 1
        return m


def incidence(net: PlanNet) -> Incidence:
    """The incidence matrices of the net, rows in `net.places` order, columns in `net.transitions`."""
    places, transitions, colours = net.places, net.transitions, net.colours
    pi = {p: i for i, p in enumerate(places)}
    ci = {c: i for i, c in enumerate(colours)}
    pre = np.zeros((len(colours), len(places), len(transitions)), dtype=np.int64)
    post = np.zeros_like(pre)
    for j, t in enumerate(transitions):
        for p, cs in net.pre(t).items():
            for c in cs:
                pre[ci[c], pi[p], j] += 1
        for p, cs in net.post(t).items():
            for c in cs:
                post[ci[c], pi[p], j] += 1
    return Incidence(places=places, transitions=transitions, colours=colours, pre=pre, post=post)


def state_equation(net: PlanNet, marking: Marking, counts: Mapping[str, int]) -> dict[str, frozenset[str]]:
    """M' = M + C·σ for a firing-count vector σ; raises NetError if M' is not a 0/1 marking."""
    inc = incidence(net)
    sigma = np.array([counts.get(t, 0) for t in inc.transitions], dtype=np.int64)
    m = inc.vector(marking) + np.einsum("cpt,t->cp", inc.C, sigma)
    if (m < 0).any() or (m > 1).any():
        raise NetError("the firing counts lead to no safe marking (state equation gives counts outside 0..1)")
    return {
        p: frozenset(c for ci, c in enumerate(inc.colours) if m[ci, pi])
        for pi, p in enumerate(inc.places)
        if m[:, pi].any()
    }


# --- invariants ---------------------------------------------------------------------------------


def p_invariant(net: PlanNet, colour: str) -> dict[str, Fraction]:
    """The token weight of `colour` per place: 1 along its path, 1/k in each of k places it forks into.

    A vector y with yᵀ·C_colour = 0 and yᵀ·M0 = 1 whenever the colour's token is conserved;
    `check_invariants` verifies both. Raises NetError when two ways into a place disagree.
    """
    y: dict[str, Fraction] = {p: Fraction(1) for p, cs in net.initial.items() if colour in cs}
    for t in net.transitions_topological:
        ins = [p for p, cs in net.pre(t).items() if colour in cs]
        outs = [p for p, cs in net.post(t).items() if colour in cs]
        if not outs:
            continue
        w = sum((y.get(p, Fraction(0)) for p in ins), Fraction(0))
        for p in outs:
            share = w / len(outs)
            if p in y and y[p] != share:
                raise NetError(f"colour {colour}: {p} gets weight {y[p]} one way and {share} through {t}")
            y[p] = share
    return y


@dataclass(frozen=True, kw_only=True)
class InvariantCheck:
    """The problems found, and how far the reachability part went (it stops at a state limit)."""

    problems: tuple[str, ...]
    markings: int  # reachable markings visited
    complete: bool  # False: stopped at the limit, markings beyond it were not checked

    def text(self) -> str:
        if self.complete:
            return f"invariants: {len(self.problems)} problem(s); reachability complete ({self.markings} markings)"
        return (
            f"invariants: {len(self.problems)} problem(s); reachability STOPPED at the limit of "
            f"{self.markings} markings: safety beyond them is not checked"
        )


def check_invariants(net: PlanNet, *, explore_limit: int = 20000) -> tuple[str, ...]:
    """Problems found (empty when sound): P-invariant and safety per colour, planned team changes."""
    return invariant_check(net, explore_limit=explore_limit).problems


def invariant_check(net: PlanNet, *, explore_limit: int = 20000) -> InvariantCheck:
    """`check_invariants`, saying whether the bounded reachability search saw every marking."""
    problems: list[str] = []
    inc = incidence(net)
    m0 = inc.vector(net.initial)
    weights: dict[str, dict[str, Fraction]] = {}
    for ci, c in enumerate(inc.colours):
        if int(m0[ci].sum()) != 1:
            problems.append(f"colour {c}: {int(m0[ci].sum())} tokens initially, expected 1")
        try:
            y = p_invariant(net, c)
        except NetError as e:
            problems.append(str(e))
            continue
        weights[c] = y
        # yᵀ·C = 0 in integers: scale the weights by their common denominator
        den = math.lcm(*(w.denominator for w in y.values())) if y else 1
        vec = np.array([int(y.get(p, 0) * den) for p in inc.places], dtype=np.int64)
        leak = vec @ inc.C[ci]
        for j in np.nonzero(leak)[0]:
            problems.append(
                f"colour {c}: transition {inc.transitions[j]} does not conserve its token "
                f"(weighted change {Fraction(int(leak[j]), den)})"
            )
    for t in net.transitions:
        info = net.transition(t)
        ins = {c for cs in net.pre(t).values() for c in cs}
        outs = {c for cs in net.post(t).values() for c in cs}
        if ins != info.agents:
            problems.append(f"{t}: guard {sorted(info.agents)} differs from the colours taken {sorted(ins)}")
        if ins != outs:
            problems.append(f"{t}: takes {sorted(ins)} but gives {sorted(outs)}")
    for p in net.places:
        tokens = net.place(p).tokens
        for t in net.graph.successors(p):
            cs = net.graph.edges[p, t]["colours"]
            if cs != tokens:
                problems.append(
                    f"{p}: {sorted(tokens - cs)} would be left behind or {sorted(cs - tokens)} "
                    f"would leave it at {t}, which the plan does not say"
                )
        for t in net.graph.predecessors(p):
            cs = net.graph.edges[t, p]["colours"]
            if cs != tokens:
                problems.append(f"{p}: {t} brings {sorted(cs)}, the plan says {sorted(tokens)}")
    found, markings, complete = _explore(net, weights, explore_limit)
    return InvariantCheck(problems=tuple(problems + found), markings=markings, complete=complete)


def _explore(net: PlanNet, weights: Mapping[str, Mapping[str, Fraction]], limit: int) -> tuple[list[str], int, bool]:
    """Untimed reachability, bounded: safe per colour and every colour's weighted token sum stays 1.

    Returns the problems, the markings seen, and whether the search ran out of markings (complete)
    rather than into the limit.
    """
    start = {p: cs for p, cs in net.initial.items() if cs}
    seen = {_key(start)}
    todo = [start]
    while todo and len(seen) <= limit:
        m = todo.pop()
        for c, y in weights.items():
            total = sum((y.get(p, Fraction(0)) for p, cs in m.items() if c in cs), Fraction(0))
            if total != 1:
                return [f"colour {c}: weighted token count {total} at a reachable marking {sorted(m)}"], len(seen), True
        for t in enabled_transitions(net, m):
            try:
                m2 = fire(net, m, t)
            except NetError as e:
                return [f"not safe per colour: {e}"], len(seen), True
            k = _key(m2)
            if k not in seen:
                seen.add(k)
                todo.append(m2)
    return [], len(seen), not todo


def _key(m: Marking) -> frozenset:
    return frozenset((p, cs) for p, cs in m.items() if cs)
