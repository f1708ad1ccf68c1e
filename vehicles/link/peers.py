"""Who may speak for a vehicle on a link: each vehicle's bound address and the other addresses claiming its
sysid (`link.peers`)."""

from __future__ import annotations

import logging
from collections.abc import Callable, Collection, Hashable
from dataclasses import dataclass
from typing import Any

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from vehicles.link.errors import LinkError

REBIND_QUIET = 3.0  # seconds a vehicle's bound address must be silent before a signed heartbeat moves it
CONFLICT_REPORT_EVERY = 10.0  # seconds between two reports of new addresses claiming one vehicle (a flood of
# new source ports must not become a flood of warnings)
STRANGERS_KEPT = 16  # sysids not served that are remembered (sysid, first address, frames): a bounded table
REFUSED_KEPT = 16  # addresses per sysid the operator said are not the vehicle
log = logging.getLogger("vehicles.link")


@dataclass(kw_only=True)
class Stranger:
    """A sysid the link does not serve (the mission does not name it, the operator did not accept it): its
    frames are dropped before the registry, and nothing is sent to it."""

    sysid: int
    address: Hashable  # the first address heard with it
    first: float
    frames: int = 0


@dataclass(frozen=True, kw_only=True)
class PeerConflict:
    """Another address claims a vehicle's sysid: its frames are ignored (the vehicle keeps `bound`)
    until the operator accepts it (`link.peers.accept`), or, on a signed link, until a signed heartbeat
    comes from it after `bound` has been silent for REBIND_QUIET seconds."""

    sysid: int
    bound: Hashable
    claimant: Hashable  # the last address heard claiming it
    time: float  # when an address other than `bound` was first heard claiming it
    frames: int  # frames ignored so far, from every such address
    addresses: int = 1  # how many such addresses were heard (in a row of changes: at most this many)

    def describe(self) -> str:
        others = f" (and {self.addresses - 1} other address(es) before it)" if self.addresses > 1 else ""
        return (
            f"vehicle {self.sysid}: {address_text(self.claimant)}{others} claims its sysid; the vehicle is bound "
            f"to {address_text(self.bound)}: {self.frames} frame(s) ignored, no reply goes there"
        )


@dataclass(frozen=True, kw_only=True)
class PeerMoved:
    """A vehicle's bound address changed (the operator accepted it, or a signed heartbeat moved it)."""

    sysid: int
    old: Hashable
    new: Hashable
    time: float
    why: str


def address_text(peer: Hashable) -> str:
    """host:port for a UDP/TCP address, the address as it is otherwise (a serial port's one peer)."""
    return f"{peer[0]}:{peer[1]}" if isinstance(peer, tuple) and len(peer) == 2 else str(peer)


@dataclass(kw_only=True)
class _Claim:
    claimant: Hashable
    first: float
    frames: int = 0
    addresses: int = 1
    reported: float = float("-inf")


