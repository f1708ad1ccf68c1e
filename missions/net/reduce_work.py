"""The net under reduction (`Work`: adjacency only, mutable) and the log entry of one rule application."""

from __future__ import annotations

from dataclasses import dataclass

from missions.net import ids
from missions.net.names import Leaf, Name, Op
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


class Work:
    """The net being reduced: adjacency only (mutable, private to `reduce_net`)."""

    def __init__(self, net: PlanNet, part: tuple[Work, set[str], set[str]] | None = None) -> None:
        """The whole net, or with `part` (a net, its places, its transitions) a part of that net that shares
        its names and log (its transitions' arcs cut to those places)."""
        if part is None:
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
        else:
            whole, places, transitions = part
            self.places = set(places)
            self.pre = {t: whole.pre[t] & places for t in transitions}
            self.post = {t: whole.post[t] & places for t in transitions}
            self.agents, self.start, self.time, self.branch = whole.agents, whole.start, whole.time, whole.branch
            self.fused, self.exprs, self.rules, self.ids, self.steps = (
                whole.fused,
                whole.exprs,
                whole.rules,
                whole.ids,
                whole.steps,
            )
        self._index: tuple[dict[str, set[str]], dict[str, set[str]]] | None = None
        self.net = net

    def sub(self, places: set[str], transitions: set[str]) -> Work:
        """A part of this net (its transitions' arcs cut to those places), sharing names and the log."""
        return Work(self.net, (self, places, transitions))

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
        rid = ids.reduced(self.ids[0])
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


def place_key(w: Work, p: str) -> tuple:
    return (w.start[p], p)
