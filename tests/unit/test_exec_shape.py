"""The execution layer's shape (docs/execution.md): small objects composed, no mixins, and the controller's
phase, plan and pending repair written in one file."""

from __future__ import annotations

import ast
from pathlib import Path

EXECUTION = Path(__file__).resolve().parents[2] / "gcs" / "execution"
MAX_METHODS = 30
COURSE = {"phase", "plan", "pending", "_phase", "_plan", "_pending"}


def _classes() -> dict[str, tuple[Path, ast.ClassDef]]:
    out: dict[str, tuple[Path, ast.ClassDef]] = {}
    for path in sorted(EXECUTION.rglob("*.py")):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ClassDef):
                out[node.name] = (path, node)
    return out


def _base_names(node: ast.ClassDef) -> list[str]:
    return [b.id for b in node.bases if isinstance(b, ast.Name)]


def method_count(name: str, classes: dict[str, tuple[Path, ast.ClassDef]]) -> int:
    """A class's methods (properties included) and those of its project-defined bases, each name once."""
    seen: set[str] = set()
    todo = [name]
    while todo:
        _, node = classes[todo.pop()]
        seen |= {f.name for f in node.body if isinstance(f, ast.FunctionDef | ast.AsyncFunctionDef)}
        todo += [b for b in _base_names(node) if b in classes]
    return len(seen)


def test_no_class_of_execution_has_over_30_methods_counting_its_project_bases():
    classes = _classes()
    counts = {n: method_count(n, classes) for n in classes}
    assert counts["Runner"] >= 10 and counts["Controller"] >= 10, counts  # the count sees them
    assert {n: c for n, c in counts.items() if c > MAX_METHODS} == {}


def test_no_mixins_a_class_has_at_most_one_base_of_the_project():
    classes = _classes()
    mixed = {n: b for n, (_, node) in classes.items() if len(b := [x for x in _base_names(node) if x in classes]) > 1}
    assert mixed == {}
    assert _base_names(classes["Runner"][1]) == [] and _base_names(classes["Controller"][1]) == []


def test_the_phase_plan_and_pending_repair_are_written_in_phase_py_alone():
    writes: list[str] = []
    for path in sorted(EXECUTION.rglob("*.py")):
        for node in ast.walk(ast.parse(path.read_text())):
            targets = node.targets if isinstance(node, ast.Assign) else []
            if isinstance(node, ast.AugAssign | ast.AnnAssign):
                targets = [node.target]
            for t in targets:
                if isinstance(t, ast.Attribute) and t.attr in COURSE:
                    writes.append(f"{path.name}:{node.lineno} .{t.attr}")
    assert writes and all(w.startswith("phase.py:") for w in writes), writes
