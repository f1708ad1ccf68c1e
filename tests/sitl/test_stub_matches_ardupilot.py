"""The same MAVLink exchanges against a stub vehicle and a real ArduPilot 4.7 SITL vehicle, results
compared: the stub exists to make the suite's ArduPilot checks fast, so where they differ the stub
is wrong. Both are reached the same way, over TCP like SITL's SERIAL0, by one small client; the stub
runs at SITL's speedup, with SITL's boot time (about 2 simulated seconds)."""

from __future__ import annotations

import asyncio
import contextlib
import itertools
import time
from collections.abc import Callable
from dataclasses import dataclass

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from gcs.sitl import SitlFleet, SitlVehicle
from sitl_stub import StubFleet, VehicleSpec
from sitl_stub.kinematics import Position, horizontal_distance, offset
from sitl_stub.transport import Encoder, make_parser
from tests.sitl.conftest import SPEEDUP, run_async

M = mavlink
LAT, LON = 43.5650, 1.4740
BOOTING = (M.MAV_STATE_UNINIT, M.MAV_STATE_BOOT, M.MAV_STATE_CALIBRATING)
STREAMED = ("GLOBAL_POSITION_INT", "SYS_STATUS", "MISSION_CURRENT", "GPS_RAW_INT")


class Gcs:
    """A minimal GCS over TCP (pymavlink codec): keeps every message, sends heartbeats, waits with bounds."""

    def __init__(self, sysid: int) -> None:
        self.sysid = sysid
        self.received: list[mavlink.MAVLink_message] = []
        self._enc = Encoder(255, 190)
        self._parser = make_parser(None)
        self._arrived = asyncio.Event()
        self._tasks: list[asyncio.Task] = []
        self._writer: asyncio.StreamWriter | None = None

    async def connect(self, host: str, port: int, timeout: float = 30.0) -> None:
        self._address = (host, port)
        deadline = time.monotonic() + timeout
        while True:
            try:
                reader, self._writer = await asyncio.open_connection(host, port)
                break
            except OSError:
                if time.monotonic() > deadline:
                    raise
                await asyncio.sleep(0.05)
        self._tasks = [asyncio.create_task(self._read(reader)), asyncio.create_task(self._beat())]

    async def _read(self, reader: asyncio.StreamReader) -> None:
        while data := await reader.read(65536):
            for m in self._parser.parse_buffer(data) or []:
                if m.get_type() != "BAD_DATA" and m.get_srcSystem() == self.sysid:
                    self.received.append(m)
            self._arrived.set()

    async def _beat(self) -> None:
        while True:
            self.send(M.MAVLink_heartbeat_message(M.MAV_TYPE_GCS, M.MAV_AUTOPILOT_INVALID, 0, 0, M.MAV_STATE_ACTIVE, 3))
            await asyncio.sleep(1.0)

    async def close(self) -> None:
        for t in self._tasks:
            t.cancel()
        for t in self._tasks:
            with contextlib.suppress(asyncio.CancelledError, Exception):
                await t
        if self._writer is not None:
            self._writer.close()

    async def rebooted(self, timeout: float = 60.0) -> None:
        """After a reboot command's ACK, until the vehicle is back. SITL's reboot is a new process: its TCP
        connection closes, or stays open and silent; connect again. The stub's TCP server stays up: its new
        boot shows as the autopilot's packet sequence starting afresh."""
        deadline = time.monotonic() + timeout
        reader, heard, silent = self._tasks[0], len(self.received), time.monotonic()
        while not reader.done() and time.monotonic() - silent < 2.0 and not self._restarted(heard):
            if time.monotonic() > deadline:
                raise TimeoutError(f"vehicle {self.sysid}: no reboot within {timeout:g} s")
            if len(self.received) > heard:
                heard, silent = len(self.received), time.monotonic()
            self._arrived.clear()
            with contextlib.suppress(TimeoutError):
                await asyncio.wait_for(asyncio.shield(self._arrived.wait()), 0.2)
        if not self._restarted(heard):
            await self.close()
            await self.connect(*self._address, timeout=timeout)
        await self.recv(
            "HEARTBEAT", lambda m: m.get_srcComponent() == 1 and m.system_status not in BOOTING, timeout=timeout
        )

    def _restarted(self, upto: int) -> bool:
        """Whether the autopilot's packet sequence (one per link, +1 each packet) broke before `upto`."""
        seqs = [m.get_seq() for m in self.received[:upto] if m.get_srcComponent() == 1]
        return any(b != (a + 1) % 256 for a, b in itertools.pairwise(seqs[-50:]))

    def send(self, msg: mavlink.MAVLink_message) -> None:
        assert self._writer is not None
        self._writer.write(self._enc.encode(msg))

    def of(self, kind: str, since: int = 0, cond: Callable | None = None) -> list:
        return [m for m in self.received[since:] if m.get_type() == kind and (cond is None or cond(m))]

    def texts(self, since: int = 0) -> list[str]:
        return [m.text for m in self.of("STATUSTEXT", since)]

    async def recv(
        self, kind: str, cond: Callable | None = None, *, since: int | None = None, timeout: float = 30.0
    ) -> mavlink.MAVLink_message:
        start = len(self.received) if since is None else since
        deadline = time.monotonic() + timeout
        while not (hits := self.of(kind, start, cond)):
            left = deadline - time.monotonic()
            if left <= 0:
                raise TimeoutError(f"vehicle {self.sysid}: no {kind} within {timeout:g} s")
            self._arrived.clear()
            with contextlib.suppress(TimeoutError):
                await asyncio.wait_for(self._arrived.wait(), min(left, 0.5))
        return hits[0]

    async def settle(self, beats: int, timeout: float = 30.0) -> None:
        """Wait for `beats` more heartbeats of the vehicle (1 Hz of its own time): what it said after an answer,
        or would have done meanwhile, has arrived before them (one stream, in order)."""
        start, deadline = len(self.received), time.monotonic() + timeout
        while len(self.of("HEARTBEAT", start, lambda m: m.get_srcComponent() == 1)) < beats:
            left = deadline - time.monotonic()
            if left <= 0:
                raise TimeoutError(f"vehicle {self.sysid}: fewer than {beats} heartbeats within {timeout:g} s")
            self._arrived.clear()
            with contextlib.suppress(TimeoutError):
                await asyncio.wait_for(self._arrived.wait(), min(left, 0.5))

    async def command(self, command: int, *p: float) -> tuple[int, list[str]]:
        since = len(self.received)
        self.send(M.MAVLink_command_long_message(self.sysid, 1, command, 0, *[*p, *[0.0] * (7 - len(p))]))
        ack = await self.recv("COMMAND_ACK", lambda m: m.command == command, since=since, timeout=10.0)
        await self.settle(2)
        return ack.result, self.texts(since)

    async def set_mode(self, mode: int) -> tuple[int, list[str]]:
        return await self.command(M.MAV_CMD_DO_SET_MODE, M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, mode)

    async def arm(self, on: bool = True) -> tuple[int, list[str]]:
        return await self.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1.0 if on else 0.0)

    async def heartbeat(self) -> mavlink.MAVLink_message:
        return await self.recv("HEARTBEAT", lambda m: m.get_srcComponent() == 1)

    def ask(self, *kinds: str, hz: float = 2.0) -> None:
        for kind in kinds:
            self.send(
                M.MAVLink_command_long_message(
                    self.sysid,
                    1,
                    M.MAV_CMD_SET_MESSAGE_INTERVAL,
                    0,
                    getattr(M, f"MAVLINK_MSG_ID_{kind}"),
                    1e6 / hz,
                    0,
                    0,
                    0,
                    0,
                    0,
                )
            )

    async def upload(self, items: list, mission_type: int = 0, timeout: float = 20.0) -> tuple[int, list[str]]:
        """Upload, answering either request kind; the final ACK's result and the texts around it."""
        since = len(self.received)
        self.send(M.MAVLink_mission_count_message(self.sysid, 1, len(items), mission_type))
        seen, deadline = since, time.monotonic() + timeout
        while time.monotonic() < deadline:
            for m in self.received[seen:]:
                kind = m.get_type()
                if kind in ("MISSION_REQUEST", "MISSION_REQUEST_INT") and m.mission_type == mission_type:
                    self.send(items[m.seq])
                elif kind == "MISSION_ACK" and m.mission_type == mission_type:
                    await self.settle(2)
                    return m.type, self.texts(since)
            seen = len(self.received)
            self._arrived.clear()
            with contextlib.suppress(TimeoutError):
                await asyncio.wait_for(self._arrived.wait(), 0.5)
        raise TimeoutError(f"vehicle {self.sysid}: upload did not end")

    async def download(self, mission_type: int = 0, *, legacy: bool = False) -> list[tuple]:
        since = len(self.received)
        # asked again every 3 s, as a GCS does (a loaded machine can leave a SITL silent for a while)
        for attempt in range(10):
            self.send(M.MAVLink_mission_request_list_message(self.sysid, 1, mission_type))
            try:
                count = await self.recv(
                    "MISSION_COUNT", lambda m: m.mission_type == mission_type, since=since, timeout=3.0
                )
                break
            except TimeoutError:
                if attempt == 9:
                    raise
        out = []
        for seq in range(count.count):
            since = len(self.received)
            cls = M.MAVLink_mission_request_message if legacy else M.MAVLink_mission_request_int_message
            self.send(cls(self.sysid, 1, seq, mission_type))
            kind = "MISSION_ITEM" if legacy else "MISSION_ITEM_INT"
            it = await self.recv(
                kind, lambda m, seq=seq: m.seq == seq and m.mission_type == mission_type, since=since, timeout=10.0
            )
            out.append(
                (
                    it.seq,
                    it.frame,
                    it.command,
                    it.current,
                    it.autocontinue,
                    it.param1,
                    it.param2,
                    it.param3,
                    it.param4,
                    it.x,
                    it.y,
                    it.z,
                )
            )
        self.send(M.MAVLink_mission_ack_message(self.sysid, 1, 0, mission_type))
        return out

    async def arm_when_ready(self, mode: int, timeout: float = 90.0) -> list[str]:
        """Arm in `mode`, retrying the refusals of a vehicle still without a position; the refusals' texts."""
        said, deadline = [], time.monotonic() + timeout
        while time.monotonic() < deadline:
            await self.set_mode(mode)
            result, texts = await self.arm()
            said += texts
            if result == M.MAV_RESULT_ACCEPTED:
                return said
            await asyncio.sleep(0.5)
        raise TimeoutError(f"vehicle {self.sysid} did not arm in {timeout:g} s: {said[-5:]}")


