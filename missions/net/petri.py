"""The coloured, timed plan net: an immutable value over a networkx graph, its firing rule, replay and routes (analysis: `analysis.py`).

Places and transitions are nodes of one bipartite `nx.DiGraph` (frozen); each node carries an
`info` attribute (`PlaceInfo` or `TransitionInfo`), each arc a `colours` attribute: the set of
vehicles whose tokens flow along it. Colours are vehicles; a marking maps each place to the
colours of the tokens in it.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from typing import Literal

import networkx as nx

from missions.errors import NetError
from missions.net import ids

PlaceKind = Literal["task", "transit", "start", "end", "reduced"]
Marking = Mapping[str, frozenset[str]]  # place id -> colours present (places absent or empty: no token)


@dataclass(frozen=True, kw_only=True)
class PlaceInfo:
    """What a place stands for: a recipe execution, a vehicle's transit/idle, its start or end."""

    kind: PlaceKind
    agents: frozenset[str]  # every vehicle involved, including side participants
    start: float
    end: float
    task: str | None = None
    recipe: str | None = None
    at: str | None = None  # the point where it happens (the destination for a transit)
    path: tuple[str, ...] = ()  # transit: the points travelled through
    side: frozenset[str] = frozenset()  # vehicles taking part while their token sits in another place
    branch: str | None = None  # predicted event whose alternative course this place belongs to
    label: str = ""

    @property
    def tokens(self) -> frozenset[str]:
        """The colours whose token flows through this place."""
        return self.agents - self.side


@dataclass(frozen=True, kw_only=True)
class TransitionInfo:
    """A synchronisation point: the guard (vehicles that must all be present) and its earliest firing time."""

    agents: frozenset[str]
    time: float
    branch: str | None = None  # None: the main course; else the predicted event's alternative


@dataclass(frozen=True, kw_only=True)
class PlanNet:
    """A coloured, timed plan net with its initial marking (each vehicle's token in its start place)."""

    graph: nx.DiGraph
    colours: tuple[str, ...]
    initial: Mapping[str, frozenset[str]]
    mission: str = ""
    choices: Mapping[str, tuple[str, ...]] = field(default_factory=dict)  # event -> its choice places

    def place(self, pid: str) -> PlaceInfo:
        info = self._info(pid)
        if not isinstance(info, PlaceInfo):
            raise NetError(f"{pid} is not a place")
        return info

    def transition(self, tid: str) -> TransitionInfo:
        info = self._info(tid)
        if not isinstance(info, TransitionInfo):
            raise NetError(f"{tid} is not a transition")
        return info

    def _info(self, node: str) -> PlaceInfo | TransitionInfo:
        try:
            return self.graph.nodes[node]["info"]
        except KeyError:
            raise NetError(f"no node {node!r} in the net") from None

    @property
    def places(self) -> tuple[str, ...]:
        """Place ids, ordered by start time then id (the order of the incidence matrix rows)."""
        ps = [n for n, d in self.graph.nodes(data=True) if isinstance(d["info"], PlaceInfo)]
        return tuple(sorted(ps, key=lambda p: (self.place(p).start, p)))

    @property
    def transitions(self) -> tuple[str, ...]:
        """Transition ids in firing-time order (the order of the incidence matrix columns)."""
        ts = [n for n, d in self.graph.nodes(data=True) if isinstance(d["info"], TransitionInfo)]
        return tuple(sorted(ts, key=lambda t: (self.transition(t).time, ids.order_key(t))))

    @property
    def transitions_topological(self) -> tuple[str, ...]:
        """Transitions in an order where each comes after every transition feeding its input places."""
        order = nx.lexicographical_topological_sort(self.graph, key=ids.order_key)
        return tuple(n for n in order if isinstance(self.graph.nodes[n]["info"], TransitionInfo))

    def pre(self, tid: str) -> dict[str, frozenset[str]]:
        """Input places of a transition with the colours each arc takes."""
        return {p: self.graph.edges[p, tid]["colours"] for p in self.graph.predecessors(tid)}

    def post(self, tid: str) -> dict[str, frozenset[str]]:
        """Output places of a transition with the colours each arc puts."""
        return {p: self.graph.edges[tid, p]["colours"] for p in self.graph.successors(tid)}


