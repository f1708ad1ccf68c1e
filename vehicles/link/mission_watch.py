"""Missions changed by another ground station, seen in the traffic forwarded to and from it (sans-IO).

Fed the messages that GCS sends and the vehicles' messages to it, it says when a vehicle's mission was
written, cleared or moved on by it: the mission on board is then not the one this GCS uploaded."""

from __future__ import annotations

from dataclasses import dataclass

from pymavlink.dialects.v20 import ardupilotmega as mavlink

_MISSION = mavlink.MAV_MISSION_TYPE_MISSION
_CURRENT_COMMANDS = (mavlink.MAV_CMD_DO_SET_MISSION_CURRENT, mavlink.MAV_CMD_MISSION_START)


@dataclass(frozen=True, kw_only=True)
class MissionChanged:
    """Vehicle `sysid`'s mission touched by the GCS `by` (its sysid): `what` it did, `written` when the
    vehicle accepted a new list (its MISSION_ACK)."""

    sysid: int
    by: int
    what: str
    written: bool = False


class MissionWatch:
    """The uploads in progress from the other GCS, by (vehicle, GCS), until the vehicle's MISSION_ACK."""

    def __init__(self) -> None:
        self._writing: dict[tuple[int, int], int] = {}  # (vehicle, gcs) -> items announced by MISSION_COUNT

    def from_other(self, msg) -> list[MissionChanged]:
        """A message the other GCS sent toward a vehicle."""
        kind = msg.get_type()
        vehicle, by = getattr(msg, "target_system", 0), msg.get_srcSystem()
        if not vehicle or getattr(msg, "mission_type", _MISSION) != _MISSION:
            return []
        if kind == "MISSION_COUNT":
            self._writing[(vehicle, by)] = msg.count
            return [MissionChanged(sysid=vehicle, by=by, what=f"MISSION_COUNT {msg.count}: an upload begun")]
        if kind == "MISSION_WRITE_PARTIAL_LIST":
            self._writing[(vehicle, by)] = msg.end_index - msg.start_index + 1
            return [
                MissionChanged(
                    sysid=vehicle, by=by, what=f"MISSION_WRITE_PARTIAL_LIST {msg.start_index}..{msg.end_index}"
                )
            ]
        if kind in ("MISSION_ITEM_INT", "MISSION_ITEM") and (vehicle, by) not in self._writing:
            # an item outside an upload: ArduPilot's guided "go to" (current 2) or a write of one item
            return [MissionChanged(sysid=vehicle, by=by, what=f"{kind} {msg.seq} outside an upload")]
        if kind == "MISSION_CLEAR_ALL":
            return [MissionChanged(sysid=vehicle, by=by, what="MISSION_CLEAR_ALL", written=True)]
        if kind == "MISSION_SET_CURRENT":
            return [MissionChanged(sysid=vehicle, by=by, what=f"MISSION_SET_CURRENT {msg.seq}")]
        if kind == "COMMAND_LONG" and msg.command in _CURRENT_COMMANDS:
            name = mavlink.enums["MAV_CMD"][msg.command].name
            return [MissionChanged(sysid=vehicle, by=by, what=f"{name} (param1 {msg.param1:g})")]
        return []

    def from_vehicle(self, msg) -> list[MissionChanged]:
        """A message of a vehicle (only a MISSION_ACK to the other GCS's upload matters)."""
        if msg.get_type() != "MISSION_ACK" or getattr(msg, "mission_type", _MISSION) != _MISSION:
            return []
        key = (msg.get_srcSystem(), msg.target_system)
        count = self._writing.pop(key, None)
        if count is None:
            return []
        if msg.type != mavlink.MAV_MISSION_ACCEPTED:
            return []  # refused: the mission on board is what it was
        return [
            MissionChanged(sysid=key[0], by=key[1], what=f"{count} items written (MISSION_ACK accepted)", written=True)
        ]
