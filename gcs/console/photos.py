"""Where a vehicle's camera took a photo, from the frame that reports it (no I/O, no Textual here)."""

from __future__ import annotations

from typing import Any

from missions.model import Origin
from vehicles.geo import to_local
from vehicles.link.registry import VehicleState

PHOTO_FRAMES = frozenset({"CAMERA_FEEDBACK", "CAMERA_TRIGGER"})


def photo_spot(msg: Any, origin: Origin, vehicle: VehicleState | None) -> tuple[float, float] | None:
    """E/N metres of the photo a frame reports: CAMERA_FEEDBACK says where (ArduPilot); CAMERA_TRIGGER (PX4)
    says only when, so the vehicle's position as last heard stands for it. None: not a photo, or nowhere."""
    kind = msg.get_type()
    if kind == "CAMERA_FEEDBACK":
        if msg.lat == 0 and msg.lng == 0:  # taken before the vehicle had a position
            return None
        return to_local(origin.lat, origin.lon, msg.lat / 1e7, msg.lng / 1e7)
    if kind == "CAMERA_TRIGGER" and vehicle is not None:
        p = vehicle.position
        if p is not None and p.fixed:
            return to_local(origin.lat, origin.lon, p.lat, p.lon)
    return None
