"""The upload clients the link benchmarks race against real firmware: ours (`open_link` + `link.mission.upload`),
mavsdk's `mission_raw`, and a pymavlink uploader done the way MAVProxy's `wp` module does it."""

from __future__ import annotations

import time
from dataclasses import replace

from gcs.bench.link import make_items, mavsdk_raw_items
from vehicles.items import MissionItem
from vehicles.link import open_link

UPLOAD_S = 20.0  # wall seconds for one pymavlink upload to end

SYSID = 1


GCS_SYSID = 255  # ours, and pymavlink's source system (as MAVProxy's); mavsdk uses its own (245)


CONNECT_S = 30.0  # wall seconds for a client to hear the vehicle


def ardupilot_items(n: int) -> list[MissionItem]:
    """The stub benchmark's survey with every param finite (ArduPilot refuses a NaN param1..3; a NaN
    yaw it would take, but mavsdk and pymavlink are given the same finite items)."""
    return [
        replace(it, param1=it.param1 or 0.0, param2=it.param2 or 0.0, param3=it.param3 or 0.0, param4=it.param4 or 0.0)
        for it in make_items(n)
    ]


async def upload_ours(url: str, items: list[MissionItem], n: int) -> list[float]:
    """Our link: one warm-up upload, n timed, then one verify (untimed; VerifyFailed if it differs)."""
    async with open_link(url) as link:
        await link.vehicles.wait_ready(SYSID, timeout=CONNECT_S)
        await link.mission.upload(SYSID, items)
        times = []
        for _ in range(n):
            t = time.perf_counter()
            await link.mission.upload(SYSID, items)
            times.append(time.perf_counter() - t)
        await link.mission.verify(SYSID, items)
    return times


async def verify_upload(url: str, items: list[MissionItem]) -> None:
    async with open_link(url) as link:
        await link.vehicles.wait_ready(SYSID, timeout=CONNECT_S)
        await link.mission.verify(SYSID, items)


def quiet_mavsdk() -> None:
    """mavsdk's C++ core logs every connection and STATUSTEXT to the console; keep its warnings only."""
    from mavsdk.logging import LogLevel, log_subscribe

    log_subscribe(lambda level, message, file, line: level < LogLevel.WARN)


class ClientError(Exception):
    """A peer client (mavsdk, pymavlink) failed: reported in the figures, the benchmark goes on."""


async def upload_mavsdk(
    url: str, items: list[MissionItem], n: int, *, connection: str | None = None, connect_s: float = CONNECT_S
) -> list[float]:
    """mavsdk's mission_raw: one warm-up upload, n timed; `connection` a mavsdk URL (default: TCP to `url`),
    heard within `connect_s` wall seconds."""
    from mavsdk import ComponentType, Configuration
    from mavsdk.asyncio import Mavsdk
    from mavsdk.asyncio.plugins.mission_raw import MissionRawAsync

    raw_items = mavsdk_raw_items(items)
    sdk = Mavsdk(Configuration.create_with_component_type(ComponentType.GROUND_STATION))
    try:
        # mavsdk's TCP client (tcp:// is deprecated)
        connection = connection or f"tcpout://{url.split('://', 1)[1]}"
        await sdk.add_any_connection(connection)
        system = await sdk.first_autopilot(timeout_s=connect_s)
        if system is None:
            raise ClientError(f"mavsdk heard no autopilot on {connection}")
        raw = MissionRawAsync(system)
        await raw.upload_mission(raw_items)
        times = []
        for _ in range(n):
            t = time.perf_counter()
            await raw.upload_mission(raw_items)
            times.append(time.perf_counter() - t)
        return times
    finally:
        sdk.destroy()


def upload_pymavlink(port: int, items: list[MissionItem], n: int) -> list[float]:
    """MAVProxy's way: a MAVWPLoader holding the items, MISSION_COUNT, each request answered with
    `wploader.wp(seq)` (MISSION_ITEM_INT, as `wp_use_mission_int` sends them), then MISSION_ACK."""
    from pymavlink import mavutil, mavwp

    conn = mavutil.mavlink_connection(
        f"tcp:127.0.0.1:{port}", source_system=GCS_SYSID, source_component=mavutil.mavlink.MAV_COMP_ID_MISSIONPLANNER
    )
    try:
        if conn.wait_heartbeat(timeout=CONNECT_S) is None:
            raise ClientError(f"pymavlink heard no heartbeat on tcp:127.0.0.1:{port}")
        ts, tc = conn.target_system, conn.target_component
        loader = mavwp.MAVWPLoader(target_system=ts, target_component=tc)
        for it in items:
            # our items' own MISSION_ITEM_INT (MAVProxy converts a MISSION_ITEM with int(x * 1e7), which
            # truncates: 1.4747° goes as 14746999, so its items would not be the same as the others')
            loader.add(it.to_wire(ts, tc))

        def upload() -> float:
            t = time.perf_counter()
            conn.mav.mission_count_send(ts, tc, loader.count(), mission_type=0)
            deadline = t + UPLOAD_S
            while True:
                left = deadline - time.perf_counter()
                msg = conn.recv_match(
                    type=["MISSION_REQUEST", "MISSION_REQUEST_INT", "MISSION_ACK"],
                    blocking=True,
                    timeout=max(left, 0.001),
                )
                if msg is None:
                    raise ClientError(f"pymavlink upload: no MISSION_ACK within {UPLOAD_S:g} s")
                if msg.get_srcSystem() != ts or msg.target_system != GCS_SYSID or msg.mission_type != 0:
                    continue
                if msg.get_type() == "MISSION_ACK":
                    if msg.type != mavutil.mavlink.MAV_MISSION_ACCEPTED:
                        result = mavutil.mavlink.enums["MAV_MISSION_RESULT"][msg.type].name
                        raise ClientError(f"pymavlink upload refused: {result}")
                    return time.perf_counter() - t
                if msg.seq < loader.count():
                    wp = loader.wp(msg.seq)
                    wp.target_system, wp.target_component = ts, tc
                    conn.mav.send(wp)

        upload()
        return [upload() for _ in range(n)]
    finally:
        conn.close()


def client_error(e: BaseException) -> str:
    # a mavsdk error's text carries every item it was given: keep its head
    return f"{type(e).__name__}: {str(e).split('; params:')[0][:200]}"
