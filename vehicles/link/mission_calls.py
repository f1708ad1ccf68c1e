"""The mission calls of a link (`link.mission`): upload, partial write, download, verify, clear, each as the
vehicle's firmware takes it (its item 0, its numbering, what it refuses), and the calls that move through a
mission: start, pause, resume, set the current item."""

from __future__ import annotations

import asyncio
import re
from collections.abc import Callable, Sequence

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from vehicles.firmware import differences
from vehicles.items import MissionItem
from vehicles.link import commands as cmd
from vehicles.link import mission as proto
from vehicles.link.command_calls import CommandCalls
from vehicles.link.errors import CommandRejected, LinkError, MissionRejected, VerifyFailed
from vehicles.link.jump import Jump
from vehicles.link.operations import Operations, ProgressCallback
from vehicles.link.protocol import ProtocolTimeouts
from vehicles.link.waits import Vehicles

BOOT_WAIT = 30.0  # seconds a booting vehicle's mission store is waited for
_BOOT_RETRY = 0.5


def _store_not_up(result: str | None, said: str | None) -> bool:
    """ArduPilot's NO_SPACE while booting says "Only 0 items are supported"; a full store names its size.

    Nothing else is retried: a NO_SPACE without those words, or a DENIED, is the vehicle's answer.
    """
    m = re.search(r"only (\d+) items", said or "", re.IGNORECASE)
    return result == "MAV_MISSION_NO_SPACE" and m is not None and m.group(1) == "0"


