from __future__ import annotations

import asyncio
import time
from collections.abc import Awaitable, Callable
from pathlib import Path

import pytest

from missions import Mission, load_mission

REPO = Path(__file__).resolve().parent.parent
EXAMPLES = REPO / "missions" / "examples"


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
