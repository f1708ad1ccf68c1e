"""Small hand-made schedules and nets: one per activity pattern of the paper, and the paper mission's plan.

They are what the tests, the docs and a curious reader feed the reduction with; each pattern net is
the smallest net in which its rule, and no earlier one, applies.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

from missions.net import ids
from missions.net.petri import PlaceInfo, PlanNet, TransitionInfo, make_net
from missions.schedule import Schedule, ScheduledTask, TravelLeg


def paper_schedule() -> Schedule:
    """The plan the planner finds for `missions/examples/paper.yaml` (copters a, b; rovers c, d)."""

    def task(name: str, recipe: str, start: float, end: float, at: str, **agents: dict[str, int]) -> ScheduledTask:
        return ScheduledTask(task=name, recipe=recipe, start=start, end=end, at=at, agents=agents)

    def leg(agent: str, start: float, end: float, *path: str) -> TravelLeg:
        return TravelLeg(agent=agent, origin=path[0], to=path[-1], start=start, end=end, path=path)

    return Schedule(
        mission="stereo-survey",
        status="optimal",
        objective=-19.45,
        makespan=210.0,
        solve_seconds=0.1,
        tasks=(
            task("scout", "scout-ir", 49, 69, "hill", a={"fly": 1, "cam_ir": 1}),
            task("reach_ridge", "ground-reach", 146, 151, "ridge", c={"drive": 1}, d={"drive": 1}),
            task("relay", "radio-relay", 151, 181, "ridge", b={"radio": 1}),
            task("stereo", "stereo-ir", 151, 181, "ridge", a={"cam_ir": 1}, b={"cam_ir": 1}),
            task("rendezvous", "meet", 200, 210, "goal", a={"fly": 1}, b={"fly": 1}, c={"drive": 1}, d={"drive": 1}),
        ),
        dropped=("align",),
        travel=(
            leg("a", 0, 48.877, "base", "hill"),
            leg("b", 0, 49.396, "base", "ridge"),
            leg("c", 0, 145.039, "base", "bridge", "ridge"),
            leg("d", 0, 145.039, "base", "bridge", "ridge"),
            leg("a", 69, 92.345, "hill", "ridge"),
            leg("c", 151, 197.098, "ridge", "goal"),
            leg("d", 151, 197.098, "ridge", "goal"),
            leg("a", 181, 199.439, "ridge", "goal"),
            leg("b", 181, 199.439, "ridge", "goal"),
        ),
    )


Arc = tuple[Sequence[str], str, Sequence[str]]  # input places, transition, output places


def net_from(
    places: Mapping[str, str],
    arcs: Sequence[Arc],
    *,
    times: Mapping[str, float] | None = None,
    branches: Mapping[str, str] | None = None,
) -> PlanNet:
    """A net from place -> vehicles ("xy" means x and y) and (inputs, transition, outputs) triples.

    Arc colours are the vehicles the two places share; the initial marking puts each vehicle in the
    first place (in `places` order) that nothing feeds and that names it.
    """
    times = times or {}
    fed = {p for _, _, outs in arcs for p in outs}
    infos = {
        p: PlaceInfo(kind="task", agents=frozenset(v), start=float(i), end=float(i + 1), label=p)
        for i, (p, v) in enumerate(places.items())
    }
    transitions, edges = {}, []
    for ins, t, outs in arcs:
        agents = frozenset().union(*(infos[p].agents for p in ins))
        transitions[t] = TransitionInfo(agents=agents, time=times.get(t, 0.0), branch=(branches or {}).get(t))
        edges += [(p, t, infos[p].agents) for p in ins] + [(t, p, infos[p].agents) for p in outs]
    initial: dict[str, frozenset[str]] = {}
    placed: set[str] = set()
    for p, info in infos.items():
        if p not in fed:
            initial[p] = info.agents - placed
            placed |= info.agents
    return make_net(
        places={ids.place(k): v for k, v in infos.items()},
        transitions={ids.transition(k): v for k, v in transitions.items()},
        arcs=[(_node(a, places), _node(b, places), c) for a, b, c in edges],
        initial={ids.place(k): v for k, v in initial.items() if v},
    )


def _node(name: str, places: Mapping[str, str]) -> str:
    return ids.place(name) if name in places else ids.transition(name)


def pattern_nets() -> dict[str, PlanNet]:
    """One net per rule: the pattern in its smallest context (the keys are the rule names)."""
    return {
        "seq": net_from({"a": "x", "b": "x", "c": "x"}, [(["a"], "1", ["b"]), (["b"], "2", ["c"])]),
        "par": net_from(
            {"s": "xy", "p": "x", "q": "y", "e": "xy"}, [(["s"], "1", ["p", "q"]), (["p", "q"], "2", ["e"])]
        ),
        "alt": net_from(
            {"s": "x", "r1": "x", "r2": "x", "e": "x"},
            [(["s"], "1", ["r1"]), (["r1"], "2", ["e"]), (["s"], "3", ["r2"]), (["r2"], "4", ["e"])],
            branches={"3": "miss", "4": "miss"},
        ),
        # y, on its own so far, joins x's activity; z works elsewhere meanwhile
        "arr": net_from(
            {"s1": "xz", "p": "x", "w": "z", "s2": "y", "q": "xy", "e": "xyz"},
            [(["s1"], "1", ["p", "w"]), (["p", "s2"], "2", ["q"]), (["q", "w"], "3", ["e"])],
        ),
        # the mirror image: y leaves x's activity and is done
        "wdr": net_from(
            {"e": "xyz", "q": "xy", "w": "z", "p": "x", "s2": "y", "s1": "xz"},
            [(["e"], "3", ["q", "w"]), (["q"], "2", ["p", "s2"]), (["p", "w"], "1", ["s1"])],
        ),
        # z leaves y's subteam for x's between a split and a merge
        "xfer": net_from(
            {"s": "xyz", "a1": "x", "b1": "yz", "d": "z", "b2": "y", "a2": "xz", "e": "xyz"},
            [
                (["s"], "0", ["a1", "b1"]),
                (["b1"], "b", ["b2", "d"]),
                (["a1", "d"], "a", ["a2"]),
                (["a2", "b2"], "1", ["e"]),
            ],
        ),
        # two courses that never meet again: no rule closes it
        "block": net_from(
            {"s": "x", "r1": "x", "e1": "x", "r2": "x", "e2": "x"},
            [(["s"], "1", ["r1"]), (["r1"], "2", ["e1"]), (["s"], "3", ["r2"]), (["r2"], "4", ["e2"])],
        ),
    }