class MissionCalls:
    """Missions on a link's vehicles. Its ports: the link's `operations` (which run the transfers), its
    `vehicles` (targets, firmware, waits), its `command` calls (mission start, pause, the current item by
    command), the protocol `timeouts` and the link's `clock`."""

    def __init__(
        self,
        *,
        operations: Operations,
        vehicles: Vehicles,
        command: CommandCalls,
        timeouts: ProtocolTimeouts,
        clock: Callable[[], float],
    ) -> None:
        self._ops, self._vehicles, self._command = operations, vehicles, command
        self._timeouts, self._clock = timeouts, clock

    async def upload(
        self,
        sysid: int,
        items: Sequence[MissionItem],
        *,
        progress: ProgressCallback | None = None,
        mission_type: int = mavlink.MAV_MISSION_TYPE_MISSION,
        boot_wait: float = BOOT_WAIT,
    ) -> proto.TransferStats:
        """Upload a whole mission (items numbered from 0), as the vehicle's firmware takes it.

        A vehicle that is still booting is waited for, and its NO_SPACE "Only 0 items are supported"
        (ArduPilot's answer until its mission store is up) retried for up to `boot_wait` seconds.
        """
        return await self._send_items(sysid, items, progress, mission_type, partial=False, boot_wait=boot_wait)

    async def write_partial(
        self,
        sysid: int,
        items: Sequence[MissionItem],
        *,
        progress: ProgressCallback | None = None,
        mission_type: int = mavlink.MAV_MISSION_TYPE_MISSION,
        boot_wait: float = BOOT_WAIT,
    ) -> proto.TransferStats:
        """Replace items first..last of the vehicle's mission (MISSION_WRITE_PARTIAL_LIST)."""
        return await self._send_items(sysid, items, progress, mission_type, partial=True, boot_wait=boot_wait)

    async def _send_items(
        self,
        sysid: int,
        items: Sequence[MissionItem],
        progress: ProgressCallback | None,
        mission_type: int,
        *,
        partial: bool,
        boot_wait: float,
    ) -> proto.TransferStats:
        give_up = self._clock() + boot_wait
        await self._vehicles.wait_ready(sysid, timeout=max(boot_wait, 0.1))
        fw = self._vehicles.firmware(sysid)
        if partial and not fw.partial_writes:
            raise LinkError(
                f"vehicle {sysid} ({fw.name}) takes no partial mission writes: upload it whole",
                origin="upload",
                sysid=sysid,
            )
        if mission_type == mavlink.MAV_MISSION_TYPE_MISSION:
            for it in items:
                why = fw.refusal(it) if it.seq >= fw.seq_offset else None
                if why is not None:
                    serves = f", serves {it.ref}" if it.ref else ""
                    raise MissionRejected(
                        f"vehicle {sysid} would refuse item {it.seq} ({it.command_name}"
                        f"{serves}): {why}; nothing was sent, it keeps its mission",
                        origin="upload",
                        sysid=sysid,
                        result="MAV_MISSION_UNSUPPORTED",
                    )
            items = _to_vehicle(items, fw.seq_offset)
        while True:
            fw = self._vehicles.firmware(sysid)
            op = self._mission_op(
                lambda t, fw=fw: proto.Upload(
                    items,
                    target=t,
                    timeouts=self._timeouts,
                    mission_type=mission_type,
                    partial=partial,
                    firmware=fw,
                ),
                sysid,
                "upload",
            )
            try:
                return await self._ops.run(sysid, op, progress=progress)
            except MissionRejected as e:
                if not _store_not_up(e.result, op.said) or self._clock() >= give_up:
                    raise
            await asyncio.sleep(_BOOT_RETRY)

    def _mission_op(self, build, sysid: int, origin: str):
        try:
            return build(self._vehicles.target(sysid))
        except ValueError as e:
            raise LinkError(f"vehicle {sysid}: cannot {origin}: {e}", origin=origin, sysid=sysid) from None

    async def download(
        self,
        sysid: int,
        *,
        progress: ProgressCallback | None = None,
        mission_type: int = mavlink.MAV_MISSION_TYPE_MISSION,
        expected: int | None = None,
    ) -> tuple[MissionItem, ...]:
        """Read the vehicle's mission back; BadReadBack for an item no MISSION_ITEM_INT carries, or more items
        than `expected` (those uploaded) or than READ_BACK_MOST."""
        op = proto.Download(
            target=self._vehicles.target(sysid), timeouts=self._timeouts, mission_type=mission_type, expected=expected
        )
        got = await self._ops.run(sysid, op, progress=progress)
        off = self._vehicles.firmware(sysid).seq_offset if mission_type == mavlink.MAV_MISSION_TYPE_MISSION else 0
        return tuple(it.with_seq(it.seq + off) for it in got) if off else got

    def mismatch(self, sysid: int, items: Sequence[MissionItem], got: Sequence[MissionItem]) -> str | None:
        """Why a read-back mission `got` is not `items` as the vehicle's firmware keeps them; None if it is."""
        fw = self._vehicles.firmware(sysid)
        items = _sent(items, fw.seq_offset)
        if len(got) != len(items):
            return f"vehicle {sysid} holds {len(got)} items, {len(items)} were uploaded"
        for want, have in zip(items, got, strict=True):
            if fw.home_at_item0 and want.seq == 0 and want.mission_type == mavlink.MAV_MISSION_TYPE_MISSION:
                continue  # the vehicle's home
            diff = differences(fw, want, have)
            if diff:
                return (
                    f"vehicle {sysid} item {want.seq} differs ({', '.join(diff)}): uploaded "
                    f"{want.command_name}, read back {have.command_name}"
                )
        return None

    async def verify(
        self, sysid: int, items: Sequence[MissionItem], *, progress: ProgressCallback | None = None
    ) -> tuple[MissionItem, ...]:
        """Download and compare with `items` as the vehicle's firmware keeps them; VerifyFailed on a difference.

        ArduPilot keeps its home in item 0, so item 0 is not compared there.
        """
        mission_type = items[0].mission_type if items else mavlink.MAV_MISSION_TYPE_MISSION
        sent = len(_sent(items, self._vehicles.firmware(sysid).seq_offset))
        got = await self.download(sysid, progress=progress, mission_type=mission_type, expected=sent)
        why = self.mismatch(sysid, items, got)
        if why is not None:
            raise VerifyFailed(why, origin="verify", sysid=sysid)
        return got

    async def clear(self, sysid: int, *, mission_type: int = mavlink.MAV_MISSION_TYPE_MISSION) -> None:
        """Delete the vehicle's mission (MISSION_CLEAR_ALL)."""
        op = proto.Clear(target=self._vehicles.target(sysid), timeouts=self._timeouts, mission_type=mission_type)
        await self._ops.run(sysid, op)

    async def set_current(self, sysid: int, seq: int) -> None:
        """Make `seq` (the plan's number) the current mission item, confirmed by MISSION_CURRENT."""
        state = self._vehicles.registry.get(sysid)
        fw = self._vehicles.firmware(sysid)
        op = cmd.SetCurrent(
            seq,
            target=self._vehicles.target(sysid),
            timeouts=self._timeouts,
            offset=fw.seq_offset,
            before=state.current_seq if state is not None else None,
            legacy=not fw.set_current_command,
        )
        await self._ops.run(sysid, op, lock="command")

    async def jump(self, sysid: int, seq: int) -> None:
        """Make `seq` (the plan's number) current, acknowledged: MAV_CMD_DO_SET_MISSION_CURRENT, falling back
        to MISSION_SET_CURRENT where that command is unsupported. Past a hold the next item is often a DO
        command (camera, relay) the autopilot runs at once, so MISSION_CURRENT may never show it. A firmware
        known to lack the command (PX4) is not asked it: each refusal would cost its `reason_wait`."""
        fw = self._vehicles.firmware(sysid)
        if not fw.set_current_command:
            await self.set_current(sysid, seq)
            return
        state = self._vehicles.registry.get(sysid)
        op = Jump(
            seq,
            target=self._vehicles.target(sysid),
            timeouts=self._timeouts,
            offset=fw.seq_offset,
            before=state.current_seq if state is not None else None,
            reason_wait=fw.reason_wait,
        )
        try:
            await self._ops.run(sysid, op, lock="command")  # a retry never rewinds a vehicle gone past seq
        except CommandRejected as e:
            if e.result != "MAV_RESULT_UNSUPPORTED":
                raise
            await self.set_current(sysid, seq)

    async def start(self, sysid: int, first: int = 0, last: int = 0) -> None:
        """MAV_CMD_MISSION_START (the vehicle must be armed, in AUTO for ArduPilot); first/last: the vehicle's numbers."""
        await self._command.send(sysid, mavlink.MAV_CMD_MISSION_START, first, last)

    async def pause(self, sysid: int) -> None:
        """Hold the vehicle where it is (MAV_CMD_DO_PAUSE_CONTINUE 0)."""
        await self._command.send(sysid, mavlink.MAV_CMD_DO_PAUSE_CONTINUE, 0)

    async def resume(self, sysid: int) -> None:
        """Continue the mission after a pause (MAV_CMD_DO_PAUSE_CONTINUE 1)."""
        await self._command.send(sysid, mavlink.MAV_CMD_DO_PAUSE_CONTINUE, 1)


def _sent(items: Sequence[MissionItem], offset: int) -> Sequence[MissionItem]:
    """The items of an upload the vehicle was sent: a mission's first `offset` are not (PX4: the plan's home)."""
    if items and items[0].mission_type == mavlink.MAV_MISSION_TYPE_MISSION and offset:
        return [it for it in items if it.seq >= offset]
    return items


def _to_vehicle(items: Sequence[MissionItem], offset: int) -> Sequence[MissionItem]:
    """The plan's items as a vehicle numbers them: the first `offset` not sent, the others moved down."""
    return [it.with_seq(it.seq - offset) for it in items if it.seq >= offset] if offset else items
