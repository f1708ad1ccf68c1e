"""The run's `--out` links (gcs.forwarding): opened with the fleet's links, each mission change another
station makes recorded, and that vehicle's on-board digest forgotten (the next plan re-uploads it)."""

from __future__ import annotations

import contextlib
from collections.abc import Callable, MutableMapping
from typing import Any

from gcs.execution.fleetlinks import FleetLinks
from gcs.execution.records import MissionChangedElsewhere, Record
from gcs.forwarding import Forwarding
from vehicles.link.mission_watch import MissionChanged


async def open_outs(
    stack: contextlib.AsyncExitStack,
    urls: tuple[str, ...],
    fleet: FleetLinks,
    *,
    record: Callable[[Record], None],
    now: Callable[[], float],
    onboard: MutableMapping[str, Any],
) -> Forwarding | None:
    """The forwarding to `urls`, closed with `stack` (None without any)."""
    if not urls:
        return None
    names = {sysid: name for name, sysid in fleet.sysid.items()}
    by_sysid = {fleet.sysid[n]: fleet.link(n) for n in fleet.mission.vehicles}

    def changed(change: MissionChanged, url: str) -> None:
        vehicle = names.get(change.sysid)
        if vehicle is None:
            return
        onboard.pop(vehicle, None)  # what is on board is no longer known to be the plan's
        record(
            MissionChangedElsewhere(
                time=now(), vehicle=vehicle, by=change.by, out=url, what=change.what, written=change.written
            )
        )

    forwarding = await Forwarding(urls, by_sysid, changed).open()
    stack.callback(forwarding.close)
    return forwarding


def changed_since_upload(journal) -> dict[str, str]:
    """Vehicle -> what another GCS did to its mission after this GCS last uploaded it (from the journal)."""
    out: dict[str, str] = {}
    for e in journal.events("mission_changed"):
        last = [u["time"] for u in journal.uploads(e["vehicle"]) if u["ok"]]
        if not last or e["time"] >= max(last):
            out[e["vehicle"]] = f"GCS {e['by']} through {e['out']}: {e['what']}"
    return out