class Peers:
    """Each vehicle's bound address, learnt from its first heartbeat (or the one peer of udpout/tcp/serial);
    frames claiming its sysid from elsewhere are ignored and reported. Its ports: the link's `clock` and
    `publish` (subscribers hear of conflicts and moves)."""

    def __init__(
        self, *, clock: Callable[[], float], publish: Callable[[Any], None], serve: Collection[int] | None = None
    ) -> None:
        """`serve`: the sysids this link speaks to (the mission's); None serves every sysid that heartbeats."""
        self._clock, self._publish = clock, publish
        self.serving: set[int] | None = set(serve) if serve is not None else None
        self._strangers: dict[int, Stranger] = {}  # at most STRANGERS_KEPT
        self.strangers_dropped = 0  # frames of sysids not served, in all (those past the table's bound too)
        self._refused: dict[int, set[Hashable]] = {}  # sysid -> addresses the operator said are not it
        self._peer_of: dict[int, Hashable] = {}
        self.addresses: tuple[Hashable, ...] = ()  # the bound addresses, each once: where broadcasts go
        self._heard_at: dict[int, float] = {}  # sysid -> when its bound address last sent a valid frame
        self._claims: dict[int, _Claim] = {}  # sysid -> the last other address claiming it (at most 256)

    def bound(self) -> dict[int, Hashable]:
        """Each vehicle's bound address by sysid."""
        return dict(self._peer_of)

    def address(self, sysid: int) -> Hashable | None:
        """Where vehicle `sysid` is bound (None: not yet)."""
        return self._peer_of.get(sysid)

    def conflicts(self) -> tuple[PeerConflict, ...]:
        """The other addresses claiming a bound vehicle's sysid (the last one per sysid)."""
        return tuple(self._conflict(s, c) for s, c in sorted(self._claims.items()))

    def strangers(self) -> tuple[Stranger, ...]:
        """The sysids heard that this link does not serve (at most STRANGERS_KEPT of them)."""
        return tuple(self._strangers[s] for s in sorted(self._strangers))

    def accept(self, sysid: int, peer: Hashable | None = None) -> PeerMoved | None:
        """The operator's decision: vehicle `sysid` is at `peer` (default: the address claiming it; the bound
        address keeps it). The other addresses heard for it stay ignored, and no longer make a conflict. A
        sysid not served is served from now on (its next heartbeat binds it)."""
        if self.serving is not None and sysid not in self.serving:
            self.serving.add(sysid)
            self._strangers.pop(sysid, None)
            log.warning("vehicle %d: served from now on (accepted by the operator)", sysid)
            return None
        claim = self._claims.get(sysid)
        if peer is None:
            if claim is None:
                raise LinkError(f"no other address claims vehicle {sysid}", origin="accept_peer", sysid=sysid)
            peer = claim.claimant
        others = {self._peer_of.get(sysid), claim.claimant if claim is not None else None} - {None, peer}
        refused = self._refused.setdefault(sysid, set())
        refused.discard(peer)
        if len(refused) + len(others) <= REFUSED_KEPT:
            refused.update(others)
        return self._bind(sysid, peer, self._clock(), why="accepted by the operator")

    def admit(self, msg, sysid: int, peer: Hashable, now: float) -> bool:
        """Whether a frame claiming `sysid` from `peer` speaks for that vehicle; a vehicle's first heartbeat
        binds it there. Frames of a sysid not bound yet are admitted (telemetry before the heartbeat); those of
        a sysid not served are not."""
        if self.serving is not None and sysid not in self.serving:
            return self._stranger(sysid, peer, now)
        bound = self._peer_of.get(sysid)
        if bound == peer:
            self._heard_at[sysid] = now
        elif bound is not None:
            return self._claimed(msg, sysid, peer, now)
        elif msg.get_type() == "HEARTBEAT" and msg.type != mavlink.MAV_TYPE_GCS:
            self._bind(sysid, peer, now)
        return True

    def _conflict(self, sysid: int, claim: _Claim) -> PeerConflict:
        return PeerConflict(
            sysid=sysid,
            bound=self._peer_of[sysid],
            claimant=claim.claimant,
            time=claim.first,
            frames=claim.frames,
            addresses=claim.addresses,
        )

    def _bind(self, sysid: int, peer: Hashable, now: float, why: str = "") -> PeerMoved | None:
        old = self._peer_of.get(sysid)
        self._peer_of[sysid] = peer
        self.addresses = tuple(dict.fromkeys(self._peer_of.values()))
        self._heard_at[sysid] = now
        self._claims.pop(sysid, None)
        if old is None or old == peer:
            return None
        moved = PeerMoved(sysid=sysid, old=old, new=peer, time=now, why=why)
        log.warning("vehicle %d moved from %s to %s (%s)", sysid, address_text(old), address_text(peer), why)
        self._publish(moved)
        return moved

    def _stranger(self, sysid: int, peer: Hashable, now: float) -> bool:
        """A frame of a sysid not served: counted (in a bounded table), one warning per link, never admitted."""
        self.strangers_dropped += 1
        known = self._strangers.get(sysid)
        if known is not None:
            known.frames += 1
        elif len(self._strangers) < STRANGERS_KEPT:
            self._strangers[sysid] = Stranger(sysid=sysid, address=peer, first=now, frames=1)
            if len(self._strangers) == 1:
                log.warning(
                    "sysid %d from %s is not a vehicle of the mission: ignored, nothing sent to it (and to any "
                    "other sysid not served: 'accept' serves one)",
                    sysid,
                    address_text(peer),
                )
        return False

    def _claimed(self, msg, sysid: int, peer: Hashable, now: float) -> bool:
        """A frame of a bound vehicle from another address: True if it moves the vehicle there."""
        if peer in self._refused.get(sysid, ()):
            return False  # the operator said it is not the vehicle: ignored, no new conflict
        quiet = now - self._heard_at.get(sysid, now)
        if msg._signed and quiet >= REBIND_QUIET and msg.get_type() == "HEARTBEAT" and msg.type != mavlink.MAV_TYPE_GCS:
            # Only a key holder can sign, and the shared stream table refuses replays from any address:
            # this is the vehicle itself, back from a reboot on a new source port.
            old = address_text(self._peer_of[sysid])
            self._bind(sysid, peer, now, why=f"a signed heartbeat; {old} silent for {quiet:.1f} s")
            return True
        claim = self._claims.get(sysid)
        if claim is None:
            claim = self._claims[sysid] = _Claim(claimant=peer, first=now)
            new_address = True
        else:
            new_address = claim.claimant != peer
            if new_address:
                claim.claimant, claim.addresses = peer, claim.addresses + 1
        claim.frames += 1
        if new_address and now - claim.reported >= CONFLICT_REPORT_EVERY:
            # a new address is reported at once, the next ones at most every CONFLICT_REPORT_EVERY seconds
            claim.reported = now
            conflict = self._conflict(sysid, claim)
            log.warning("%s", conflict.describe())
            self._publish(conflict)
        return False