def make_net(
    *,
    places: Mapping[str, PlaceInfo],
    transitions: Mapping[str, TransitionInfo],
    arcs: Iterable[tuple[str, str, frozenset[str]]],
    initial: Mapping[str, frozenset[str]],
    mission: str = "",
    choices: Mapping[str, tuple[str, ...]] | None = None,
) -> PlanNet:
    """Assemble and freeze a net; arcs are (source, target, colours) between a place and a transition."""
    g: nx.DiGraph[str] = nx.DiGraph()
    for pid, info in places.items():
        g.add_node(pid, info=info)
    for tid, tinfo in transitions.items():
        if tid in places:
            raise NetError(f"id {tid!r} names both a place and a transition")
        g.add_node(tid, info=tinfo)
    for src, dst, arc_colours in arcs:
        if src not in g or dst not in g:
            raise NetError(f"arc {src} -> {dst} between unknown nodes")
        if (src in places) == (dst in places):
            raise NetError(f"arc {src} -> {dst} must join a place and a transition")
        g.add_edge(src, dst, colours=frozenset(arc_colours))
    colours = tuple(sorted({c for cs in initial.values() for c in cs}))
    return PlanNet(
        graph=nx.freeze(g), colours=colours, initial=dict(initial), mission=mission, choices=dict(choices or {})
    )


# --- firing rule ------------------------------------------------------------------------------


def enabled(net: PlanNet, marking: Marking, tid: str, now: float | None = None) -> bool:
    """Whether every input arc finds its colours (the guard) and, if `now` is given, the time has come."""
    if now is not None and now < net.transition(tid).time:
        return False
    return all(cs <= marking.get(p, frozenset()) for p, cs in net.pre(tid).items())


def fire(net: PlanNet, marking: Marking, tid: str, now: float | None = None) -> dict[str, frozenset[str]]:
    """The marking after firing `tid`; raises NetError if it is not enabled."""
    if not enabled(net, marking, tid, now):
        missing = {
            p: sorted(cs - marking.get(p, frozenset()))
            for p, cs in net.pre(tid).items()
            if not cs <= marking.get(p, frozenset())
        }
        why = f"missing {missing}" if missing else f"earliest firing time {net.transition(tid).time:g}"
        raise NetError(f"transition {tid} is not enabled: {why}")
    new = {p: cs for p, cs in marking.items() if cs}
    for p, cs in net.pre(tid).items():
        new[p] = new[p] - cs
    for p, cs in net.post(tid).items():
        clash = new.get(p, frozenset()) & cs
        if clash:
            raise NetError(f"firing {tid} would put a second token of {sorted(clash)} in {p}")
        new[p] = new.get(p, frozenset()) | cs
    return {p: cs for p, cs in new.items() if cs}


def enabled_transitions(net: PlanNet, marking: Marking, now: float | None = None) -> tuple[str, ...]:
    return tuple(t for t in net.transitions if enabled(net, marking, t, now))


# --- incidence matrix and state equation ------------------------------------------------------


@dataclass(frozen=True, kw_only=True)
class ReplayStep:
    """One firing in a replay: what fired, when, and the team's organisation after it."""

    time: float
    transition: str | None  # None for the initial marking
    marking: Mapping[str, frozenset[str]]
    organisation: tuple[tuple[str, frozenset[str]], ...]  # (place, vehicles working there), by place


def organisation(net: PlanNet, marking: Marking) -> tuple[tuple[str, frozenset[str]], ...]:
    """Who works with whom at a marking: each marked place with every vehicle it involves."""
    out = []
    for p in sorted(marking):
        if marking[p]:
            info = net.place(p)
            out.append((p, marking[p] | info.side))
    return tuple(out)


