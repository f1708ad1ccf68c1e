"""The same MAVLink exchange against real PX4 SITL (SIH quad, instance 0) and a stub copter in PX4 mode,
results compared, one check per way PX4 differs from ArduPilot: the heartbeat, custom_mode on a mode
change, item 0 (no home), frames and params read back, the partial write it ignores, the set-current
command it has not, the servo and relay it refuses, MISSION_START (it arms) and its words for a refusal.
Both are reached over UDP as PX4's GCS link is (it sends to 127.0.0.1:14550), by the ArduPilot comparison's
small client; PX4 is booted once, the stub at real time."""

from __future__ import annotations

import asyncio
import contextlib
import time

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from gcs.px4_sitl import Px4Fleet, Px4Vehicle
from sitl_stub import StubFleet, VehicleSpec
from sitl_stub.kinematics import offset
from tests.sitl.conftest import in_netns
from tests.sitl.px4_missions import SIH_HOME
from tests.sitl.test_stub_matches_ardupilot import BOOTING, Gcs, wp

M = mavlink
PX4_PORT, STUB_PORT = 14550, 14551
STREAMED = ("GLOBAL_POSITION_INT", "SYS_STATUS", "MISSION_CURRENT", "GPS_RAW_INT", "EXTENDED_SYS_STATE")
# PX4's words for refusals and the mission (not its estimator's and logger's news meanwhile)
SAID = ("Switching", "IGN", "Mission", "REJ", "WPM", "Unable", "Arming denied", "Preflight")

pytestmark = pytest.mark.timeout(150)


class UdpGcs(Gcs, asyncio.DatagramProtocol):
    """The same client over UDP: listens on a port and answers the address the vehicle sends from."""

    def __init__(self, sysid: int) -> None:
        super().__init__(sysid)
        self._peer: tuple[str, int] | None = None
        self._transport: asyncio.DatagramTransport | None = None

    async def listen(self, port: int) -> None:
        loop = asyncio.get_running_loop()
        self._transport, _ = await loop.create_datagram_endpoint(lambda: self, local_addr=("127.0.0.1", port))
        self._tasks = [asyncio.create_task(self._beat())]

    def datagram_received(self, data: bytes, addr: tuple) -> None:
        for m in self._parser.parse_buffer(data) or []:
            if m.get_type() != "BAD_DATA" and m.get_srcSystem() == self.sysid:
                self._peer = self._peer or addr
                self.received.append(m)
        self._arrived.set()

    def send(self, msg: mavlink.MAVLink_message) -> None:
        if self._peer is not None and self._transport is not None:
            self._transport.sendto(self._enc.encode(msg), self._peer)

    async def px4_mode(self, main: int, sub: int) -> tuple[int, list[str]]:
        """PX4's DO_SET_MODE: param2 the main mode, param3 the sub mode."""
        return await self.command(M.MAV_CMD_DO_SET_MODE, M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, main, sub)

    async def close(self) -> None:
        await super().close()
        if self._transport is not None:
            self._transport.close()


def at(east: float, north: float) -> tuple[int, int]:
    lat, lon = offset(*SIH_HOME, east, north)
    return round(lat * 1e7), round(lon * 1e7)


def mission(sysid: int) -> list:
    """Item 0 is the take-off: PX4 has no home in its mission. Frames 3, 0 and 2; params it keeps or drops."""
    x, y = at(10, 10)
    return [
        wp(sysid, 0, M.MAV_CMD_NAV_TAKEOFF, p=(0, 0, 0, 0), z=5.0, frame=M.MAV_FRAME_GLOBAL_RELATIVE_ALT),
        wp(sysid, 1, M.MAV_CMD_NAV_WAYPOINT, p=(2.5, 1.5, 3.5, 90.0), x=x, y=y, z=5.25, frame=3),
        wp(sysid, 2, M.MAV_CMD_NAV_WAYPOINT, x=x + 300, y=y, z=520.5, frame=M.MAV_FRAME_GLOBAL),
        wp(sysid, 3, M.MAV_CMD_DO_CHANGE_SPEED, p=(1, 3, -1, 0), frame=M.MAV_FRAME_MISSION),
        wp(sysid, 4, M.MAV_CMD_NAV_LOITER_TIME, p=(5.5, 0.3, 7.5, 2), x=x, y=y + 300, z=6.0, frame=3),
        wp(sysid, 5, M.MAV_CMD_NAV_LAND, p=(0, 0, 0, 0), x=x, y=y, frame=3),
    ]