@dataclass
class Pair:
    """The same kind of vehicle twice: a real SITL one and a stub one."""

    sitl: Gcs
    stub: Gcs

    async def both(self, exchange: Callable) -> tuple:
        return tuple(await asyncio.gather(exchange(self.sitl), exchange(self.stub)))


@contextlib.asynccontextmanager
async def vehicles(kinds: list[str], *, stub_ready_after: float = 6.0, sitl_params=None, stub_services=()):
    """SITL vehicles (instances 0, 1, …) and stub vehicles of the same kinds, each with a connected Gcs."""
    specs = [
        SitlVehicle(
            name=f"{k}{i}",
            kind=k,
            sysid=10 + i,
            instance=i,
            lat=LAT,
            lon=LON,
            params=dict((sitl_params or {}).get(k, {})),
        )
        for i, k in enumerate(kinds)
    ]
    sitl = SitlFleet(specs, speedup=SPEEDUP)
    stubs = StubFleet(
        [
            VehicleSpec(kind=k, sysid=10 + i, lat=LAT, lon=LON, link="tcp://127.0.0.1:0", services=tuple(stub_services))
            for i, k in enumerate(kinds)
        ],
        speedup=SPEEDUP,
        ready_after=stub_ready_after,
        boot_time=2.0,
    )
    pairs: list[Pair] = []
    # started from this thread, which lives through the test (SITL dies with the thread that started it);
    # it returns as soon as each instance listens: the GCS connects at once, during the boot
    sitl.start()
    try:
        async with stubs:
            for v in specs:
                pair = Pair(Gcs(v.sysid), Gcs(v.sysid))
                await asyncio.gather(
                    pair.sitl.connect("127.0.0.1", v.port), pair.stub.connect(*stubs.address(stubs.link_of(v.sysid)))
                )
                pairs.append(pair)
            try:
                yield pairs
            finally:
                for p in pairs:
                    await p.sitl.close()
                    await p.stub.close()
    finally:
        sitl.stop()


