"""The `events:`, `reactions:` and `commands:` sections (predicted and identified events, the firmware's
reaction modes per kind, the MAVLink commands of services)."""

from __future__ import annotations

from typing import Any

from missions.loader.reader import Reader, join, show, type_name
from missions.loader.suggest import did_you_mean
from missions.loader.vehicles import KINDS
from missions.model import Event, ServiceCommand, Task, Vehicle

EVENT_KINDS = ("predicted", "identified", "unidentified")


def read_events(rd: Reader, raw: Any, tasks: dict[str, Task], vehicles: dict[str, Vehicle]) -> tuple[Event, ...]:
    if raw is None:
        return ()
    if not isinstance(raw, list):
        rd.err("events", f"expected a list of events, got {type_name(raw)}")
        return ()
    out = []
    offered: set[str] = set()
    for v in rd.raw_vehicles.values():
        services = v.get("services") if isinstance(v, dict) else None
        if isinstance(services, dict):
            offered.update(services)
    for i, eraw in enumerate(raw):
        p = f"events[{i}]"
        e = rd.mapping(eraw, p)
        rd.keys(e, {"name", "kind", "affects", "task", "alternative"}, p)
        name = rd.text(e.get("name"), f"{p}.name")
        kind = e.get("kind")
        if kind not in EVENT_KINDS:
            rd.err(f"{p}.kind", f"expected one of {', '.join(EVENT_KINDS)}, got {show(kind)}")
        aff = rd.mapping(e.get("affects"), f"{p}.affects")
        rd.keys(aff, {"service", "vehicle"}, f"{p}.affects")
        service, vehicle = aff.get("service"), aff.get("vehicle")
        if service is not None and service not in offered:
            rd.warn(
                f"{p}.affects.service",
                f"no vehicle offers service '{service}'"
                f"{did_you_mean(str(service), offered)}; the event cannot happen "
                f"with this fleet",
            )
        if vehicle is not None and vehicle not in rd.raw_vehicles:
            rd.err(f"{p}.affects.vehicle", f"unknown vehicle '{vehicle}'{did_you_mean(str(vehicle), set(vehicles))}")
        task = e.get("task")
        if task is not None and task not in rd.raw_tasks:
            rd.err(f"{p}.task", f"unknown task '{task}'{did_you_mean(str(task), set(tasks))}")
        alternative = rd.name_list(e.get("alternative"), f"{p}.alternative")
        for j, a in enumerate(alternative):
            if a not in rd.raw_tasks:
                rd.err(f"{p}.alternative[{j}]", f"unknown task '{a}'")
        if kind == "predicted" and task is None:
            rd.err(p, "a predicted event names the 'task' whose outcome is uncertain")
        if name and kind in EVENT_KINDS:
            out.append(
                Event(
                    name=name,
                    kind=kind,
                    affects_service=service,
                    affects_vehicle=vehicle,
                    task=task,
                    alternative=tuple(alternative),
                )
            )
    return tuple(out)


def read_reactions(rd: Reader, raw: Any) -> dict[str, str]:
    d = rd.mapping(raw, "reactions")
    rd.keys(d, set(KINDS), "reactions")
    out = {"copter": "BRAKE", "rover": "HOLD"}
    for k, mode in d.items():
        if rd.text(mode, f"reactions.{k}"):
            out[str(k)] = str(mode).upper()
    return out


def read_commands(rd: Reader, raw: Any) -> dict[str, ServiceCommand]:
    out = {}
    for service, craw in rd.mapping(raw, "commands", "a mapping of service -> {command, params}").items():
        p = f"commands.{service}"
        c = rd.mapping(craw, p)
        rd.keys(c, {"command", "params", "end_params"}, p)
        name = rd.text(c.get("command"), f"{p}.command")
        params = _params(rd, c.get("params"), f"{p}.params")
        end = _params(rd, c["end_params"], f"{p}.end_params") if c.get("end_params") is not None else None
        if name:
            out[str(service)] = ServiceCommand(service=str(service), command=name, params=params, end_params=end)
    return out


def _params(rd: Reader, raw: Any, path: str) -> tuple[float | None, ...]:
    if raw is None:
        return ()
    if not isinstance(raw, list) or len(raw) > 7:
        rd.err(path, f"expected a list of up to 7 numbers (param1..7, null for unset), got {show(raw)}")
        return ()
    most = rd.limits.param
    return tuple(
        None if x is None else rd.number(x, join(path, i), minimum=-most, maximum=most) for i, x in enumerate(raw)
    )