def said(g: Gcs, since: int) -> list[str]:
    return [t for t in g.texts(since) if t.startswith(SAID)]


async def heartbeat_after(g: Gcs, since: int) -> tuple[int, int, int]:
    """The second heartbeat after `since` (the first may have left before the change)."""
    await g.recv("HEARTBEAT", lambda m: m.get_srcComponent() == 1, since=since, timeout=10.0)
    hb = await g.recv("HEARTBEAT", lambda m: m.get_srcComponent() == 1, since=len(g.received), timeout=10.0)
    return hb.custom_mode, hb.base_mode, hb.system_status


async def exchange(g: UdpGcs) -> dict:
    out: dict = {}
    deadline = time.monotonic() + 60.0
    while not g.received:  # UDP: nothing can be sent until the vehicle has been heard
        assert time.monotonic() < deadline, "no word from the vehicle"
        await asyncio.sleep(0.1)
    hb = await g.recv(
        "HEARTBEAT", lambda m: m.get_srcComponent() == 1 and m.system_status not in BOOTING, since=0, timeout=60.0
    )
    first = g.of("HEARTBEAT", 0, lambda m: m.get_srcComponent() == 1)[0]
    out["first heartbeat status"] = first.system_status
    out["heartbeat"] = (hb.type, hb.autopilot, hb.base_mode, hb.custom_mode, hb.system_status)
    since = len(g.received)
    await g.settle(3)
    out["streamed unasked"] = sorted({m.get_type() for m in g.received[since:]} & set(STREAMED))
    # item 0 is the first command; frames 3 -> 6, 0 -> 5; params kept per command
    result, _ = await g.upload(mission(g.sysid))
    out["upload"] = (result, said(g, since))
    back = await g.download()
    out["read back"] = [repr(t) for t in back]
    out["item 0"] = back[0][2:4]  # command, current
    since = len(g.received)
    cur = await g.recv("MISSION_CURRENT", since=since, timeout=10.0)
    out["mission current"] = (cur.seq, cur.total, cur.mission_state, cur.mission_mode)
    # no partial writes: PX4 does not answer at all
    since = len(g.received)
    g.send(M.MAVLink_mission_write_partial_list_message(g.sysid, 1, 1, 1, 0))
    await g.settle(2)
    answers = [m.get_type() for m in g.received[since:] if m.get_type().startswith(("MISSION_ACK", "MISSION_REQ"))]
    out["partial write"] = (answers, said(g, since))
    # the current item: not by command (UNSUPPORTED), by MISSION_SET_CURRENT
    out["set current command"] = (await g.command(M.MAV_CMD_DO_SET_MISSION_CURRENT, 2))[0]
    since = len(g.received)
    g.send(M.MAVLink_mission_set_current_message(g.sysid, 1, 2))
    cur = await g.recv("MISSION_CURRENT", lambda m: m.seq == 2, since=since, timeout=10.0)
    out["set current"] = (cur.seq, cur.total, cur.mission_state, cur.mission_mode)
    out["current read back"] = [t[3] for t in await g.download()]
    # to a DO item (MAVSDK's set_current_mission_item waits for MISSION_CURRENT to say that seq), and back
    since = len(g.received)
    g.send(M.MAVLink_mission_set_current_message(g.sysid, 1, 3))
    await g.recv("MISSION_CURRENT", lambda m: m.seq != 2, since=since, timeout=10.0)
    await g.settle(2)
    cur = g.of("MISSION_CURRENT", since)[-1]
    out["set current to a DO item"] = (cur.seq, cur.mission_state, [t[3] for t in await g.download()])
    since = len(g.received)
    g.send(M.MAVLink_mission_set_current_message(g.sysid, 1, 2))
    await g.recv("MISSION_CURRENT", lambda m: m.seq == 2, since=since, timeout=10.0)
    # servo and relay: refused in a mission (the old mission stays) and as commands
    since = len(g.received)
    servo = [mission(g.sysid)[0], wp(g.sysid, 1, M.MAV_CMD_DO_SET_SERVO, p=(9, 1900, 0, 0), frame=2)]
    result, _ = await g.upload(servo)
    with contextlib.suppress(TimeoutError):  # PX4 says why with its telemetry, up to a second or two later
        await g.recv("STATUSTEXT", lambda m: m.text.startswith("IGN"), since=since, timeout=6.0)
    out["servo item"] = (result, said(g, since))
    relay = [mission(g.sysid)[0], wp(g.sysid, 1, M.MAV_CMD_DO_SET_RELAY, p=(0, 1, 0, 0), frame=2)]
    out["relay item"] = (await g.upload(relay))[0]
    out["kept after refusals"] = [t[2] for t in await g.download()]
    out["servo command"] = (await g.command(M.MAV_CMD_DO_SET_SERVO, 9, 1500))[0]
    out["relay command"] = (await g.command(M.MAV_CMD_DO_SET_RELAY, 0, 1))[0]
    # modes: main mode in byte 2, sub mode in byte 3; base_mode flags per mode
    for name, main, sub in [("AUTO.MISSION", 4, 4), ("POSCTL", 3, 0), ("AUTO.RTL", 4, 5), ("AUTO.LOITER", 4, 3)]:
        since = len(g.received)
        result, _ = await g.px4_mode(main, sub)
        # system_status not compared: PX4 said UNINIT (0) in POSCTL and AUTO.RTL while disarmed, not modelled
        out[f"mode {name}"] = (result, *(await heartbeat_after(g, since))[:2])
        if name == "AUTO.MISSION":
            # after the heartbeat in the new mode: one sent before the switch took effect says NOT_STARTED
            cur = await g.recv("MISSION_CURRENT", since=len(g.received), timeout=10.0)
            out["mission current in AUTO.MISSION"] = (cur.mission_state, cur.mission_mode)
    since = len(g.received)
    result, _ = await g.px4_mode(6, 0)
    await g.settle(2)
    out["mode OFFBOARD"] = (result, said(g, since), (await heartbeat_after(g, since))[0])
    # MISSION_START (from AUTO.LOITER) arms and starts; force-disarmed at once (21196), before it climbs
    await g.px4_mode(4, 3)
    since = len(g.received)
    out["start"] = (await g.command(M.MAV_CMD_MISSION_START, 0, 0))[0]
    mode, base, _ = await heartbeat_after(g, since)
    out["started"] = (mode, bool(base & M.MAV_MODE_FLAG_SAFETY_ARMED))
    out["force disarm"] = (await g.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 0, 21196))[0]
    since = len(g.received)
    g.send(M.MAVLink_mission_clear_all_message(g.sysid, 1, 0))
    out["clear"] = (await g.recv("MISSION_ACK", since=since, timeout=10.0)).type
    await g.px4_mode(4, 3)
    out["start without a mission"] = (await g.command(M.MAV_CMD_MISSION_START, 0, 0))[0]
    return out


