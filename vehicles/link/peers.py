"""Who may speak for a vehicle on a link: each vehicle's bound address, the other addresses claiming its
sysid, and why signing keeps a vehicle from us. A mixin of `Link` (state made in `Link.__init__`)."""

from __future__ import annotations

import logging
from collections.abc import Hashable
from dataclasses import dataclass

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from vehicles.link.errors import LinkError, SignatureRejected, SigningRefused, UnsignedFrames
from vehicles.link.signing import Rejection

REBIND_QUIET = 3.0  # seconds a vehicle's bound address must be silent before a signed heartbeat moves it
CONFLICT_REPORT_EVERY = 10.0  # seconds between two reports of new addresses claiming one vehicle (a flood of
# new source ports must not become a flood of warnings)
log = logging.getLogger("vehicles.link")


@dataclass(frozen=True, kw_only=True)
class PeerConflict:
    """Another address claims a vehicle's sysid: its frames are ignored (the vehicle keeps `bound`)
    until the operator accepts it (`Link.accept_peer`), or, on a signed link, until a signed heartbeat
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
            f"vehicle {self.sysid}: {_addr(self.claimant)}{others} claims its sysid; the vehicle is bound "
            f"to {_addr(self.bound)}: {self.frames} frame(s) ignored, no reply goes there"
        )


@dataclass(frozen=True, kw_only=True)
class PeerMoved:
    """A vehicle's bound address changed (the operator accepted it, or a signed heartbeat moved it)."""

    sysid: int
    old: Hashable
    new: Hashable
    time: float
    why: str


def _addr(peer: Hashable) -> str:
    return f"{peer[0]}:{peer[1]}" if isinstance(peer, tuple) and len(peer) == 2 else str(peer)


@dataclass(kw_only=True)
class _Claim:
    claimant: Hashable
    first: float
    frames: int = 0
    addresses: int = 1
    reported: float = float("-inf")


class PeerTrust:
    """Peer binding and signing reports of a `Link`."""

    def bound_peers(self) -> dict[int, Hashable]:
        """Each vehicle's bound address by sysid."""
        return dict(self._peer_of)

    def conflicts(self) -> tuple[PeerConflict, ...]:
        """The other addresses claiming a bound vehicle's sysid (the last one per sysid)."""
        return tuple(self._conflict(s, c) for s, c in sorted(self._claims.items()))

    def _conflict(self, sysid: int, claim: _Claim) -> PeerConflict:
        return PeerConflict(
            sysid=sysid,
            bound=self._peer_of[sysid],
            claimant=claim.claimant,
            time=claim.first,
            frames=claim.frames,
            addresses=claim.addresses,
        )

    def accept_peer(self, sysid: int, peer: Hashable | None = None) -> PeerMoved | None:
        """The operator's decision: vehicle `sysid` is now at `peer` (default: the address claiming it)."""
        claim = self._claims.get(sysid)
        if peer is None:
            if claim is None:
                raise LinkError(f"no other address claims vehicle {sysid}", origin="accept_peer", sysid=sysid)
            peer = claim.claimant
        return self._bind(sysid, peer, self.now(), why="accepted by the operator")

    def _bind(self, sysid: int, peer: Hashable, now: float, why: str = "") -> PeerMoved | None:
        old = self._peer_of.get(sysid)
        self._peer_of[sysid] = peer
        self._addresses = tuple(dict.fromkeys(self._peer_of.values()))
        self._heard_at[sysid] = now
        self._claims.pop(sysid, None)
        if old is None or old == peer:
            return None
        moved = PeerMoved(sysid=sysid, old=old, new=peer, time=now, why=why)
        log.warning("vehicle %d moved from %s to %s (%s)", sysid, _addr(old), _addr(peer), why)
        if self._subscribers:
            self._publish(moved)
        return moved

    def _claimed(self, msg, sysid: int, peer: Hashable, now: float) -> bool:
        """A frame of a bound vehicle from another address: True if it moves the vehicle there."""
        quiet = now - self._heard_at.get(sysid, now)
        if msg._signed and quiet >= REBIND_QUIET and msg.get_type() == "HEARTBEAT" and msg.type != mavlink.MAV_TYPE_GCS:
            # Only a key holder can sign, and the shared stream table refuses replays from any address:
            # this is the vehicle itself, back from a reboot on a new source port.
            self._bind(
                sysid, peer, now, why=f"a signed heartbeat; {_addr(self._peer_of[sysid])} silent for {quiet:.1f} s"
            )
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
            if self._subscribers:
                self._publish(conflict)
        return False

    def signing_problem(self, sysid: int, *, since: int = 0) -> SigningRefused | None:
        """Why signing keeps vehicle `sysid` from us, if it does: its frames refused (more than `since` of
        them), or it signs and this link has no key (it then ignores our unsigned frames)."""
        rejected = self.signing.rejections(sysid)
        total = sum(c.frames for c in rejected.values())
        if total > since:
            why, count = max(rejected.items(), key=lambda kv: kv[1].frames)
            frm = f" from {_addr(count.peer)}" if count.peer is not None else ""
            if why is Rejection.UNSIGNED:
                return UnsignedFrames(
                    f"unsigned frames from vehicle {sysid} on a signed link: {count.frames} refused{frm} (this "
                    f"GCS signs with its key; the vehicle has none, or signing is off on it)",
                    origin="signing",
                    sysid=sysid,
                )
            if why is Rejection.BAD_SIGNATURE:
                what = "failed the MAVLink 2 signature check (is the signing key the vehicle's?)"
            elif why is Rejection.REPLAY:
                what = "were replays (no newer than the last frame of their stream, from any address)"
            else:
                what = (
                    "were a new stream more than a minute behind our clock (replays, or a vehicle whose "
                    "clock is behind)"
                )
            return SignatureRejected(
                f"signature rejected: {count.frames} frame(s) of vehicle {sysid}{frm} {what}",
                origin="signing",
                sysid=sysid,
            )
        if not self.signed and sysid in self.signing.signed_sysids:
            return UnsignedFrames(
                f"unsigned frames to a signed vehicle: vehicle {sysid} signs its frames (MAVLink 2 signing) and "
                "this GCS has no key, so it ignores ours; give --signing-key FILE or set ELAIA_SIGNING_KEY",
                origin="signing",
                sysid=sysid,
            )
        return None

    def _refused_total(self, sysid: int) -> int:
        return sum(c.frames for c in self.signing.rejections(sysid).values())
