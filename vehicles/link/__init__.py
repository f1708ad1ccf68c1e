"""The MAVLink link: transports, codec, vehicle registry and the sans-IO mission and command protocols."""

from vehicles.link.errors import (
    BadLinkURL,
    BadReadBack,
    CommandRejected,
    LinkClosed,
    LinkError,
    MissionRejected,
    SignatureRejected,
    SigningKeyError,
    SigningRefused,
    TransferTimeout,
    UnsignedFrames,
    VehicleNotFound,
    VerifyFailed,
)
from vehicles.link.events import OperationEvent, Received
from vehicles.link.link import Link, open_link
from vehicles.link.mission import TransferStats
from vehicles.link.peers import PeerConflict, PeerMoved
from vehicles.link.protocol import Done, Failed, Progress, ProtocolTimeouts, Target
from vehicles.link.registry import VehicleState
from vehicles.link.signing import SigningKey, SigningState, load_signing_key

__all__ = [
    "BadLinkURL",
    "BadReadBack",
    "CommandRejected",
    "Done",
    "Failed",
    "Link",
    "LinkClosed",
    "LinkError",
    "MissionRejected",
    "OperationEvent",
    "PeerConflict",
    "PeerMoved",
    "Progress",
    "ProtocolTimeouts",
    "Received",
    "SignatureRejected",
    "SigningKey",
    "SigningKeyError",
    "SigningRefused",
    "SigningState",
    "Target",
    "TransferStats",
    "TransferTimeout",
    "UnsignedFrames",
    "VehicleNotFound",
    "VehicleState",
    "VerifyFailed",
    "load_signing_key",
    "open_link",
]