def test_stub_in_px4_mode_answers_as_px4_sitl(px4_netns):
    def run() -> tuple[dict, dict]:
        async def body() -> tuple[dict, dict]:
            px4, stub = UdpGcs(1), UdpGcs(1)
            await px4.listen(PX4_PORT)
            await stub.listen(STUB_PORT)
            spec = VehicleSpec(
                kind="copter",
                sysid=1,
                lat=SIH_HOME[0],
                lon=SIH_HOME[1],
                firmware="px4",
                link=f"udpin://127.0.0.1:{STUB_PORT}",
            )
            try:
                async with StubFleet([spec], ready_after=4.0, boot_time=1.5):
                    return tuple(await asyncio.gather(exchange(px4), exchange(stub)))
            finally:
                await px4.close()
                await stub.close()

        with Px4Fleet([Px4Vehicle(name="q", kind="copter", instance=0)], seconds=140):
            return asyncio.run(asyncio.wait_for(body(), 110))

    px4, stub = in_netns(px4_netns, run, timeout=130)
    print({k: (px4[k], stub[k]) for k in px4 if px4[k] != stub[k]})
    # what PX4 was measured to do, so a changed binary fails here rather than only in the comparison
    assert px4["heartbeat"][:2] == (M.MAV_TYPE_QUADROTOR, M.MAV_AUTOPILOT_PX4)
    assert px4["mode AUTO.MISSION"][:2] == (M.MAV_RESULT_ACCEPTED, 4 << 16 | 4 << 24)
    assert px4["set current command"] == M.MAV_RESULT_UNSUPPORTED
    assert px4["servo item"][0] == M.MAV_MISSION_UNSUPPORTED and px4["partial write"][0] == []
    assert px4["started"][1] and px4["start without a mission"] == M.MAV_RESULT_DENIED
    assert px4["item 0"] == (M.MAV_CMD_NAV_TAKEOFF, 1), "item 0 is the first command, and current"
    for key in px4:
        assert stub[key] == px4[key], (key, stub[key], px4[key])
