"""The mission's vehicles on their open links: which link and sysid a vehicle is, what its registry says of
it, and the addresses claiming a vehicle's sysid."""

from __future__ import annotations

from gcs.execution.records import PeerAccepted
from missions.model import Mission
from vehicles.link import Link
from vehicles.link.peers import PeerConflict
from vehicles.link.registry import VehicleState


class FleetLinks:
    """Vehicle name -> link, sysid and registry state; `links` (by URL) is filled in place as the run opens
    them (gcs.safety_link.FleetSafety holds the same dict)."""

    def __init__(self, mission: Mission) -> None:
        self.mission = mission
        self.links: dict[str, Link] = {}
        self.sysid = {n: v.sysid for n, v in mission.vehicles.items()}
        self.name_of = {(v.link, v.sysid): n for n, v in mission.vehicles.items()}

    def link(self, v: str) -> Link:
        return self.links[self.mission.vehicles[v].link]

    def state(self, v: str) -> VehicleState | None:
        return self.link(v).registry.get(self.sysid[v])

    def armed(self, v: str) -> bool:
        st = self.state(v)
        return st is not None and st.armed

    def conflicts(self) -> list[tuple[str, str]]:
        """(vehicle, what) for every vehicle another address claims: its frames are ignored until accepted."""
        return [
            (self.name_of.get((url, c.sysid), f"sysid {c.sysid}"), c.describe())
            for url, link in self.links.items()
            for c in link.peers.conflicts()
            if (url, c.sysid) in self.name_of
        ]

    def conflict(self, v: str) -> PeerConflict | None:
        """The other address claiming vehicle `v`'s sysid, unresolved (None: none, or its link is not open)."""
        link = self.links.get(self.mission.vehicles[v].link)
        if link is None:
            return None
        return next((c for c in link.peers.conflicts() if c.sysid == self.sysid[v]), None)

    def accept_peer(self, name: str, now: float, address: str | None = None) -> PeerAccepted:
        """The operator's word that vehicle `name` really is at the address now claiming its sysid (a
        reboot on a new UDP port), or at `address` (HOST:PORT: the bound one keeps it); KeyError for an unknown
        vehicle or a bad address, LinkError when no other address claims it."""
        if name not in self.mission.vehicles:
            raise KeyError(f"no vehicle {name!r}; the fleet is {', '.join(self.mission.vehicles)}")
        v = self.mission.vehicles[name]
        link = self.links.get(v.link)
        if link is None:
            raise KeyError(f"{name}'s link is not open")
        moved = link.peers.accept(v.sysid, _peer(address) if address is not None else None)
        return PeerAccepted(
            time=now,
            vehicle=name,
            sysid=v.sysid,
            detail="accepted by the operator",
            old=str(moved.old) if moved is not None else None,
            new=str(moved.new) if moved is not None else None,
        )


def _peer(address: str) -> tuple[str, int]:
    """HOST:PORT as the link's UDP peers are keyed; KeyError saying what is wrong otherwise."""
    host, _, port = address.rpartition(":")
    if not host or not port.isdigit() or not 0 < int(port) < 65536:
        raise KeyError(f"not an address: {address!r} (HOST:PORT, as 'conflicts' shows it)")
    return host, int(port)