def wp(
    sysid: int,
    seq: int,
    command: int,
    p=(0.0, 0.0, 0.0, 0.0),
    x=0,
    y=0,
    z=0.0,
    frame=M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
    mission_type=0,
) -> mavlink.MAVLink_message:
    return M.MAVLink_mission_item_int_message(sysid, 1, seq, frame, command, 0, 1, *p, x, y, z, mission_type)


def at(east: float, north: float) -> tuple[int, int]:
    lat, lon = offset(LAT, LON, east, north)
    return round(lat * 1e7), round(lon * 1e7)


def home(sysid: int) -> mavlink.MAVLink_message:
    return wp(sysid, 0, M.MAV_CMD_NAV_WAYPOINT, frame=M.MAV_FRAME_GLOBAL)


async def first_mission_count_at_boot(g: Gcs) -> tuple[int, str | None]:
    """MISSION_COUNT sent until it is answered otherwise than "no such protocol yet" (UNSUPPORTED,
    SITL's very first few ms): that first real answer, and the text with it."""
    deadline = time.monotonic() + 20.0
    while time.monotonic() < deadline:
        since = len(g.received)
        g.send(M.MAVLink_mission_count_message(g.sysid, 1, 2, 0))
        with contextlib.suppress(TimeoutError):
            ack = await g.recv("MISSION_ACK", since=since, timeout=0.15)
            if ack.type == M.MAV_MISSION_UNSUPPORTED:
                continue
            await g.settle(2)
            # the refusal's reason, among SITL's boot news ("Calibrating barometer", …)
            return ack.type, next((t for t in g.texts(since) if t.startswith("Only ")), None)
        if g.of("MISSION_REQUEST", since) or g.of("MISSION_REQUEST_INT", since):
            return -1, "booted already: the store answered with a request"
    raise TimeoutError("no answer to MISSION_COUNT")


# one item per command ArduPilot keeps, with values that show each field's C type
COMMANDS = sorted(
    {
        16,
        17,
        18,
        19,
        20,
        21,
        22,
        30,
        31,
        82,
        83,
        84,
        85,
        92,
        93,
        94,
        112,
        114,
        115,
        177,
        178,
        179,
        181,
        182,
        183,
        184,
        188,
        189,
        191,
        193,
        194,
        195,
        197,
        201,
        202,
        203,
        205,
        206,
        207,
        208,
        210,
        211,
        212,
        213,
        215,
        216,
        217,
        218,
        222,
        223,
        531,
        532,
        534,
        600,
        601,
        1000,
        2000,
        2001,
        2500,
        2501,
        3000,
        42600,
        42702,
        42703,
    }
)
VARIANTS = [
    dict(p=(1.5, 2.5, -3.5, 4.5), x=435650000, y=14740000, z=12.345, frame=M.MAV_FRAME_GLOBAL_RELATIVE_ALT),
    dict(p=(300.7, -2.2, 70000.9, -0.5), x=1, y=300, z=-7.891, frame=M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT),
    dict(p=(-1.0, 255.9, 0.0, 0.0), x=-435650000, y=-1474000, z=100.019, frame=M.MAV_FRAME_GLOBAL_TERRAIN_ALT),
]


def batch(sysid: int, variant: dict) -> list:
    items = [home(sysid)]
    for cmd in COMMANDS:
        p = variant["p"]
        if cmd == M.MAV_CMD_DO_JUMP:  # must land inside the mission
            p = (1.0 + abs(p[0]) % 1, p[1], p[2], p[3])
        items.append(
            wp(sysid, len(items), cmd, p=p, x=variant["x"], y=variant["y"], z=variant["z"], frame=variant["frame"])
        )
    return items


