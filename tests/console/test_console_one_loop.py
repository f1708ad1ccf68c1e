"""The console runs on one event loop: no thread, lock or loop bridge of its own in `gcs/console` (solves and
a fault source that blocks go through `asyncio.to_thread`; the runner and the links are the app's workers),
and no class there over 30 methods counting the project's own bases."""

from __future__ import annotations

import ast
import importlib
import inspect
import pkgutil
from pathlib import Path

import gcs.console

CONSOLE = Path(gcs.console.__file__).parent
BANNED_MODULES = {"threading", "_thread", "concurrent", "concurrent.futures", "queue", "multiprocessing"}
BANNED_NAMES = {
    "Thread",
    "Lock",
    "RLock",
    "Condition",
    "Semaphore",
    "run_coroutine_threadsafe",
    "new_event_loop",
    "call_from_thread",
    "run_forever",
    "set_event_loop",
    "ThreadPoolExecutor",
}
MAX_METHODS = 30


def _sources() -> list[Path]:
    return sorted(CONSOLE.rglob("*.py"))


def _offences(text: str, name: str) -> list[str]:
    tree = ast.parse(text, filename=name)
    found = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found += [f"import {a.name}" for a in node.names if a.name.split(".")[0] in BANNED_MODULES]
        elif isinstance(node, ast.ImportFrom) and node.module and node.module.split(".")[0] in BANNED_MODULES:
            found.append(f"from {node.module} import …")
        elif isinstance(node, ast.Attribute) and node.attr in BANNED_NAMES:
            found.append(f".{node.attr}")
        elif isinstance(node, ast.Name) and node.id in BANNED_NAMES:
            found.append(node.id)
    return [f"{name}:{o}" for o in found]


def test_the_console_has_no_thread_lock_or_loop_bridge_of_its_own():
    assert len(_sources()) > 20
    offences = [o for p in _sources() for o in _offences(p.read_text(encoding="utf-8"), p.name)]
    assert offences == []


def test_the_check_catches_what_the_console_had():
    # what gcs/console/live/backend.py and bridge.py held before the console had one loop
    old = (
        "import asyncio\nimport threading\n"
        "lock = threading.RLock()\nloop = asyncio.new_event_loop()\n"
        "asyncio.run_coroutine_threadsafe(None, loop)\n"
    )
    found = {o.split(":", 1)[1] for o in _offences(old, "old.py")}
    assert found >= {"import threading", ".RLock", ".new_event_loop", ".run_coroutine_threadsafe"}


def _methods(cls: type) -> set[str]:
    names: set[str] = set()
    for base in cls.__mro__:
        if base.__module__.split(".")[0] in ("gcs", "missions", "vehicles", "sitl_stub"):
            names |= {
                k
                for k, v in vars(base).items()
                if inspect.isfunction(v) or isinstance(v, property | staticmethod | classmethod)
            }
    return names


def _classes() -> list[type]:
    out = []
    for info in pkgutil.walk_packages(gcs.console.__path__, "gcs.console."):
        module = importlib.import_module(info.name)
        out += [c for c in vars(module).values() if inspect.isclass(c) and c.__module__ == module.__name__]
    return out


def test_no_console_class_has_more_than_30_methods_counting_our_own_bases():
    classes = _classes()
    assert any(c.__name__ == "LiveBackend" for c in classes) and any(c.__name__ == "ConsoleApp" for c in classes)
    big = {c.__qualname__: len(_methods(c)) for c in classes if len(_methods(c)) > MAX_METHODS}
    assert big == {}


def test_no_console_class_is_assembled_from_mixins_of_ours():
    mixed = {
        c.__qualname__: [b.__name__ for b in c.__bases__ if b.__module__.startswith("gcs.")]
        for c in _classes()
        if sum(1 for b in c.__bases__ if b.__module__.startswith("gcs.")) > 0 and not _is_protocol_or_error(c)
    }
    assert mixed == {}


def _is_protocol_or_error(cls: type) -> bool:
    """A subclass of one of our errors, or a Textual message of our widgets, is not a mixin pile."""
    return issubclass(cls, Exception) or any(b.__name__ == "Message" for b in cls.__mro__)
