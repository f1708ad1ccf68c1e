"""What a failure does: the mission as the rest of it is planned, the tasks and legs it hits, and where those lie
in the team plan."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, replace

from missions.model import Mission
from missions.net import ids
from missions.net.hierarchy import TeamPlan
from missions.repair.subproblem import EPS
from missions.repair.values import KINDS, ExecutionState, Failure, RepairError
from missions.schedule import Schedule, ScheduledTask, TravelLeg


def _validate(mission: Mission, failure: Failure) -> None:
    if failure.kind not in KINDS:
        raise RepairError(f"unknown failure kind {failure.kind!r}; expected one of {', '.join(KINDS)}")
    if failure.vehicle is not None and failure.vehicle not in mission.vehicles:
        raise RepairError(f"failure names vehicle {failure.vehicle!r}, which mission {mission.name} does not list")
    if failure.task is not None and failure.task not in mission.tasks:
        raise RepairError(f"failure names task {failure.task!r}, which mission {mission.name} does not list")
    needs = {
        "vehicle_lost": "vehicle",
        "battery_low": "vehicle",
        "service_lost": "service",
        "late": "task",
        "task_failed": "task",
        "road_blocked": "road",
    }
    unknown = [t for t in failure.scope if t not in mission.tasks]
    if unknown:
        raise RepairError(f"the replan names tasks mission {mission.name} does not list: {', '.join(unknown)}")
    if failure.kind in needs and getattr(failure, needs[failure.kind]) is None:
        raise RepairError(f"a {failure.kind} failure needs its {needs[failure.kind]}")
    if failure.road is not None:
        a, b = failure.road
        if not any({r.a, r.b} == {a, b} for r in mission.map.roads):
            raise RepairError(f"there is no road {a}-{b} in mission {mission.name}")


def apply_failure(mission: Mission, failure: Failure) -> Mission:
    """The mission as the rest of it has to be planned: a lost vehicle offers nothing, a failed service is gone,
    a blocked road is closed. The lost vehicle stays listed: executed tasks still name it."""
    _validate(mission, failure)
    if failure.kind == "vehicle_lost":
        assert failure.vehicle is not None  # _validate: the failure names its vehicle
        v = mission.vehicles[failure.vehicle]
        return replace(mission, vehicles={**mission.vehicles, v.name: replace(v, services={})})
    if failure.kind == "service_lost":
        names = [failure.vehicle] if failure.vehicle else list(mission.vehicles)
        vehicles = dict(mission.vehicles)
        for n in names:
            vehicles[n] = replace(
                vehicles[n], services={s: u for s, u in vehicles[n].services.items() if s != failure.service}
            )
        return replace(mission, vehicles=vehicles)
    if failure.kind == "road_blocked":
        assert failure.road is not None  # _validate: the failure names its road
        a, b = failure.road
        if any({x, y} == {a, b} for x, y in mission.map.blocked):
            return mission
        return replace(mission, map=replace(mission.map, blocked=(*mission.map.blocked, (a, b))))
    return mission


@dataclass(frozen=True, kw_only=True)
class Context:
    mission: Mission  # as given
    repaired: Mission  # apply_failure
    schedule: Schedule
    failure: Failure
    state: ExecutionState
    entries: Mapping[str, ScheduledTask]
    hit: frozenset[str]  # unfinished tasks whose entry the failure invalidates
    blocked_legs: tuple[TravelLeg, ...]  # remaining legs over a blocked road
    lost: str | None

    @property
    def fixed_running(self) -> frozenset[str]:
        return frozenset(self.state.running) - self.hit - frozenset(self.state.done)

    @property
    def resolvable(self) -> frozenset[str]:
        """Tasks a repair may re-solve: neither done nor carrying on."""
        return frozenset(self.mission.tasks) - frozenset(self.state.done) - self.fixed_running


def consumes(mission: Mission, st: ScheduledTask) -> Mapping[str, float]:
    return mission.tasks[st.task].recipe(st.recipe).consumes


def context_of(mission: Mission, schedule: Schedule, failure: Failure, state: ExecutionState) -> Context:
    repaired = apply_failure(mission, failure)
    entries = {t.task: t for t in schedule.tasks}
    unknown = (set(state.done) | set(state.running)) - set(mission.tasks)
    if unknown:
        raise RepairError(f"execution state names tasks mission {mission.name} does not list: {sorted(unknown)}")
    unfinished = [t for t in schedule.tasks if t.task not in state.done]
    v = failure.vehicle
    hit: set[str] = set()
    if failure.kind == "vehicle_lost":
        hit = {t.task for t in unfinished if v in t.agents}
    elif failure.kind == "service_lost":
        assert failure.service is not None  # _validate: the failure names its service
        hit = {
            t.task
            for t in unfinished
            if any(u.get(failure.service) for name, u in t.agents.items() if v is None or name == v)
        }
    elif failure.kind in ("late", "task_failed"):
        hit = {failure.task} if failure.task in entries and failure.task not in state.done else set()
    elif failure.kind == "operator_replan":
        # nothing failed: the tasks the operator named locate the repair; a running task carries on
        hit = {t.task for t in unfinished if t.task in failure.scope and t.task not in state.running}
    elif failure.kind == "battery_low":
        assert v is not None  # _validate: the failure names its vehicle
        tracked = set(mission.vehicles[v].consumables)
        hit = {t.task for t in unfinished if v in t.agents and tracked & set(consumes(mission, t))}
    # a task that should have begun and has not is as good as failed
    hit |= {t.task for t in unfinished if t.task not in state.running and t.start < state.now - EPS}
    blocked: list[TravelLeg] = []
    if failure.kind == "road_blocked":
        assert failure.road is not None  # _validate: the failure names its road
        pair = set(failure.road)
        for leg in schedule.travel:
            if (
                leg.end > state.now + EPS
                and repaired.vehicles[leg.agent].kind == "rover"
                and any({a, b} == pair for a, b in zip(leg.path, leg.path[1:], strict=False))
            ):
                blocked.append(leg)
    return Context(
        mission=mission,
        repaired=repaired,
        schedule=schedule,
        failure=failure,
        state=state,
        entries=entries,
        hit=frozenset(hit),
        blocked_legs=tuple(blocked),
        lost=v if failure.kind == "vehicle_lost" else None,
    )


def footprint(ctx: Context, team: TeamPlan) -> list[str] | None:
    """The team-plan leaves the failure touches; None when one of them is not in the team plan."""
    leaves: list[str] = []
    names = set(team.tree.nodes)
    for task in sorted(ctx.hit):
        if ids.place(task) not in names:
            return None
        leaves.append(ids.place(task))
    for leg in ctx.blocked_legs:
        transit = [
            n
            for n in team.leaves()
            if (p := team.node(n)).kind == "transit"
            and leg.agent in p.agents
            and p.start <= leg.start + EPS
            and p.end >= leg.end - EPS
        ]
        leaves += transit[:1]
        nxt = sorted(
            (
                t
                for t in ctx.schedule.tasks
                if leg.agent in t.agents and t.start >= leg.end - EPS and t.task in ctx.resolvable
            ),
            key=lambda t: t.start,
        )
        if nxt:
            if ids.place(nxt[0].task) not in names:
                return None
            leaves.append(ids.place(nxt[0].task))
        if not transit and not nxt:
            return None
    return leaves


def lowest_common(team: TeamPlan, leaves: list[str]) -> str:
    chains = [(*team.ancestors(n), n) for n in leaves]
    common = team.root
    for level in zip(*chains, strict=False):
        if len(set(level)) != 1:
            break
        common = level[0]
    return common


def node_scope(
    ctx: Context, team: TeamPlan, nid: str, everyone: frozenset[str]
) -> tuple[frozenset[str], frozenset[str]]:
    """A team-plan node's unfinished tasks and its usable vehicles (the whole team at the root)."""
    if nid == team.root:
        return ctx.resolvable, everyone
    under = {t for n in team.walk(nid) if (t := team.node(n).task) and n == ids.place(t)}
    return frozenset(under) & ctx.resolvable, frozenset(team.node(nid).agents) & everyone