# (what is refused, item) -> both answer the same MISSION_ACK
def refusals(sysid: int) -> list[tuple[str, mavlink.MAVLink_message]]:
    nan, inf = float("nan"), float("inf")
    x, y = at(10, 10)
    return [
        ("waypoint NaN param1", wp(sysid, 1, 16, p=(nan, 0, 0, 0), x=x, y=y, z=10)),
        ("waypoint NaN yaw", wp(sysid, 1, 16, p=(0, 0, 0, nan), x=x, y=y, z=10)),
        ("land NaN yaw", wp(sysid, 1, 21, p=(0, 0, 0, nan), x=x, y=y)),
        ("loiter unlimited NaN yaw", wp(sysid, 1, 17, p=(0, 0, 0, nan), x=x, y=y, z=10)),
        ("loiter time NaN param4", wp(sysid, 1, 19, p=(5, 0, 0, nan), x=x, y=y, z=10)),
        ("vtol land NaN param3", wp(sysid, 1, 85, p=(0, 0, nan, nan), x=x, y=y)),
        ("change speed NaN param2", wp(sysid, 1, 178, p=(1, nan, 0, 0))),
        ("digicam inf param1", wp(sysid, 1, 203, p=(inf, 0, 0, 0))),
        ("waypoint -inf yaw", wp(sysid, 1, 16, p=(0, 0, 0, -inf), x=x, y=y, z=10)),
        ("unknown command", wp(sysid, 1, 31000)),
        ("unknown command with NaN", wp(sysid, 1, 31000, p=(nan, 0, 0, 0))),
        ("set mode as an item", wp(sysid, 1, M.MAV_CMD_DO_SET_MODE, p=(1, 4, 0, 0))),
        ("local frame", wp(sysid, 1, 16, x=x, y=y, z=10, frame=M.MAV_FRAME_LOCAL_NED)),
        ("latitude 91", wp(sysid, 1, 16, x=910000000, y=y, z=10)),
        ("altitude 83 km", wp(sysid, 1, 16, x=x, y=y, z=83000.0)),
        ("jump to item 0", wp(sysid, 1, 177, p=(0, 1, 0, 0))),
        ("jump past the end", wp(sysid, 1, 177, p=(2, 1, 0, 0))),
    ]


async def protocol_exchanges(g: Gcs) -> dict:
    """Boot, silence, refusals, read-back of every command, legacy items, a refused upload's mix."""
    out: dict = {"boot": await first_mission_count_at_boot(g)}
    hb = await g.recv(
        "HEARTBEAT", lambda m: m.get_srcComponent() == 1 and m.system_status not in BOOTING, since=0, timeout=60.0
    )
    out["status after boot"] = hb.system_status
    await g.settle(10)
    # a copter streams nothing unasked, a rover its default groups (Rover's SR0_* are 1 Hz)
    out["streamed unasked"] = sorted({m.get_type() for m in g.received} & set(STREAMED))
    for what, item in refusals(g.sysid):
        result, _ = await g.upload([home(g.sysid), item])
        out[what] = result
    for i, variant in enumerate(VARIANTS):
        result, _ = await g.upload(batch(g.sysid, variant))
        out[f"batch {i} upload"] = result
        back = await g.download()
        out[f"batch {i} item 0"] = back[0][:3]  # home: its position is the EKF's, not compared
        out[f"batch {i}"] = [repr(t) for t in back[1:]]  # repr: inf and NaN compare too
    # legacy MISSION_ITEM (float degrees), read back both ways
    legacy = [
        M.MAVLink_mission_item_message(g.sysid, 1, 0, 0, 16, 0, 1, 0, 0, 0, 0, 0, 0, 0, 0),
        M.MAVLink_mission_item_message(g.sysid, 1, 1, 3, 16, 0, 1, 2, 0, 0, 0, 43.5651234, 1.4741234, 30.0, 0),
        M.MAVLink_mission_item_message(g.sysid, 1, 2, 3, 203, 0, 1, 0, 0, 0, 0, 1.0, 7.0, 0, 0),
        M.MAVLink_mission_item_message(g.sysid, 1, 3, 6, 21, 0, 1, 0, 0, 0, -1, -35.3632621, 149.1652374, 0, 0),
    ]
    out["legacy upload"] = (await g.upload(legacy))[0]
    out["legacy read back"] = [repr(t) for t in (await g.download())[1:]]
    out["legacy as MISSION_ITEM"] = [repr(t) for t in (await g.download(legacy=True))[1:]]
    # a refused item ends the upload; the items before it are already written over the old mission
    x, y = at(20, 0)
    old = [home(g.sysid)] + [wp(g.sysid, i, 16, x=x + i, y=y, z=10.0 + i) for i in range(1, 5)]
    await g.upload(old)
    new = [
        home(g.sysid),
        wp(g.sysid, 1, 16, x=x, y=y, z=50.0),
        wp(g.sysid, 2, 178, p=(1, float("nan"), 0, 0)),
        wp(g.sysid, 3, 16, x=x, y=y, z=51.0),
    ]
    out["mixed upload"] = (await g.upload(new))[0]
    out["mixed read back"] = [repr(t) for t in (await g.download())[1:]]
    g.ask(*STREAMED)
    for kind in STREAMED:
        await g.recv(kind, since=0, timeout=20.0)
    out["streams once asked"] = True
    return out


def test_boot_refusals_and_read_back_match_on_copter_and_rover(netns):
    async def body():
        async with vehicles(["copter", "rover"]) as pairs:
            # all at once: each boot window is caught from the connection on
            return await asyncio.gather(*(p.both(protocol_exchanges) for p in pairs))

    results = run_async(netns, body, timeout=200)
    for kind, (sitl, stub) in zip(["copter", "rover"], results, strict=True):
        # the boot window: a MISSION_COUNT at once gets NO_SPACE "Only 0 items are supported" from both
        assert sitl["boot"] == (M.MAV_MISSION_NO_SPACE, "Only 0 items are supported"), (kind, sitl["boot"])
        assert sitl["streamed unasked"] == ([] if kind == "copter" else sorted(STREAMED)), (
            kind,
            sitl["streamed unasked"],
        )
        assert sitl["batch 0 upload"] == M.MAV_MISSION_ACCEPTED and len(sitl["batch 0"]) == len(COMMANDS)
        assert sitl["waypoint NaN param1"] == M.MAV_MISSION_INVALID_PARAM1
        for key in sitl:
            assert stub[key] == sitl[key], (kind, key, stub[key], sitl[key])


