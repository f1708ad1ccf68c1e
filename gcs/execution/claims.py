"""A vehicle two addresses claim before its first upload is not uploaded to until the operator says which
one it is (issue 24, 2): first come must not fly."""

from __future__ import annotations

import asyncio
from collections.abc import Callable

from gcs.execution.fleetlinks import FleetLinks
from gcs.execution.records import PeerConflicted, Record
from vehicles.link.peers import address_text

POLL_S = 0.2  # seconds between two looks at a held vehicle's claimants (the operator types at human speed)


class ClaimHold:
    """Holds a vehicle's first upload while another address claims its sysid. Its ports: the fleet's links,
    `record` (the JSON record saying so, once per hold) and the clock."""

    def __init__(self, fleet: FleetLinks, *, record: Callable[[Record], None], now: Callable[[], float]) -> None:
        self.fleet, self.record, self.now = fleet, record, now
        self.held: set[str] = set()  # the vehicles waiting for the operator now

    async def settled(self, v: str) -> None:
        """Return once no address other than vehicle `v`'s bound one claims its sysid unresolved."""
        said = False
        while (conflict := self.fleet.conflict(v)) is not None:
            if not said:
                said = True
                self.held.add(v)
                self.record(
                    PeerConflicted(
                        time=self.now(),
                        vehicle=v,
                        sysid=conflict.sysid,
                        bound=address_text(conflict.bound),
                        claimant=address_text(conflict.claimant),
                        detail=f"{conflict.describe()}; nothing is uploaded to {v} until the operator says which is "
                        f"{v}: 'accept {v}' ({address_text(conflict.claimant)}) or 'accept {v} "
                        f"{address_text(conflict.bound)}'",
                    )
                )
            await asyncio.sleep(POLL_S)
        self.held.discard(v)
