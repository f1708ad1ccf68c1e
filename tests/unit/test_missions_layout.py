"""missions/ stays in order (issue 15): small modules, short functions, and classes whose attributes
are all set in `__init__`; a module or function over its bound says why at its top."""

from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2] / "missions"
MAX_MODULE = 400  # lines
MAX_FUNCTION = 80  # lines
REASON = "long because"  # the words a docstring uses to keep a module or function over its bound


def _sources() -> list[tuple[Path, str, ast.Module]]:
    out = []
    for path in sorted(ROOT.rglob("*.py")):
        text = path.read_text()
        out.append((path.relative_to(ROOT.parent), text, ast.parse(text)))
    return out


def test_modules_and_functions_stay_small():
    too_long = []
    for path, text, tree in _sources():
        lines = len(text.splitlines())
        if lines > MAX_MODULE and REASON not in (ast.get_docstring(tree) or ""):
            too_long.append(f"{path}: {lines} lines")
        for node in ast.walk(tree):
            if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
                n = node.end_lineno - node.lineno + 1
                if n > MAX_FUNCTION and REASON not in (ast.get_docstring(node) or ""):
                    too_long.append(f"{path}:{node.lineno} {node.name}: {n} lines")
    assert not too_long, "over the bound without a reason: " + "; ".join(too_long)


def _assigned(fn: ast.FunctionDef) -> set[str]:
    """Attributes `self.x` the function binds (`self.x[k] = ...` changes one, it does not bind it)."""
    out = set()

    def bind(t: ast.expr) -> None:
        if isinstance(t, ast.Tuple | ast.List):
            for e in t.elts:
                bind(e)
        elif isinstance(t, ast.Attribute) and isinstance(t.value, ast.Name) and t.value.id == "self":
            out.add(t.attr)

    for node in ast.walk(fn):
        if isinstance(node, ast.Assign):
            for t in node.targets:
                bind(t)
        elif isinstance(node, ast.AnnAssign | ast.AugAssign):
            bind(node.target)
    return out


def test_every_attribute_of_a_class_is_set_in_its_init():
    late = []
    for path, _, tree in _sources():
        for cls in (n for n in ast.walk(tree) if isinstance(n, ast.ClassDef)):
            methods = [n for n in cls.body if isinstance(n, ast.FunctionDef)]
            init = next((m for m in methods if m.name == "__init__"), None)
            known = _assigned(init) if init else set()
            for m in methods:
                if m is not init:
                    late += [f"{path}: {cls.name}.{a} first set in {m.name}" for a in sorted(_assigned(m) - known)]
    assert not late, "; ".join(late)


def test_the_checks_see_what_they_look_for():
    # the walk reads the real tree: the planner's model and the loader's reader are there, with their __init__
    names = {(str(p), c.name) for p, _, t in _sources() for c in ast.walk(t) if isinstance(c, ast.ClassDef)}
    assert ("missions/planner/model.py", "PlanModel") in names
    assert ("missions/loader/reader.py", "Reader") in names
    bad = ast.parse(
        "class K:\n    def __init__(self):\n        self.a = 1\n    def f(self):\n        self.b, self.a[0] = 2, 3\n"
    )
    cls = bad.body[0]
    init, f = cls.body
    assert _assigned(f) - _assigned(init) == {"b"}