def replay(net: PlanNet, *, branch: str | None = None) -> tuple[ReplayStep, ...]:
    """Fire transitions in time order from the initial marking, taking `branch` at its choices.

    Transitions of other branches are never fired. Raises NetError if the net deadlocks before
    every token reaches an end place.
    """
    allowed = [t for t in net.transitions if net.transition(t).branch in (None, branch)]
    if branch is not None:
        # at a choice, the alternative's transitions win over the main course's
        choice_places = set(net.choices.get(branch, ()))
        if branch not in net.choices:
            raise NetError(f"no branch {branch!r} in the net (known: {sorted(net.choices)})")
        allowed = [t for t in allowed if net.transition(t).branch == branch or not (set(net.pre(t)) & choice_places)]
    marking: dict[str, frozenset[str]] = {p: cs for p, cs in net.initial.items() if cs}
    steps = [ReplayStep(time=0.0, transition=None, marking=marking, organisation=organisation(net, marking))]
    remaining = list(allowed)
    while remaining:
        ready = [t for t in remaining if enabled(net, marking, t)]
        if not ready:
            break
        t = min(ready, key=lambda x: (net.transition(x).time, ids.order_key(x)))
        marking = fire(net, marking, t)
        remaining.remove(t)
        steps.append(
            ReplayStep(
                time=net.transition(t).time, transition=t, marking=marking, organisation=organisation(net, marking)
            )
        )
    stuck = {c for p, cs in marking.items() if net.place(p).kind != "end" for c in cs}
    if stuck:
        raise NetError(f"replay deadlocked with {sorted(stuck)} short of their end places")
    return tuple(steps)


# --- per-vehicle routes -------------------------------------------------------------------------


def route(net: PlanNet, vehicle: str, *, branch: str | None = None) -> tuple[str, ...]:
    """The places and transitions a vehicle's token goes through, in time order: p, t, p, …, p:end.

    The places after a transition are those it puts the vehicle in: several when its token forks
    (tasks at once); a vehicle in several places is in each until the transition that takes it
    from there. At a choice the main course is taken unless `branch` names the predicted event.
    """
    here = {p for p, cs in net.initial.items() if vehicle in cs}
    if not here:
        raise NetError(f"no vehicle {vehicle!r} in the net")
    out = sorted(here)
    while True:
        # a join waits for every lane of the vehicle's forked token
        nexts = {
            t
            for p in here
            for t in net.graph.successors(p)
            if vehicle in net.graph.edges[p, t]["colours"]
            and {q for q, cs in net.pre(t).items() if vehicle in cs} <= here
        }
        if not nexts:
            return tuple(out)
        pick = [t for t in nexts if net.transition(t).branch == branch] or [
            t for t in nexts if net.transition(t).branch is None
        ]
        if not pick:
            raise NetError(f"{vehicle} has no way out of {sorted(here)} on branch {branch!r}")
        t = min(pick, key=ids.order_key)
        entered = sorted((p for p, cs in net.post(t).items() if vehicle in cs), key=lambda p: (net.place(p).start, p))
        if not entered:
            raise NetError(f"{t} takes {vehicle} nowhere")
        here = (here - {p for p, cs in net.pre(t).items() if vehicle in cs}) | set(entered)
        out += [t, *entered]


def routes(net: PlanNet, *, branch: str | None = None) -> dict[str, tuple[str, ...]]:
    """`route` for every vehicle of the net."""
    return {v: route(net, v, branch=branch) for v in net.colours}


def side_places(net: PlanNet, vehicle: str) -> tuple[str, ...]:
    """Task places a vehicle takes part in while its token sits elsewhere (concurrent tasks)."""
    return tuple(p for p in net.places if vehicle in net.place(p).side)
