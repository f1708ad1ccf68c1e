"""Why signing keeps a vehicle from us, in the operator's words: read from a link's signing state."""

from __future__ import annotations

from vehicles.link.errors import SignatureRejected, SigningRefused, UnsignedFrames
from vehicles.link.peers import address_text
from vehicles.link.signing import Rejection, SigningState


def refused_frames(signing: SigningState, sysid: int) -> int:
    """How many frames of vehicle `sysid` signing has refused so far."""
    return sum(c.frames for c in signing.rejections(sysid).values())


def signing_problem(signing: SigningState, sysid: int, *, since: int = 0) -> SigningRefused | None:
    """Why signing keeps vehicle `sysid` from us, if it does: its frames refused (more than `since` of them),
    or it signs and this link has no key (it then ignores our unsigned frames)."""
    rejected = signing.rejections(sysid)
    total = sum(c.frames for c in rejected.values())
    if total > since:
        why, count = max(rejected.items(), key=lambda kv: kv[1].frames)
        frm = f" from {address_text(count.peer)}" if count.peer is not None else ""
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
        elif why is Rejection.AHEAD:
            what = "were stamped more than a minute ahead of our clock (refused, not followed)"
        else:
            what = "were a new stream more than a minute behind our clock (replays, or a vehicle whose clock is behind)"
        return SignatureRejected(
            f"signature rejected: {count.frames} frame(s) of vehicle {sysid}{frm} {what}",
            origin="signing",
            sysid=sysid,
        )
    if not signing.enabled and sysid in signing.signed_sysids:
        return UnsignedFrames(
            f"unsigned frames to a signed vehicle: vehicle {sysid} signs its frames (MAVLink 2 signing) and "
            "this GCS has no key, so it ignores ours; give --signing-key FILE or set ELAIA_SIGNING_KEY",
            origin="signing",
            sysid=sysid,
        )
    return None
