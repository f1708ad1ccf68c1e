"""What the console and `gcs run`'s stdin call on a running Runner: pause, resume, abort, outcome, peers."""

from __future__ import annotations

from gcs.execution.records import PeerAccepted
from gcs.execution.signals import Outcome


class Operating:
    """Mixed into Runner: the operator's calls while it runs."""

    def pause(self, who: str | list[str] | None = None) -> None:
        self._dispatch(self.controller.pause(who, self.now()))

    def resume(self, who: str | list[str] | None = None) -> None:
        self._dispatch(self.controller.resume(who, self.now()))

    def conflicts(self) -> list[tuple[str, str]]:
        """(vehicle, what) for every vehicle another address claims: its frames are ignored until accepted."""
        by_sysid = {(v.link, v.sysid): name for name, v in self.mission.vehicles.items()}
        return [
            (by_sysid.get((url, c.sysid), f"sysid {c.sysid}"), c.describe())
            for url, link in self.links.items()
            for c in link.peers.conflicts()
            if (url, c.sysid) in by_sysid
        ]

    def accept_peer(self, name: str) -> str:
        """The operator's word that vehicle `name` really is at the address now claiming its sysid (a
        reboot on a new UDP port); KeyError for an unknown vehicle, LinkError when no other address claims it."""
        if name not in self.mission.vehicles:
            raise KeyError(f"no vehicle {name!r}; the fleet is {', '.join(self.mission.vehicles)}")
        v = self.mission.vehicles[name]
        link = self.links.get(v.link)
        if link is None:
            raise KeyError(f"{name}'s link is not open")
        moved = link.peers.accept(v.sysid)
        rec = PeerAccepted(
            time=self.now(),
            vehicle=name,
            sysid=v.sysid,
            detail="accepted by the operator",
            old=str(moved.old) if moved is not None else None,
            new=str(moved.new) if moved is not None else None,
        )
        self.emit(rec)
        return f"{name} (sysid {v.sysid}) is now heard at {rec.new or 'the address claiming it'}"

    def outcome(self, event: str) -> None:
        """The operator reports a predicted event's outcome."""
        self._dispatch(self.controller.observe(Outcome(event=event), self.now()))

    def abort(self, who: str | list[str] | None = None, how: str | None = None) -> None:
        self._dispatch(self.controller.abort(who, self.now(), how))
