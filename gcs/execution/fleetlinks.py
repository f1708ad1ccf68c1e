"""The mission's vehicles on their open links: which link and sysid a vehicle is, what its registry says of
it, and the addresses claiming a vehicle's sysid."""

from __future__ import annotations

from gcs.execution.records import PeerAccepted
from missions.model import Mission
from vehicles.link import Link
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

    def accept_peer(self, name: str, now: float) -> PeerAccepted:
        """The operator's word that vehicle `name` really is at the address now claiming its sysid (a
        reboot on a new UDP port); KeyError for an unknown vehicle, LinkError when no other address claims it."""
        if name not in self.mission.vehicles:
            raise KeyError(f"no vehicle {name!r}; the fleet is {', '.join(self.mission.vehicles)}")
        v = self.mission.vehicles[name]
        link = self.links.get(v.link)
        if link is None:
            raise KeyError(f"{name}'s link is not open")
        moved = link.peers.accept(v.sysid)
        return PeerAccepted(
            time=now,
            vehicle=name,
            sysid=v.sysid,
            detail="accepted by the operator",
            old=str(moved.old) if moved is not None else None,
            new=str(moved.new) if moved is not None else None,
        )
