"""The stub's split by concept holds: what differs by kind is asked of the kind (never `kind == "copter"`
outside `sitl_stub/kinds/`), what differs by firmware of the firmware, and no module grows past ~450 lines."""

from __future__ import annotations

import ast
import importlib
import inspect
import re
from pathlib import Path

import networkx as nx

STUB = Path(__file__).resolve().parents[2] / "sitl_stub"
KIND_TEST = re.compile(r"""(==|!=|\bin\b)\s*\(?\s*["'](copter|rover)["']|["'](copter|rover)["']\s*(==|!=)""")
FIRMWARE_TEST = re.compile(r"""(==|!=)\s*["'](ardupilot|px4)["']|firmware\.name\s*(==|!=)""")


def test_no_kind_or_firmware_is_tested_by_name_outside_its_package():
    found = []
    for path in sorted(STUB.rglob("*.py")):
        rel = path.relative_to(STUB).as_posix()
        for n, line in enumerate(path.read_text().splitlines(), 1):
            if KIND_TEST.search(line) and not rel.startswith("kinds/"):
                found.append(f"{rel}:{n}: {line.strip()}")
            if FIRMWARE_TEST.search(line) and not rel.startswith("firmware/"):
                found.append(f"{rel}:{n}: {line.strip()}")
    assert found == []


def test_the_vehicle_modules_stay_small():
    sizes = {p.relative_to(STUB).as_posix(): len(p.read_text().splitlines()) for p in STUB.rglob("*.py")}
    split = (
        "vehicle.py",
        "executor.py",
        "body.py",
        "modes.py",
        "dispatch.py",
        "telemetry.py",
        "payloads.py",
        "parts.py",
    )
    assert {m: sizes[m] for m in split if sizes[m] > 450} == {}
    assert max(sizes[m] for m in split) > 100  # the files exist and are read


def _modules() -> dict[str, Path]:
    out = {}
    for path in STUB.rglob("*.py"):
        parts = path.relative_to(STUB.parent).with_suffix("").parts
        out[".".join(parts[:-1] if parts[-1] == "__init__" else parts)] = path
    return out


def _imports(path: Path, modules: dict[str, Path]) -> set[str]:
    """The sitl_stub modules `path` imports, TYPE_CHECKING imports included (an annotation is a dependency
    too); `from pkg import sub` is an edge to the submodule, not to the package's __init__."""
    out = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            out |= {a.name for a in node.names if a.name in modules}
        elif isinstance(node, ast.ImportFrom) and node.module in modules:
            for a in node.names:
                sub = f"{node.module}.{a.name}"
                out.add(sub if sub in modules else node.module)
    return out


def test_the_stub_import_graph_has_no_cycle():
    modules = _modules()
    graph = nx.DiGraph()
    graph.add_nodes_from(modules)
    for name, path in modules.items():
        graph.add_edges_from((name, dep) for dep in _imports(path, modules) if dep != name)
    cycles = [sorted(c) for c in nx.strongly_connected_components(graph) if len(c) > 1]
    assert cycles == []
    assert graph.number_of_edges() > 40  # the parse found the imports


def _classes() -> dict[str, type]:
    out = {}
    for name in _modules():
        if name.endswith("__main__"):
            continue  # runs the command line
        module = importlib.import_module(name)
        for cls in vars(module).values():
            if inspect.isclass(cls) and cls.__module__ == name:
                out[f"{name}.{cls.__qualname__}"] = cls
    return out


METHODS = (property, staticmethod, classmethod)


def _own(cls: type) -> list[type]:
    """The class and its bases defined in sitl_stub (Protocol and library bases are not ours)."""
    return [c for c in cls.__mro__ if c.__module__.startswith("sitl_stub")]


def test_no_stub_class_has_more_than_30_methods_or_mixes_project_classes():
    # a mixin pile is a class with more than one base of ours sharing its self (SimVehicle had three);
    # one interface with its implementations (transport's Endpoint) is not one
    sizes, mixed = {}, {}
    for name, cls in _classes().items():
        ours = _own(cls)
        bases = [b.__qualname__ for b in cls.__bases__ if b.__module__.startswith("sitl_stub")]
        if len(bases) > 1:
            mixed[name] = bases
        methods = {k for c in ours for k, v in vars(c).items() if inspect.isfunction(v) or isinstance(v, METHODS)}
        sizes[name] = len(methods)
    assert {n: s for n, s in sizes.items() if s > 30} == {}
    assert mixed == {}
    assert sizes["sitl_stub.vehicle.SimVehicle"] >= 5  # counted
