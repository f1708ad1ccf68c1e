"""What a vehicle says: STATUSTEXTs, kept for snapshots, and the mission narration only ArduPilot gives."""

from __future__ import annotations

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from sitl_stub.wire import Out


def statustext(severity: int, text: str) -> mavlink.MAVLink_message:
    """A STATUSTEXT, cut to the field's 50 bytes."""
    return mavlink.MAVLink_statustext_message(severity, text.encode()[:50], 0, 0)


class Voice:
    """The autopilot's STATUSTEXTs: every text said is kept (`said`), in order."""

    def __init__(self, *, narrates: bool) -> None:
        self.narrates = narrates  # the firmware says how the mission goes ("Mission: 3 WP", "Reached command #3")
        self.said: list[str] = []

    def text(self, severity: int, text: str) -> Out:
        """A STATUSTEXT from the autopilot."""
        self.said.append(text)
        return (1, statustext(severity, text))

    def narrate(self, out: list[Out], severity: int, text: str) -> None:
        """Say how the mission goes, in ArduPilot's words (texts no other firmware was measured saying)."""
        if self.narrates:
            out.append(self.text(severity, text))
