"""What the benches against real SITL share: the private network namespace they run in, and the way they
measure, report and write their figures."""

from __future__ import annotations

import json
import os
import sys
from collections.abc import Callable, Iterable, Sequence
from dataclasses import asdict
from typing import Any

from gcs.bench.clients import quiet_mavsdk
from gcs.netns import SitlError, enter_reexec_namespace, only_loopback, reexec_in_private_netns
from missions.errors import ElaiaError

EXIT_UNAVAILABLE = 4  # no SITL here (no binaries, no private network namespace)


def outside_netns(
    title: str,
    firmware: str,
    unavailable: Callable[[], str | None],
    found: Callable[[], object],
    missing: str,
    argv: Callable[[], Sequence[str]],
) -> int | None:
    """None when this process may measure (in a private network namespace, the binaries found); else the exit
    code: the bench re-run in a namespace of its own, or EXIT_UNAVAILABLE with the reason on stderr."""
    if not enter_reexec_namespace():
        why = unavailable()
        if why is not None:
            print(f"{title}: {firmware} is unavailable here: {why}", file=sys.stderr)
            return EXIT_UNAVAILABLE
        return reexec_in_private_netns(argv())
    if found() is None or not only_loopback():
        print(f"{title}: {missing}, or not in a private network namespace", file=sys.stderr)
        return EXIT_UNAVAILABLE
    return None


def measure_and_report(
    title: str,
    fig: Any,
    clients: Sequence[str],
    measure: Callable[[], None],
    report: Callable[[Any], Iterable[str]],
    json_path: str | None,
    outcome: Callable[[], dict[str, bool]],
) -> int:
    """Measure into `fig` (its loads before and after), print its report, write it as JSON with `outcome`'s
    flags; 0 when every flag holds, 1 when one does not or the measure failed (the reason on stderr)."""
    try:
        if "mavsdk" in clients:
            quiet_mavsdk()
        measure()
    except (SitlError, ElaiaError) as e:
        print(f"{title}: {e.title}: {e}", file=sys.stderr)
        return 1
    fig.load_after = list(os.getloadavg())
    for line in report(fig):
        print(line, flush=True)
    flags = outcome()
    if json_path:
        with open(json_path, "w", encoding="utf-8") as f:
            json.dump({**asdict(fig), **flags}, f, indent=2)
    return 0 if all(flags.values()) else 1
