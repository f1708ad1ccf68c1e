"""Fusing vehicles' changes of place into synchronisation transitions; zero-length activities get waiting places."""

from __future__ import annotations

import itertools

import networkx as nx

from missions.errors import NetError
from missions.net import ids
from missions.net.petri import PlaceInfo, TransitionInfo
from missions.net.timeline import Lanes, Seg, Step, entry_of, exit_of, step_end

Change = tuple[str, list[Seg], list[Seg]]  # vehicle v leaves the places of one step's exit for the next's entry


def changes_of(v: str, steps: list[Step]) -> list[Change]:
    """The vehicle's token moves along its steps: whole steps, and within each lane of a fork."""
    out: list[Change] = []
    for a, b in itertools.pairwise(steps):
        out.append((v, exit_of(a), entry_of(b)))
        if isinstance(b, Lanes):
            out += [(v, [x], [y]) for lane in b.lanes for x, y in itertools.pairwise(lane)]
    return out


class _Union:
    def __init__(self) -> None:
        self.parent: dict[tuple, tuple] = {}

    def find(self, x: tuple) -> tuple:
        self.parent.setdefault(x, x)
        while self.parent[x] != x:
            self.parent[x] = self.parent[self.parent[x]]
            x = self.parent[x]
        return x

    def union(self, a: tuple, b: tuple) -> None:
        self.parent[self.find(a)] = self.find(b)


def fuse(
    changes: list[Change],
    branch: str | None,
    places: dict[str, PlaceInfo],
    transitions: dict[str, TransitionInfo],
    arcs: list[tuple[str, str, frozenset[str]]],
) -> None:
    """Group vehicle changes into synchronisation transitions: those sharing a task's start or end."""
    changes = list(changes)
    waits = 0
    while True:
        groups = _group(changes, branch)
        looped = _cycle(groups)
        if not looped:
            break
        # zero-length activities fused a start with a later end: the vehicles going around them
        # wait a moment in a place of their own, so that the transitions follow one another
        before = waits
        for key in looped["groups"]:
            for ch in list(groups[key]):
                v, a, b = ch
                if not ({x.pid for x in a} | {x.pid for x in b}) & looped["places"]:
                    waits += 1
                    at = step_end(a)
                    w = [
                        Seg(
                            pid=ids.wait(v, waits, branch),
                            info=PlaceInfo(
                                kind="transit",
                                agents=frozenset({v}),
                                start=at,
                                end=at,
                                at=a[0].info.at,
                                branch=branch,
                                label=f"{v} waits",
                            ),
                        )
                    ]
                    places[w[0].pid] = w[0].info
                    i = changes.index(ch)
                    changes[i : i + 1] = [(v, a, w), (v, w, b)]
        if waits == before:
            raise NetError(f"cannot order the zero-length activities {sorted(looped['places'])} into transitions")

    def when(g: list[Change]) -> float:
        return max(s.info.end for _, a, _ in g for s in a)

    ordered = sorted(groups.values(), key=lambda g: (when(g), sorted(s.pid for _, a, _ in g for s in a)))
    n = len(transitions)
    for group in ordered:
        n += 1
        tid = ids.transition(n)
        ins: dict[str, set[str]] = {}
        outs: dict[str, set[str]] = {}
        for v, a, b in group:
            for s in a:
                ins.setdefault(s.pid, set()).add(v)
            for s in b:
                outs.setdefault(s.pid, set()).add(v)
        transitions[tid] = TransitionInfo(agents=frozenset(v for v, _, _ in group), time=when(group), branch=branch)
        arcs += [(p, tid, frozenset(cs)) for p, cs in sorted(ins.items())]
        arcs += [(tid, p, frozenset(cs)) for p, cs in sorted(outs.items())]


def _group(changes: list[Change], branch: str | None) -> dict[tuple, list[Change]]:
    uf = _Union()
    for _v, a, b in changes:
        keys = [("end", s.pid, branch) for s in a] + [("start", s.pid, branch) for s in b]
        for key in keys[1:]:
            uf.union(keys[0], key)
    groups: dict[tuple, list[Change]] = {}
    for ch in changes:
        groups.setdefault(uf.find(("end", ch[1][0].pid, branch)), []).append(ch)
    return groups


def _cycle(groups: dict[tuple, list[Change]]) -> dict | None:
    """A cycle among the would-be transitions (zero-length places between them): its groups and places."""
    g: nx.DiGraph[tuple] = nx.DiGraph()
    takes: dict[str, list[tuple]] = {}
    for key, group in groups.items():
        g.add_node(key)
        for _, a, _ in group:
            for x in a:
                takes.setdefault(x.pid, []).append(key)
    for key, group in groups.items():
        for _, _, b in group:
            for x in b:
                for k2 in takes.get(x.pid, ()):
                    g.add_edge(key, k2, place=x.pid)
    try:
        cycle = nx.find_cycle(g)
    except nx.NetworkXNoCycle:
        return None
    return {
        "groups": list(dict.fromkeys(k for edge in cycle for k in edge[:2])),
        "places": {g.edges[u, v]["place"] for u, v, *_ in cycle},
    }
