from __future__ import annotations

import asyncio
import time
from collections.abc import Awaitable, Callable
from pathlib import Path

import pytest

from missions import Mission, load_mission

REPO = Path(__file__).resolve().parent.parent
EXAMPLES = REPO / "missions" / "examples"

# The modules that take longest (each 55-110 s here, measured with --junitxml): they start first, so that
# none of them is left running alone at the end of a parallel run (`--no-loadscope-reorder` in addopts
# keeps this order; xdist would otherwise start the modules with the most tests first, and these last)
LONGEST_FIRST = (
    "tests/sitl/test_run_mixed.py",
    "tests/integration/test_run_cases.py",
    "tests/sitl/test_demo_px4.py",
    "tests/sitl/test_demo_ardupilot.py",
    "tests/integration/test_run_safety.py",
    "tests/sitl/test_run_ardupilot.py",
    "tests/console/test_console_live.py",
    "tests/sitl/test_stub_matches_ardupilot.py",
    "tests/sitl/test_stub_matches_px4.py",
    "tests/unit/test_types.py",  # mypy over the whole tree, 30-60 s from a cold cache
)


def pytest_collection_modifyitems(config, items) -> None:
    """The longest modules first, then the other end-to-end ones (real firmware, then slow), then the rest;
    a module's tests stay together and in their order."""

    def path_of(item) -> str:
        return Path(str(item.fspath)).resolve().relative_to(REPO).as_posix()

    def rank(item) -> tuple[int, int]:
        path = path_of(item)
        if path in LONGEST_FIRST:
            return (0, LONGEST_FIRST.index(path))
        if path.startswith("tests/sitl/"):
            return (1, 0)
        return (2, 0) if item.get_closest_marker("slow") else (3, 0)

    by_module: dict[str, tuple[int, int]] = {}
    for item in items:
        by_module[path_of(item)] = min(by_module.get(path_of(item), (9, 0)), rank(item))
    items[:] = sorted(items, key=lambda item: by_module[path_of(item)])


async def until(
    pred: Callable[[], object],
    timeout: float = 30.0,
    what: str = "condition",
    *,
    pause: Callable[[float], Awaitable[object]] = asyncio.sleep,
    step: float = 0.02,
    context: Callable[[], str] | None = None,
) -> None:
    """Yield to the event loop (or a Textual pilot: `pause=pilot.pause`) until `pred()` holds; fail naming
    `what`, and what `context()` says, after `timeout` wall seconds."""
    deadline = time.monotonic() + timeout
    while not pred():
        if time.monotonic() > deadline:
            extra = f"; {context()}" if context else ""
            raise AssertionError(f"{what}: not within {timeout:g} s{extra}")
        await pause(step)


def wait(pred: Callable[[], object], timeout: float = 40.0, what: str = "condition", step: float = 0.02) -> None:
    """`until` for a test without an event loop (the GCS runs in another process or thread)."""
    deadline = time.monotonic() + timeout
    while not pred():
        if time.monotonic() > deadline:
            raise AssertionError(f"{what}: not within {timeout:g} s")
        time.sleep(step)


@pytest.fixture(scope="session")
def paper_mission() -> Mission:
    return load_mission(EXAMPLES / "paper.yaml")
