"""The plan net's firing rule as execution keeps it: a synchronisation transition fires once its time
has come and every vehicle of it holds at its item, with its token in place and the tasks it waits for
done; firing releases those vehicles. Pure: it changes only the `Progress` and `commanded` it is given.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, MutableMapping, Sequence

from gcs.execution.active import ActivePlan
from gcs.execution.evidence import proven
from gcs.execution.monitor import Progress
from gcs.execution.records import Fired
from gcs.execution.signals import Action, SetCurrent
from missions.model import Mission

EPS = 1e-6
END = (-1, -1)  # in a vehicle's visited items: its last item was reached


def fire_ready(
    plan: ActivePlan,
    p: Progress,
    mission: Mission,
    now: float,
    *,
    stopped: Callable[[str], bool],
    commanded: MutableMapping[str, tuple[int, int]],
) -> list[Action]:
    """Fire every transition the time and the vehicles allow, in the net's order (one firing can make the
    next ready); `stopped(v)` says a vehicle may not move on (lost, silent, halted, paused, aborted)."""
    out: list[Action] = []
    net = plan.net
    for t in net.transitions:
        if t in p.fired:
            continue
        info = net.transition(t)
        live = sorted(info.agents)
        if now + EPS < info.time or any(stopped(v) for v in live):
            continue
        if not all(p.current.get(v) == plan.holds.get(v, {}).get(t) for v in live):
            continue  # not every vehicle has arrived at its hold
        if not all(_token_before(plan, p, v, t) for v in live) or _waiting_for_predecessors(plan, p, mission, t):
            continue
        out += _fire(plan, p, t, now, live, commanded)
    return out


def _waiting_for_predecessors(plan: ActivePlan, p: Progress, mission: Mission, t: str) -> bool:
    """A task starts only once the planned tasks it comes `after` are done: the net links tasks of
    different vehicles only through the schedule's times, which execution does not keep exactly."""
    net = plan.net
    ending = plan.tasks_in(net.pre(t))
    planned = {st.task for st in plan.fleet.schedule.tasks}
    for task in plan.tasks_in(net.post(t)):
        spec = mission.tasks.get(task)
        for pred in spec.after if spec else ():
            if pred in planned and pred not in p.done and pred not in ending:
                return True
    return False


def _token_before(plan: ActivePlan, p: Progress, v: str, t: str) -> bool:
    fired = [x for x in plan.transitions_of(v) if x in p.fired]
    return {q for q, cs in plan.net.pre(t).items() if v in cs} <= plan.token_places(v, fired)


def _fire(
    plan: ActivePlan,
    p: Progress,
    t: str,
    now: float,
    live: Sequence[str],
    commanded: MutableMapping[str, tuple[int, int]],
) -> list[Action]:
    net = plan.net
    p.fired[t] = now
    finished = sorted(plan.tasks_in(net.pre(t)))
    started = sorted(plan.tasks_in(net.post(t)))
    for task in finished:
        p.running.pop(task, None)
        if proven(plan.photos, p, task):
            p.done.add(task)
        else:  # its photos have not come: done when they do (the controller), else a service_lost (the monitor)
            p.unproven[task] = now
    for task in started:
        p.running.setdefault(task, now)
    out: list[Action] = [
        Fired(
            time=now,
            version=plan.version,
            transition=t,
            planned=net.transition(t).time,
            vehicles=sorted(net.transition(t).agents),
            finished=finished,
            started=started,
        )
    ]
    for v in sorted(live):
        seq = plan.holds[v][t] + 1
        commanded[v] = (seq, p.current.get(v, 0))
        p.current[v] = seq
        out.append(SetCurrent(vehicle=v, seq=seq, why=f"release {t}"))
    return out


def running(plan: ActivePlan, p: Progress) -> dict[str, float]:
    """The tasks under some vehicle's token, and since when (the last firing behind the token)."""
    out: dict[str, float] = {}
    for v in plan.net.colours:
        fired = [t for t in plan.transitions_of(v) if t in p.fired]
        for task in plan.tasks_in(plan.token_places(v, fired)):
            if task not in p.done:
                out.setdefault(task, max((p.fired[t] for t in fired), default=0.0))
    return out


def complete(
    plan: ActivePlan, p: Progress, visited: Mapping[str, Sequence[tuple[int, int]]], aborted: set[str]
) -> bool:
    """Every vehicle still in the mission has passed all its transitions and reached its last item; an
    abort of everyone left is never "complete"."""
    if aborted and all(v in aborted or v in p.lost for v in plan.net.colours):
        return False
    for task in p.unproven:
        # a task whose photo is awaited is not done yet: it will be, or it is a service_lost
        if any(v not in p.lost and v not in aborted and v not in p.photos.get(task, ()) for v in plan.photos[task]):
            return False

    for v in plan.net.colours:
        if v in p.lost or v in aborted:
            continue
        if any(t not in p.fired for t in plan.transitions_of(v)) or END not in visited.get(v, []):
            return False
    return True
