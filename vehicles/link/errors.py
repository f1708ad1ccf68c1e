"""The link's error tree: each error says which vehicle, which operation and the MAVLink result."""

from __future__ import annotations

from elaia.errors import ElaiaError


class LinkError(ElaiaError):
    """A MAVLink link or protocol operation failed; `result` is the MAVLink result name if any."""

    title = "link error"

    def __init__(self, message: str, *, origin: str = "", sysid: int | None = None, result: str | None = None) -> None:
        self.origin = origin  # the operation, e.g. "upload", "arm", "open udpin://..."
        self.sysid = sysid
        self.result = result
        super().__init__(message)


class BadLinkURL(LinkError):
    """A link URL that is not udpin://, udpout://, tcp:// or serial:// with a host and port."""

    title = "bad link URL"


class LinkClosed(LinkError):
    """The transport went away (socket closed, serial device gone)."""

    title = "link closed"


class VehicleNotFound(LinkError):
    """No heartbeat from the vehicle within the wait."""

    title = "vehicle not found"


class TransferTimeout(LinkError):
    """The vehicle stopped answering during a protocol exchange, after every retry."""

    title = "vehicle stopped answering"


class MissionRejected(LinkError):
    """The vehicle refused a mission operation with a MAV_MISSION_RESULT other than ACCEPTED."""

    title = "mission rejected"


class CommandRejected(LinkError):
    """The vehicle refused a command (MAV_RESULT) or a mode change; `reason` has its STATUSTEXT."""

    title = "command rejected"

    def __init__(self, message: str, *, reason: str | None = None, **kw) -> None:
        self.reason = reason
        super().__init__(message, **kw)


class VerifyFailed(LinkError):
    """The mission read back from the vehicle differs from the one uploaded."""

    title = "verify failed"


class BadReadBack(VerifyFailed):
    """The vehicle's read-back cannot be a mission: an item no MISSION_ITEM_INT carries (x = 1e38, NaN), or
    more items than were uploaded or than a read-back takes."""

    title = "bad read-back"


class SigningKeyError(LinkError):
    """The MAVLink 2 signing key could not be read or is malformed (the key itself is never shown)."""

    title = "signing key error"


class SigningRefused(LinkError):
    """Frames of a vehicle were refused by MAVLink 2 signing, or the vehicle refuses ours: the real reason
    behind a missing heartbeat or an operation that timed out. The message starts with what happened
    ("signature rejected: …", "unsigned frames …"), so that it reads the same wherever it is shown."""

    title = "MAVLink 2 signing"


class SignatureRejected(SigningRefused):
    """A vehicle's signed frames failed the check: another key, replays, or timestamps too old."""


class UnsignedFrames(SigningRefused):
    """Unsigned frames where signing is on: the vehicle sends them to our signed link, or it signs and
    refuses the unsigned ones of a GCS without a key."""