def fence_and_rally(sysid: int) -> dict[str, tuple[list, int]]:
    la, lo = at(0, 0)
    vertex = [
        wp(
            sysid,
            i,
            M.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION,
            p=(4, 2.5, 3.5, 4.5),
            x=la + dx,
            y=lo + dy,
            z=12.3,
            frame=fr,
            mission_type=1,
        )
        for i, (dx, dy, fr) in enumerate([(0, 0, 3), (1000, 0, 6), (1000, 1000, 0), (0, 1000, 5)])
    ]
    circles = [
        wp(
            sysid, 0, M.MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION, p=(300.9, 1, 2, 3), x=la, y=lo, z=9, frame=6, mission_type=1
        ),
        wp(
            sysid, 1, M.MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION, p=(20.3, 0, 0, 0), x=la + 500, y=lo, frame=3, mission_type=1
        ),
        wp(sysid, 2, M.MAV_CMD_NAV_FENCE_RETURN_POINT, p=(1, 2, 3, 4), x=la, y=lo, z=30.5, frame=3, mission_type=1),
    ]
    rally = [
        wp(sysid, i, M.MAV_CMD_NAV_RALLY_POINT, p=(1, 2, 3, 4), x=la + 100 * i, y=lo, z=z, frame=fr, mission_type=2)
        for i, (z, fr) in enumerate([(12.7, 3), (-3.7, 6), (100.9, 0), (5.5, 5), (400.5, 10), (7.0, 11)])
    ]
    bad_circle = [wp(sysid, 0, M.MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION, p=(-20.3, 0, 0, 0), x=la, y=lo, mission_type=1)]
    two_vertices = [
        wp(
            sysid,
            i,
            M.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION,
            p=(2, 0, 0, 0),
            x=la + 1000 * i,
            y=lo,
            mission_type=1,
        )
        for i in range(2)
    ]
    return {
        "polygon": (vertex, 1),
        "circles": (circles, 1),
        "rally": (rally, 2),
        "negative radius": (bad_circle, 1),
        "two vertices": (two_vertices, 1),
        "waypoint as fence": ([wp(sysid, 0, 16, x=la, y=lo, mission_type=1)], 1),
        "rally in a mission frame": ([wp(sysid, 0, 5100, x=la, y=lo, frame=2, mission_type=2)], 2),
        "rally 40 km up": ([wp(sysid, 0, 5100, x=la, y=lo, z=40000.5, mission_type=2)], 2),
    }


async def fence_exchanges(g: Gcs) -> dict:
    await g.recv(
        "HEARTBEAT", lambda m: m.get_srcComponent() == 1 and m.system_status not in BOOTING, since=0, timeout=60.0
    )
    out = {}
    for what, (items, mtype) in fence_and_rally(g.sysid).items():
        result, texts = await g.upload(items, mission_type=mtype)
        out[what] = result
        if result == M.MAV_MISSION_ACCEPTED:
            await g.settle(5)  # SITL indexes a fence after it is stored; a download at once may see none
            out[f"{what} read back"] = [repr(t) for t in await g.download(mtype)]
        else:
            out[f"{what} says"] = [t for t in texts if "ence" in t or "vertex" in t or "radius" in t or "count" in t]
    return out


def test_fences_and_rally_points_are_kept_and_refused_alike(netns):
    async def body():
        async with vehicles(["copter"]) as (pair,):
            return await pair.both(fence_exchanges)

    sitl, stub = run_async(netns, body, timeout=120)
    assert sitl["polygon"] == M.MAV_MISSION_ACCEPTED and sitl["negative radius"] == M.MAV_MISSION_ERROR
    for key in sitl:
        assert stub[key] == sitl[key], (key, stub[key], sitl[key])


def mode_texts(texts: list[str]) -> list[str]:
    """What a vehicle says about a mode change (not the EKF's and GPS's news meanwhile)."""
    return [t for t in texts if t.startswith(("No Mission", "Flight mode", "Mode change"))]


async def rover_run(g: Gcs) -> dict:
    """No mission: AUTO refused. Armed before a position: AUTO refused. AUTO then arm: drives to the end."""
    out: dict = {}
    await g.recv(
        "HEARTBEAT", lambda m: m.get_srcComponent() == 1 and m.system_status not in BOOTING, since=0, timeout=60.0
    )
    result, texts = await g.set_mode(10)
    out["auto without a mission"] = (result, mode_texts(texts))
    mission = [home(g.sysid)] + [wp(g.sysid, i, 16, x=x, y=y) for i, (x, y) in enumerate([at(0, 12), at(8, 12)], 1)]
    out["upload"] = (await g.upload(mission))[0]
    texts = await g.arm_when_ready(0)  # MANUAL: a rover arms long before it has a position
    out["armed without a position"] = "Arm: Need Position Estimate" not in texts
    result, texts = await g.set_mode(10)
    out["auto armed without a position"] = (result, mode_texts(texts))
    out["disarm"] = (await g.arm(False))[0]
    out["auto disarmed"] = (await g.set_mode(10))[0]
    result, texts = await g.arm()  # but arming in AUTO needs the position
    out["arm in auto without a position"] = (result, [t for t in texts if t.startswith("Arm")])
    g.ask("MISSION_CURRENT", hz=2.0)
    since = len(g.received)
    await g.arm_when_ready(10)
    done = await g.recv(
        "MISSION_CURRENT", lambda m: m.mission_state == M.MISSION_STATE_COMPLETE, since=since, timeout=60.0
    )
    await g.settle(5)
    hb = await g.heartbeat()
    out["end"] = (done.seq, done.total, hb.custom_mode, bool(hb.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED))
    out["reached"] = [m.seq for m in g.of("MISSION_ITEM_REACHED", since)]
    out["said"] = [t for t in g.texts(since) if t.startswith(("Reached", "Mission Complete"))]
    return out


