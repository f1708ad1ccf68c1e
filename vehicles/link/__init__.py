"""The MAVLink link: transports, codec, vehicle registry and the sans-IO mission and command protocols."""

from vehicles.link.errors import (
    BadLinkURL,
    CommandRejected,
    LinkClosed,
    LinkError,
    MissionRejected,
    SigningKeyError,
    TransferTimeout,
    VehicleNotFound,
    VerifyFailed,
)
from vehicles.link.link import Link, OperationEvent, Received, open_link
from vehicles.link.mission import TransferStats
from vehicles.link.protocol import Done, Failed, Progress, ProtocolTimeouts, Target
from vehicles.link.registry import VehicleState
from vehicles.link.signing import SigningKey, load_signing_key

__all__ = [
    "BadLinkURL", "CommandRejected", "Done", "Failed", "Link", "LinkClosed", "LinkError",
    "MissionRejected", "OperationEvent", "Progress", "ProtocolTimeouts", "Received", "SigningKey",
    "SigningKeyError", "Target", "TransferStats", "TransferTimeout", "VehicleNotFound", "VehicleState",
    "VerifyFailed", "load_signing_key", "open_link",
]
