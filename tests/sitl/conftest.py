"""Real ArduPilot SITL (../shared/ardupilot-sitl): every test gets its own private network namespace,
with the SITL instances and the GCS side by side in it, so SITL never binds outside it.

    def test_x(netns):
        def body():
            with SitlFleet(vehicles, speedup=SPEEDUP) as fleet:
                ...
        in_netns(netns, body)
"""

from __future__ import annotations

import asyncio
import threading
from collections.abc import Callable
from typing import Any

import pytest

from gcs.netns import NetNamespace
from gcs.px4_sitl import px4_unavailable
from gcs.sitl import sitl_unavailable

SPEEDUP = 5.0  # simulated seconds per wall second; gcs run --time-scale matches it

_WHY_NOT = sitl_unavailable()
_WHY_NOT_PX4 = px4_unavailable()


def pytest_collection_modifyitems(items):
    for item in items:
        if "tests/sitl/" in str(item.fspath).replace("\\", "/"):
            item.add_marker(pytest.mark.sitl)
            item.add_marker(pytest.mark.slow)


@pytest.fixture
def netns():
    if _WHY_NOT:
        pytest.skip(f"ArduPilot SITL unavailable: {_WHY_NOT}")
    with NetNamespace() as ns:
        yield ns


@pytest.fixture
def px4_netns():
    """A private network namespace for PX4 SITL (skipped where PX4 SITL cannot run)."""
    if _WHY_NOT_PX4:
        pytest.skip(f"PX4 SITL unavailable: {_WHY_NOT_PX4}")
    with NetNamespace() as ns:
        yield ns


def in_netns(ns: NetNamespace, fn: Callable[[], Any], *, timeout: float = 240.0) -> Any:
    """Run `fn` in a thread inside the namespace (sockets and processes it makes live there); its result."""
    box: dict[str, Any] = {}

    def run() -> None:
        try:
            with ns.entered():
                box["value"] = fn()
        except BaseException as e:  # relayed to the test's thread below
            box["error"] = e

    t = threading.Thread(target=run, name="in-netns", daemon=True)
    t.start()
    t.join(timeout)
    if t.is_alive():
        raise TimeoutError(f"the test body did not finish within {timeout:g} s")
    if "error" in box:
        raise box["error"]
    return box.get("value")


def run_async(ns: NetNamespace, factory: Callable[[], Any], *, timeout: float = 240.0) -> Any:
    """`asyncio.run(factory())` inside the namespace."""
    return in_netns(ns, lambda: asyncio.run(asyncio.wait_for(factory(), timeout)), timeout=timeout + 15)