def test_rover_refuses_auto_before_a_position_and_ends_its_mission_armed_in_auto(netns):
    async def body():
        async with vehicles(["rover"], stub_ready_after=40.0) as (pair,):
            return await pair.both(rover_run)

    sitl, stub = run_async(netns, body, timeout=200)
    assert sitl["auto armed without a position"][0] == M.MAV_RESULT_FAILED
    assert sitl["end"][0] == 2 and sitl["end"][2:] == (10, True)
    for key in sitl:
        assert stub[key] == sitl[key], (key, stub[key], sitl[key])


async def copter_run(g: Gcs) -> dict:
    """Arming before a position and in AUTO refused; armed in AUTO it waits for MISSION_START; a final
    landing disarms it without MISSION_ITEM_REACHED and the mission rewinds."""
    out: dict = {}
    await g.recv(
        "HEARTBEAT", lambda m: m.get_srcComponent() == 1 and m.system_status not in BOOTING, since=0, timeout=60.0
    )
    # armed on the ground a copter disarms itself after DISARM_DELAY (10 s simulated, 2 s wall): 30 s
    # keeps the waits below clear of it on a loaded machine (a landing disarms it all the same)
    since = len(g.received)
    g.send(M.MAVLink_param_set_message(g.sysid, 1, b"DISARM_DELAY", 30.0, M.MAV_PARAM_TYPE_INT8))
    out["disarm delay"] = (await g.recv("PARAM_VALUE", lambda m: m.param_id == "DISARM_DELAY", since=since)).param_value
    texts = await g.arm_when_ready(4)  # GUIDED
    out["refused for want of a position"] = "Arm: Need Position Estimate" in texts
    await g.arm(False)
    x, y = at(0, 15)
    mission = [
        home(g.sysid),
        wp(g.sysid, 1, 22, z=5.0),
        wp(g.sysid, 2, 16, x=x, y=y, z=5.0),
        wp(g.sysid, 3, 21, x=x, y=y),
    ]
    out["upload"] = (await g.upload(mission))[0]
    out["auto disarmed"] = (await g.set_mode(3))[0]
    result, texts = await g.arm()
    out["arm in auto"] = (result, [t for t in texts if t.startswith("Arm")])
    g.ask("GLOBAL_POSITION_INT", "MISSION_CURRENT", hz=4.0)
    await g.set_mode(4)
    out["arm in guided"] = (await g.arm())[0]
    since = len(g.received)
    out["auto armed"] = (await g.set_mode(3))[0]
    await g.settle(3)  # 3 s of its time (less than DISARM_DELAY): armed in AUTO on the ground, it waits
    out["climbed before start"] = max((m.relative_alt for m in g.of("GLOBAL_POSITION_INT", since)), default=0) > 500
    out["start"] = (await g.command(M.MAV_CMD_MISSION_START, 0, 0))[0]
    await g.recv(
        "HEARTBEAT",
        lambda m: m.get_srcComponent() == 1 and not m.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED,
        since=len(g.received),
        timeout=60.0,
    )
    after = len(g.received)
    cur = await g.recv("MISSION_CURRENT", since=after, timeout=10.0)
    hb = await g.heartbeat()
    out["after landing"] = (cur.seq, cur.mission_state, hb.custom_mode)
    out["reached"] = [m.seq for m in g.of("MISSION_ITEM_REACHED", since)]
    out["said"] = [t for t in g.texts(since) if t.startswith(("Reached", "Disarming", "Mission Complete"))]
    return out


def test_copter_arming_rules_and_a_mission_ending_with_land_match(netns):
    async def body():
        async with vehicles(["copter"], stub_ready_after=40.0) as (pair,):
            return await pair.both(copter_run)

    sitl, stub = run_async(netns, body, timeout=200)
    assert sitl["refused for want of a position"] and not sitl["climbed before start"]
    assert sitl["reached"] == [1, 2] and sitl["after landing"] == (1, M.MISSION_STATE_ACTIVE, 3)
    for key in sitl:
        assert stub[key] == sitl[key], (key, stub[key], sitl[key])


async def current_now(g: Gcs) -> tuple[int, int, int]:
    """The first MISSION_CURRENT after a heartbeat (what it said before a change has gone by): seq, total, state."""
    await g.settle(1)
    cur = await g.recv("MISSION_CURRENT", since=len(g.received), timeout=10.0)
    return cur.seq, cur.total, cur.mission_state


async def set_current(g: Gcs, seq: int) -> tuple[int, int]:
    """MISSION_SET_CURRENT: the MISSION_CURRENT that answers it (seq, state)."""
    since = len(g.received)
    g.send(M.MAVLink_mission_set_current_message(g.sysid, 1, seq))
    cur = await g.recv("MISSION_CURRENT", since=since, timeout=10.0)
    return cur.seq, cur.mission_state


