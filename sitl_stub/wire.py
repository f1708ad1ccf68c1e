"""Numbers as they may go into MAVLink fields: finite, in range, a valid position."""

from __future__ import annotations

import math

from pymavlink.dialects.v20 import ardupilotmega as mavlink

Out = tuple[int, mavlink.MAVLink_message]  # (component id, message): what a vehicle sends


def finite(x: float) -> float:
    """x, or 0 for NaN and the infinities."""
    return x if math.isfinite(x) else 0.0


def clamp_int(x: float, bits: int = 32) -> int:
    """Round and clamp to a signed field, so odd input can never break packing."""
    hi = (1 << (bits - 1)) - 1
    return max(-hi - 1, min(hi, round(finite(x))))


def valid_latlon(lat: float, lon: float) -> bool:
    """A latitude and longitude on the globe, and not the (0, 0) that means "unset"."""
    return -90.0 <= lat <= 90.0 and -180.0 <= lon <= 180.0 and (lat, lon) != (0.0, 0.0)
