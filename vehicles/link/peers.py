"""Who may speak for a vehicle on a link: each vehicle's bound address and the other addresses claiming its
sysid (`link.peers`)."""

from __future__ import annotations

import logging
from collections.abc import Callable, Hashable
from dataclasses import dataclass
from typing import Any

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from vehicles.link.errors import LinkError

REBIND_QUIET = 3.0  # seconds a vehicle's bound address must be silent before a signed heartbeat moves it
CONFLICT_REPORT_EVERY = 10.0  # seconds between two reports of new addresses claiming one vehicle (a flood of
# new source ports must not become a flood of warnings)
log = logging.getLogger("vehicles.link")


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

    def __init__(self, *, clock: Callable[[], float], publish: Callable[[Any], None]) -> None:
        self._clock, self._publish = clock, publish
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

    def accept(self, sysid: int, peer: Hashable | None = None) -> PeerMoved | None:
        """The operator's decision: vehicle `sysid` is now at `peer` (default: the address claiming it)."""
        claim = self._claims.get(sysid)
        if peer is None:
            if claim is None:
                raise LinkError(f"no other address claims vehicle {sysid}", origin="accept_peer", sysid=sysid)
            peer = claim.claimant
        return self._bind(sysid, peer, self._clock(), why="accepted by the operator")

    def admit(self, msg, sysid: int, peer: Hashable, now: float) -> bool:
        """Whether a frame claiming `sysid` from `peer` speaks for that vehicle; a vehicle's first heartbeat
        binds it there. Frames of a sysid not bound yet are admitted (telemetry before the heartbeat)."""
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

    def _claimed(self, msg, sysid: int, peer: Hashable, now: float) -> bool:
        """A frame of a bound vehicle from another address: True if it moves the vehicle there."""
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