def states_run(kind: str) -> Callable:
    """MISSION_SET_CURRENT to a DO item while disarmed (MAVSDK's set_current_mission_item waits for that seq),
    then MISSION_CURRENT in each state: no mission, uploaded, set, running, paused, continued, AUTO left."""

    async def run(g: Gcs) -> dict:
        out: dict = {}
        await g.recv(
            "HEARTBEAT", lambda m: m.get_srcComponent() == 1 and m.system_status not in BOOTING, since=0, timeout=60.0
        )
        g.ask("MISSION_CURRENT", hz=4.0)
        out["no mission"] = (await current_now(g))[2]

        def to(seq: int, east: float, north: float) -> mavlink.MAVLink_message:
            x, y = at(east, north)
            return wp(g.sysid, seq, M.MAV_CMD_NAV_WAYPOINT, x=x, y=y, z=10.0)

        first = wp(g.sysid, 1, M.MAV_CMD_NAV_TAKEOFF, z=10.0) if kind == "copter" else to(1, 0, 5)
        mission = [
            home(g.sysid),
            first,
            wp(g.sysid, 2, M.MAV_CMD_DO_CHANGE_SPEED, p=(1.0, 3.0, -1.0, 0.0), frame=M.MAV_FRAME_MISSION),
            to(3, 0, 150),
            to(4, 30, 150),
        ]
        out["upload"] = (await g.upload(mission))[0]
        out["uploaded"] = await current_now(g)
        out["set current to a DO item"] = await set_current(g, 2)
        out["then streamed"] = await current_now(g)
        result, _ = await g.command(M.MAV_CMD_DO_SET_MISSION_CURRENT, 2)
        out["set current command to a DO item"] = (result, await current_now(g))
        out["set current to the first"] = await set_current(g, 1)
        if kind == "copter":
            since = len(g.received)
            g.send(M.MAVLink_param_set_message(g.sysid, 1, b"DISARM_DELAY", 30.0, M.MAV_PARAM_TYPE_INT8))
            await g.recv("PARAM_VALUE", lambda m: m.param_id == "DISARM_DELAY", since=since)
        await g.arm_when_ready(4 if kind == "copter" else 15)  # GUIDED, once it has a position
        auto = 3 if kind == "copter" else 10
        out["auto"] = (await g.set_mode(auto))[0]
        if kind == "copter":
            out["start"] = (await g.command(M.MAV_CMD_MISSION_START, 0, 0))[0]
        await g.recv("MISSION_CURRENT", lambda m: m.seq == 3, since=len(g.received), timeout=60.0)
        out["running"] = await current_now(g)
        out["pause"] = (await g.command(M.MAV_CMD_DO_PAUSE_CONTINUE, 0))[0]
        out["paused"] = await current_now(g)
        out["continue"] = (await g.command(M.MAV_CMD_DO_PAUSE_CONTINUE, 1))[0]
        out["continued"] = await current_now(g)
        out["loiter"] = (await g.set_mode(5))[0]
        out["auto left"] = await current_now(g)
        out["set current to a DO item, armed"] = await set_current(g, 2)
        return out

    return run


def test_set_current_and_mission_state_match_in_every_state(netns):
    async def body():
        async with vehicles(["copter", "rover"]) as (copter, rover):
            return await asyncio.gather(copter.both(states_run("copter")), rover.both(states_run("rover")))

    (copter_sitl, copter_stub), (rover_sitl, rover_stub) = run_async(netns, body, timeout=220)
    for sitl, stub in ((copter_sitl, copter_stub), (rover_sitl, rover_stub)):
        print({k: (sitl[k], stub[k]) for k in sitl if sitl[k] != stub.get(k)})
    assert copter_sitl["set current to a DO item"] == (2, M.MISSION_STATE_NOT_STARTED)
    # a known difference (docs/sitl-stub.md): ArduRover refuses DO_PAUSE_CONTINUE, the stub's rover pauses
    assert (rover_sitl["pause"], rover_sitl["continue"]) == (M.MAV_RESULT_UNSUPPORTED, M.MAV_RESULT_UNSUPPORTED)
    assert (rover_stub["pause"], rover_stub["continue"]) == (M.MAV_RESULT_ACCEPTED, M.MAV_RESULT_ACCEPTED)
    rover_known = {"pause", "continue", "paused"}
    for sitl, stub, known in ((copter_sitl, copter_stub, set()), (rover_sitl, rover_stub, rover_known)):
        for key in set(sitl) - known:
            assert stub[key] == sitl[key], (key, stub[key], sitl[key])


async def survey_lane(g: Gcs) -> dict:
    """A 100 m lane north with DO_SET_CAM_TRIGG_DIST 20 before it and 0 after, then back: the CAMERA_FEEDBACK."""
    out: dict = {}
    await g.recv(
        "HEARTBEAT", lambda m: m.get_srcComponent() == 1 and m.system_status not in BOOTING, since=0, timeout=60.0
    )
    # the camera backend is made at boot (tests/sitl/test_camera_ardupilot.py): CAM1_TYPE, then a reboot
    # (the stub has no such parameter and ignores it: its camera is the cam_eo payload)
    g.send(M.MAVLink_param_set_message(g.sysid, 1, b"CAM1_TYPE", 1.0, M.MAV_PARAM_TYPE_INT8))
    await g.settle(2)
    since = len(g.received)
    reboot = M.MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN
    g.send(M.MAVLink_command_long_message(g.sysid, 1, reboot, 0, 1, 0, 0, 0, 0, 0, 0))
    out["reboot"] = (await g.recv("COMMAND_ACK", lambda m: m.command == reboot, since=since, timeout=10.0)).result
    await g.rebooted()
    since = len(g.received)
    g.send(M.MAVLink_param_set_message(g.sysid, 1, b"DISARM_DELAY", 30.0, M.MAV_PARAM_TYPE_INT8))
    await g.recv("PARAM_VALUE", lambda m: m.param_id == "DISARM_DELAY", since=since)

    def to(seq: int, east: float, north: float) -> mavlink.MAVLink_message:
        x, y = at(east, north)
        return wp(g.sysid, seq, M.MAV_CMD_NAV_WAYPOINT, x=x, y=y, z=10.0)

    def trigger(seq: int, metres: float) -> mavlink.MAVLink_message:
        return wp(g.sysid, seq, M.MAV_CMD_DO_SET_CAM_TRIGG_DIST, p=(metres, 0.0, 0.0, 0.0), frame=M.MAV_FRAME_MISSION)

    lane = [home(g.sysid), wp(g.sysid, 1, M.MAV_CMD_NAV_TAKEOFF, z=10.0), trigger(2, 20.0), to(3, 0, 100)]
    lane += [trigger(4, 0.0), to(5, 0, 0)]
    out["upload"] = (await g.upload(lane))[0]
    g.ask("MISSION_CURRENT", hz=4.0)
    shot = len(g.received)
    await g.command(M.MAV_CMD_DO_DIGICAM_CONTROL, 0, 0, 0, 0, 1, 0, 0)
    out["a shot by command"] = [m.img_idx for m in g.of("CAMERA_FEEDBACK", shot)]
    await g.arm_when_ready(4)
    since = len(g.received)
    out["auto"] = (await g.set_mode(3))[0]
    out["start"] = (await g.command(M.MAV_CMD_MISSION_START, 0, 0))[0]
    await g.recv("MISSION_ITEM_REACHED", lambda m: m.seq == 5, since=since, timeout=90.0)
    await g.settle(2)
    feedback = g.of("CAMERA_FEEDBACK", since)
    spots = [Position(lat=m.lat / 1e7, lon=m.lng / 1e7) for m in feedback]
    north = [horizontal_distance(Position(lat=LAT, lon=LON), s) for s in spots]
    out["pictures"] = len(feedback)
    out["img_idx from 1"] = [m.img_idx for m in feedback] == list(range(1, len(feedback) + 1))
    out["from the autopilot"] = {m.get_srcComponent() for m in feedback}
    out["every 20 m"] = all(19.9 <= b - a <= 22.5 for a, b in itertools.pairwise(north))
    out["first at 20 m"] = bool(north) and 19.5 <= north[0] <= 22.5
    out["on the lane"] = all(abs(s.lon - LON) < 2e-6 and d <= 100.5 for s, d in zip(spots, north, strict=True))
    out["at 10 m"] = all(abs(m.alt_rel - 10.0) < 1.0 for m in feedback)
    return out


def test_a_distance_triggered_survey_lane_reports_the_same_camera_feedback(netns):
    async def body():
        async with vehicles(["copter"], sitl_params={"copter": {"CAM1_TYPE": 1}}, stub_services=("cam_eo",)) as (pair,):
            return await pair.both(survey_lane)

    sitl, stub = run_async(netns, body, timeout=220)
    print({k: (sitl[k], stub[k]) for k in sitl if sitl[k] != stub[k]})
    assert sitl["pictures"] >= 4 and sitl["every 20 m"] and sitl["from the autopilot"] == {1}
    # ArduPilot checks the distance at 50 Hz and accelerates; the stub every 0.2 s at constant speed: the
    # last picture of a lane (at its very end) may be one or the other's alone
    assert abs(stub["pictures"] - sitl["pictures"]) <= 1
    for key in set(sitl) - {"pictures"}:
        assert stub[key] == sitl[key], (key, stub[key], sitl[key])


async def spoofed(g: Gcs) -> dict:
    """Commands, a parameter read and an upload from sysid 254 on the GCS's own link, then the GCS's command."""
    out: dict = {}
    await g.recv(
        "HEARTBEAT", lambda m: m.get_srcComponent() == 1 and m.system_status not in BOOTING, since=0, timeout=60.0
    )
    gcs_encoder, g._enc = g._enc, Encoder(254, 190)
    since = len(g.received)
    g.send(M.MAVLink_command_long_message(g.sysid, 1, M.MAV_CMD_DO_SET_MODE, 0, 1, 4, 0, 0, 0, 0, 0))
    g.send(M.MAVLink_command_long_message(g.sysid, 1, M.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 21196, 0, 0, 0, 0, 0))
    g.send(M.MAVLink_set_mode_message(g.sysid, 1, 5))
    g.send(M.MAVLink_param_request_read_message(g.sysid, 1, b"DISARM_DELAY", -1))
    g.send(M.MAVLink_mission_count_message(g.sysid, 1, 2, 0))
    await g.settle(3)
    g._enc = gcs_encoder
    out["answered 254"] = sorted(
        {m.get_type() for m in g.received[since:] if getattr(m, "target_system", None) == 254}
        | {"PARAM_VALUE" for m in g.of("PARAM_VALUE", since) if m.param_id == "DISARM_DELAY"}
    )  # (SITL announces other parameters on its own meanwhile, EK3_SRC1_POSXY)
    hb = await g.heartbeat()
    out["after 254"] = (hb.custom_mode, bool(hb.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED))
    out["the GCS's mode"] = (await g.set_mode(4))[0]
    out["then"] = (await g.heartbeat()).custom_mode
    return out


def test_only_the_gcs_sysid_is_obeyed_as_ardupilot_with_mav_options_1(netns):
    async def body():
        async with vehicles(["copter"], sitl_params={"copter": {"MAV_OPTIONS": 1}}) as (pair,):
            return await pair.both(spoofed)

    sitl, stub = run_async(netns, body, timeout=150)
    print({k: (sitl[k], stub[k]) for k in sitl if sitl[k] != stub[k]})
    assert sitl["answered 254"] == [] and sitl["after 254"] == (0, False) and sitl["then"] == 4
    for key in sitl:
        assert stub[key] == sitl[key], (key, stub[key], sitl[key])
