"""The mission protocol (`vehicles.link`) against real ArduCopter and ArduRover 4.7 SITL: upload, verify,
download, partial writes, clear, a 100-item mission; what the firmware keeps of every command our
builder emits, exactly as `vehicles.firmware.ARDUPILOT` models it; verify catching a change made behind
the GCS's back; uploading while the vehicle boots; refusals; fences and rally points.

Each test runs its SITL instances and its links inside its own private network namespace."""

from __future__ import annotations

import asyncio
import contextlib
import re
import time
from dataclasses import replace

import pytest
from pymavlink import mavutil
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from gcs.sitl import SitlVehicle
from tests.sitl.ardupilot_missions import NAME_OF, beside_sitl, fleet_plan, sitl_vehicles
from vehicles.builder import Frame, build_items
from vehicles.firmware import ARDUPILOT, GENERIC
from vehicles.items import MissionItem, wire_differences
from vehicles.kinds import ServiceAction, kind_of
from vehicles.link import LinkError, MissionRejected, VerifyFailed, open_link
from vehicles.link import mission as proto
from vehicles.steps import Goto, Hold, Waypoint, Work

pytestmark = pytest.mark.timeout(150)

C = mavlink
KINDS = ["copter", "rover"]
LAT, LON = 43.565, 1.474
READY = 60.0  # seconds a vehicle may take to boot on a loaded machine


def vehicle(kind: str) -> SitlVehicle:
    """The mission's vehicle of this kind, alone, as SITL instance 0."""
    v = next(v for v in sitl_vehicles() if v.kind == kind)
    return replace(v, instance=0)


def model_differences(sent, got) -> list[tuple[int, str, list[str]]]:
    """Items (but home, item 0) whose read-back differs from what ARDUPILOT says the vehicle keeps."""
    return [
        (w.seq, w.command_name, wire_differences(ARDUPILOT.stored(ARDUPILOT.on_wire(w)), g))
        for w, g in zip(sent, got, strict=True)
        if w.seq > 0 and wire_differences(ARDUPILOT.stored(ARDUPILOT.on_wire(w)), g)
    ]


def long_mission(kind: str, n: int = 100) -> tuple[MissionItem, ...]:
    """`n` items from the builder: waypoints, holds and camera work with fractional durations."""
    frame = Frame(
        origin_lat=LAT,
        origin_lon=LON,
        home=Waypoint(name="base", east=0, north=0),
        altitude=kind_of(kind).cruise_altitude + 0.015,
    )
    steps: list = []
    for i in range(1, 10 * n):
        items = build_items(kind_of(kind), steps, frame)
        if len(items) == n:
            return items
        if len(items) <= n - 2 and i % 5 == 0:
            steps.append(Work(ref=f"p:{i}", services={"cam_ir": 1}, duration=1.37 * i))  # 2 items
        elif i % 7 == 0:
            steps.append(Hold(ref=f"t:{i}"))
        else:
            steps.append(Goto(ref=f"p:go{i}", way=(Waypoint(name=f"w{i}", east=3.7 * i, north=-2.1 * i),)))
    raise AssertionError("no mission of that size")


@pytest.mark.parametrize("kind", KINDS)
def test_a_planned_mission_uploads_verifies_is_rewritten_in_part_and_cleared(netns, kind):
    v = vehicle(kind)
    items = fleet_plan().items[NAME_OF[kind]]
    loiter = next(it.seq for it in items if it.command == C.MAV_CMD_NAV_LOITER_TIME)
    way = next(it.seq for it in items if it.command == C.MAV_CMD_NAV_WAYPOINT and it.seq > 0)

    async def body(fleet):
        async with open_link(v.url) as link:
            await link.vehicles.wait_ready(v.sysid, timeout=READY)
            stats = await link.mission.upload(v.sysid, items)
            assert stats.items == len(items) and not stats.confirmed_by_download
            got = await link.mission.verify(v.sysid, items)
            assert len(got) == len(items) and model_differences(items, got) == []
            assert got[0].command == C.MAV_CMD_NAV_WAYPOINT  # the vehicle's home

            # one item, then two side by side, rewritten in place (MISSION_WRITE_PARTIAL_LIST)
            longer = replace(items[loiter], param1=7.5)
            await link.mission.write_partial(v.sysid, [longer])
            now = list(items)
            now[loiter] = longer
            await link.mission.verify(v.sysid, now)
            moved = [replace(items[way], x=items[way].x + 2e-4), replace(items[way + 1], z=items[way + 1].z + 0.07)]
            await link.mission.write_partial(v.sysid, moved)
            now[way : way + 2] = moved
            got = await link.mission.verify(v.sysid, now)
            assert model_differences(now, got) == [] and got[loiter].param1 == 7.0  # whole seconds

            await link.mission.clear(v.sysid)
            assert await link.mission.download(v.sysid) == ()

            big = long_mission(kind)
            assert {it.command for it in big} >= {
                C.MAV_CMD_NAV_WAYPOINT,
                C.MAV_CMD_NAV_LOITER_TIME,
                C.MAV_CMD_NAV_LOITER_UNLIM,
                C.MAV_CMD_DO_DIGICAM_CONTROL,
            }
            stats = await link.mission.upload(v.sysid, big)
            got = await link.mission.verify(v.sysid, big)
            return stats, len(got), model_differences(big, got)

    stats, held, diffs = beside_sitl(netns, [v], body)
    assert (stats.items, held, diffs) == (100, 100, [])


# every command the builder emits, and the others vehicles/kinds/base.py allows, with awkward values
SERVICES = {
    "cam": ServiceAction(command=C.MAV_CMD_DO_DIGICAM_CONTROL, params=(0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0)),
    "relay": ServiceAction(
        command=C.MAV_CMD_DO_SET_RELAY, params=(1.0, 1.0, None, None), end_params=(1.0, 0.0, None, None)
    ),
    "servo": ServiceAction(
        command=C.MAV_CMD_DO_SET_SERVO, params=(9.9, 1500.7, None, None), end_params=(300.0, -1500.7, None, None)
    ),
    "speed": ServiceAction(
        command=C.MAV_CMD_DO_CHANGE_SPEED, params=(1.0, 7.25, -1.0, None), end_params=(-1.0, 1e-9, 3.333333, -1.0)
    ),
    "delay": ServiceAction(
        command=C.MAV_CMD_CONDITION_DELAY, params=(3.3, 4.0, None, None), end_params=(-3.3, None, None, None)
    ),
    "navdelay": ServiceAction(
        command=C.MAV_CMD_NAV_DELAY, params=(-1.0, 12.6, 30.0, -5.0), end_params=(7.125, 200.0, -200.0, 128.0)
    ),
    "jump": ServiceAction(command=C.MAV_CMD_DO_JUMP, params=(2.0, -1.0, None, None), end_params=(3.9, 2.6, None, None)),
    "shoot": ServiceAction(
        command=C.MAV_CMD_IMAGE_START_CAPTURE, params=(0.0, 2.5, 10.0, None), end_params=(-1.0, -2.5, -10.0, 70000.0)
    ),
    "digicam": ServiceAction(command=C.MAV_CMD_DO_DIGICAM_CONTROL, params=(1.5, 256.0, -3.7, 300.0, 1.7, 7.0, 3.0)),
}
R, RI, G, GI, T, M = (
    C.MAV_FRAME_GLOBAL_RELATIVE_ALT,
    C.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
    C.MAV_FRAME_GLOBAL,
    C.MAV_FRAME_GLOBAL_INT,
    C.MAV_FRAME_GLOBAL_TERRAIN_ALT,
    C.MAV_FRAME_MISSION,
)
# (command, frame, params, x, y, z), appended by hand: frames and values the builder never uses
BY_HAND = [
    (C.MAV_CMD_NAV_WAYPOINT, RI, (2.7, 1.5, -3.25, 45.5), LAT + 2e-4, LON + 1e-4, 12.345),
    (C.MAV_CMD_NAV_WAYPOINT, GI, (0.0, 0.0, 0.0, None), LAT - 2e-4, LON - 1e-4, -3.333),
    (C.MAV_CMD_NAV_WAYPOINT, T, (300.9, 0.0, 0.0, 0.0), LAT - 2.5e-4, LON - 1.5e-4, 7.77),
    (C.MAV_CMD_NAV_WAYPOINT, R, (-2.5, -1.0, 1e6, 720.0), LAT + 1e-4, LON, -0.005),
    (C.MAV_CMD_NAV_WAYPOINT, R, (70000.4, 0.0, 0.0, 0.0), LAT + 1e-4, LON, 82999.99),
    (C.MAV_CMD_NAV_WAYPOINT, M, (1.0, 0.0, 0.0, 0.0), 435651234.0, 14741234.0, 12.5),
    (C.MAV_CMD_NAV_TAKEOFF, R, (-5.5, None, None, 33.0), LAT + 1e-4, LON, 20.007),
    (C.MAV_CMD_NAV_LOITER_UNLIM, R, (3.0, 4.0, -25.5, 5.0), LAT, LON + 3e-4, 15.555),
    (C.MAV_CMD_NAV_LOITER_UNLIM, GI, (None, None, -70000.5, None), LAT, LON + 3e-4, 0.1),
    (C.MAV_CMD_NAV_LOITER_TIME, RI, (12.75, 0.0, -10.0, 1.0), LAT, LON + 4e-4, 10.01),
    (C.MAV_CMD_NAV_LOITER_TIME, R, (-12.75, 1.0, 255.5, 0.25), LAT, LON + 4e-4, 10.01),
    (C.MAV_CMD_NAV_LOITER_TIME, M, (65536.5, 0.0, 0.0, -1.0), 435650000.0, 14740000.0, 1.239),
    (C.MAV_CMD_NAV_RETURN_TO_LAUNCH, R, (1.0, 2.0, 3.0, 4.0), LAT, LON, 5.0),
    (C.MAV_CMD_DO_SET_RELAY, R, (-1.0, 2.9, None, None), LAT, LON, 5.0),
    (C.MAV_CMD_CONDITION_DELAY, RI, (1.0, None, None, None), LAT, LON, 5.0),
    (C.MAV_CMD_NAV_LAND, R, (2.5, 0.0, 0.0, -90.5), LAT, LON, 0.0),
    (C.MAV_CMD_NAV_LAND, RI, (-2.5, 3.0, 4.0, None), LAT, LON, -1.239),
]


def every_command(kind: str) -> list[MissionItem]:
    frame = Frame(origin_lat=LAT, origin_lon=LON, home=Waypoint(name="base", east=0, north=0), altitude=12.345)
    ridge = Waypoint(name="ridge", east=90.5, north=-110.25)
    steps = [
        Hold(ref="t:1"),
        Goto(ref="p:go", way=(ridge,)),
        Work(ref="p:w1", services={"cam": 1, "relay": 1, "servo": 1, "speed": 1}, duration=12.75),
        Work(ref="p:w2", services={"delay": 1, "navdelay": 1, "jump": 1, "shoot": 1, "digicam": 1}, duration=0.4),
    ]
    built = list(build_items(kind_of(kind), steps, frame, services=SERVICES, end="rtl"))
    if kind == "copter":  # a copter lands too
        built += build_items(kind_of(kind), [], frame, end="land")[-1:]
    built += [
        MissionItem(seq=0, command=c, frame=f, param1=p[0], param2=p[1], param3=p[2], param4=p[3], x=x, y=y, z=z)
        for c, f, p, x, y, z in BY_HAND
    ]
    return [it.with_seq(i) for i, it in enumerate(built)]


@pytest.mark.parametrize("kind", KINDS)
def test_every_command_reads_back_exactly_as_the_firmware_model_says(netns, kind):
    v = vehicle(kind)
    items = every_command(kind)
    emitted = {it.command for it in items}
    assert emitted >= {
        C.MAV_CMD_NAV_WAYPOINT,
        C.MAV_CMD_NAV_TAKEOFF,
        C.MAV_CMD_NAV_LOITER_UNLIM,
        C.MAV_CMD_NAV_LOITER_TIME,
        C.MAV_CMD_NAV_LAND,
        C.MAV_CMD_NAV_RETURN_TO_LAUNCH,
        C.MAV_CMD_DO_DIGICAM_CONTROL,
        C.MAV_CMD_DO_SET_RELAY,
        C.MAV_CMD_DO_SET_SERVO,
        C.MAV_CMD_DO_CHANGE_SPEED,
        C.MAV_CMD_CONDITION_DELAY,
        C.MAV_CMD_NAV_DELAY,
        C.MAV_CMD_DO_JUMP,
        C.MAV_CMD_IMAGE_START_CAPTURE,
    }
    # the model is not the identity: most items come back changed
    changed = [
        it.seq for it in items if wire_differences(ARDUPILOT.on_wire(it), ARDUPILOT.stored(ARDUPILOT.on_wire(it)))
    ]
    assert len(changed) > len(items) * 2 // 3

    async def body(fleet):
        async with open_link(v.url) as link:
            await link.vehicles.wait_ready(v.sysid, timeout=READY)
            await link.mission.upload(v.sysid, items)
            return await link.mission.download(v.sysid)

    got = beside_sitl(netns, [v], body)
    assert len(got) == len(items)
    assert model_differences(items, got) == []


@pytest.mark.parametrize("kind", KINDS)
def test_verify_names_the_item_another_gcs_changed_behind_our_back(netns, kind):
    v = vehicle(kind)
    items = fleet_plan().items[NAME_OF[kind]]
    way = next(it.seq for it in items if it.command == C.MAV_CMD_NAV_WAYPOINT and it.seq > 0)
    loiter = next(it.seq for it in items if it.command == C.MAV_CMD_NAV_LOITER_TIME)
    other_port = f"tcp://127.0.0.1:{v.port + 2}"  # SITL's SERIAL1: a second ground station's way in

    async def body(fleet):
        async with open_link(v.url) as link, contextlib.AsyncExitStack() as stack:
            await link.vehicles.wait_ready(v.sysid, timeout=READY)
            deadline = time.monotonic() + READY
            while True:  # SITL opens SERIAL1 a moment after SERIAL0's client came
                try:
                    other = await stack.enter_async_context(open_link(other_port, sysid=254))
                    break
                except LinkError:
                    if time.monotonic() > deadline:
                        raise
                    await asyncio.sleep(0.1)
            await other.vehicles.wait_ready(v.sysid, timeout=READY)
            await link.mission.upload(v.sysid, items)
            await link.mission.verify(v.sysid, items)
            errors = []
            await other.mission.write_partial(v.sysid, [replace(items[way], x=items[way].x + 1e-4)])
            with pytest.raises(VerifyFailed) as moved:
                await link.mission.verify(v.sysid, items)
            errors.append(moved.value)
            await link.mission.write_partial(v.sysid, [items[way]])  # put it back
            await link.mission.verify(v.sysid, items)
            await other.mission.write_partial(v.sysid, [replace(items[loiter], param1=items[loiter].param1 + 3)])
            with pytest.raises(VerifyFailed) as longer:
                await link.mission.verify(v.sysid, items)
            errors.append(longer.value)
            return errors

    moved, longer = beside_sitl(netns, [v], body)
    assert moved.sysid == v.sysid and moved.origin == "verify"
    assert f"vehicle {v.sysid} item {way} differs (x/y): uploaded MAV_CMD_NAV_WAYPOINT" in str(moved)
    assert f"vehicle {v.sysid} item {loiter} differs (params): uploaded MAV_CMD_NAV_LOITER_TIME" in str(longer)


def frames(path) -> list:
    log = mavutil.mavlink_connection(str(path))
    out = []
    while (m := log.recv_match()) is not None:
        out.append(m)
    return out


@pytest.mark.parametrize("kind", KINDS)
def test_an_upload_right_after_start_waits_for_the_boot_then_succeeds(netns, kind, tmp_path):
    """`gcs upload` connects as SITL starts; the upload is sent once the heartbeat leaves BOOT/CALIBRATING.

    Speedup 1 here, so that the boot lasts long enough (about 1.5 s from the first heartbeat) to be seen."""
    v = vehicle(kind)
    items = fleet_plan().items[NAME_OF[kind]]
    tlog = tmp_path / "boot.tlog"

    async def body(fleet):
        async with open_link(v.url, tlog=str(tlog)) as link:
            first = await link.vehicles.wait(v.sysid, timeout=READY)
            await link.mission.upload(v.sysid, items)
            await link.mission.verify(v.sysid, items)
            return first.booting

    assert beside_sitl(netns, [v], body, speedup=1.0) is True  # heard while it was still booting
    log = frames(tlog)
    count = next(i for i, m in enumerate(log) if m.get_type() == "MISSION_COUNT")
    beats = [m.system_status for m in log[:count] if m.get_type() == "HEARTBEAT" and m.get_srcSystem() == v.sysid]
    assert beats[0] in (C.MAV_STATE_BOOT, C.MAV_STATE_CALIBRATING) and beats[-1] not in (
        C.MAV_STATE_BOOT,
        C.MAV_STATE_CALIBRATING,
    )
    acks = [m.type for m in log if m.get_type() == "MISSION_ACK" and m.get_srcSystem() == v.sysid]
    assert acks == [C.MAV_MISSION_ACCEPTED]  # no refusal: the wait was enough


@pytest.mark.parametrize("kind", KINDS)
def test_a_booting_vehicle_really_refuses_with_no_space_and_the_upload_retries_it(netns, kind, tmp_path, monkeypatch):
    """ArduPilot answers MISSION_COUNT with NO_SPACE, then "Only 0 items are supported", until its mission
    store is up. On these builds the heartbeat leaves BOOT/CALIBRATING at that same moment, so the wait
    for the boot (test above) never meets the refusal; the retry is for a GCS that cannot tell (a
    heartbeat heard before a reboot, a firmware whose status does not say). Here the link is made not
    to wait for the boot: the real firmware refuses, and the upload retries until it is taken."""
    v = vehicle(kind)
    items = fleet_plan().items[NAME_OF[kind]]
    tlog = tmp_path / "boot.tlog"

    async def body(fleet):
        async with open_link(v.url, tlog=str(tlog)) as link:
            monkeypatch.setattr(link.vehicles, "wait_ready", link.vehicles.wait)  # upload at the first heartbeat
            first = await link.vehicles.wait(v.sysid, timeout=READY)
            await link.mission.upload(v.sysid, items)
            await link.mission.verify(v.sysid, items)
            return first.booting

    assert beside_sitl(netns, [v], body, speedup=1.0) is True
    log = frames(tlog)
    from_vehicle = [m for m in log if m.get_srcSystem() == v.sysid]
    acks = [m.type for m in from_vehicle if m.get_type() == "MISSION_ACK"]
    assert acks[0] == C.MAV_MISSION_NO_SPACE and acks[-1] == C.MAV_MISSION_ACCEPTED
    assert set(acks[:-1]) == {C.MAV_MISSION_NO_SPACE}
    assert "Only 0 items are supported" in [m.text for m in from_vehicle if m.get_type() == "STATUSTEXT"]
    counts = [m for m in log if m.get_type() == "MISSION_COUNT" and m.get_srcSystem() == 255]
    assert len(counts) >= len(acks) >= 2  # refused MISSION_COUNTs, then the one taken


@pytest.mark.parametrize("kind", KINDS)
def test_refusals_name_the_vehicle_the_item_and_the_firmware_s_words(netns, kind):
    v = vehicle(kind)
    items = fleet_plan().items[NAME_OF[kind]]
    # the spec's NaN for "not set", but a finite home: the first NaN is in item 1
    generic = [replace(items[0], param1=0.0, param2=0.0, param3=0.0, param4=0.0), *items[1:]]
    nan_at = next(it for it in generic if None in (it.param1, it.param2, it.param3))
    nan_param = f"param{(nan_at.param1, nan_at.param2, nan_at.param3).index(None) + 1}"
    higher = [items[0], *(replace(it, z=it.z + 1) for it in items[1:3])]
    follow = MissionItem(seq=3, command=C.MAV_CMD_NAV_FOLLOW, param1=0, param2=0, param3=0, param4=0, x=LAT, y=LON)
    unsupported = [*higher, follow, *(replace(it, seq=it.seq + 1, z=it.z + 1) for it in items[3:])]
    too_many = [MissionItem(seq=i, command=C.MAV_CMD_NAV_WAYPOINT, x=LAT, y=LON, z=10.0) for i in range(5000)]

    async def body(fleet):
        out = {}
        async with open_link(v.url) as link:
            await link.vehicles.wait_ready(v.sysid, timeout=READY)
            op = proto.Upload(generic, target=link.vehicles.target(v.sysid), firmware=GENERIC)
            with pytest.raises(MissionRejected) as out["nan"]:
                await link.operations.run(v.sysid, op)
            await link.mission.upload(v.sysid, items)
            with pytest.raises(MissionRejected) as out["unsupported"]:
                await link.mission.upload(v.sysid, unsupported)
            out["held"] = await link.mission.download(v.sysid)
            started = time.monotonic()
            with pytest.raises(MissionRejected) as out["too_many"]:
                await link.mission.upload(v.sysid, too_many)
            out["too_many_s"] = time.monotonic() - started
        return out

    out = beside_sitl(netns, [v], body)
    nan, unsupported_, too_many_ = out["nan"].value, out["unsupported"].value, out["too_many"].value
    assert (nan.sysid, nan.origin, nan.result) == (v.sysid, "upload", f"MAV_MISSION_INVALID_{nan_param.upper()}")
    assert str(nan) == (
        f"vehicle {v.sysid} rejected the mission at item {nan_at.seq} "
        f"({nan_at.command_name.removeprefix('MAV_CMD_')}, serves {nan_at.ref}): "
        f"MAV_MISSION_INVALID_{nan_param.upper()} ({nan_param} = NaN)"
    )
    assert str(unsupported_) == (
        f"vehicle {v.sysid} rejected the mission at item 3 (NAV_FOLLOW): "
        "MAV_MISSION_UNSUPPORTED (command is not supported)"
    )
    # what ArduPilot keeps of a refused upload: the new items before the refused one, over its old mission
    held = out["held"]
    assert len(held) == len(items) and model_differences([*higher, *items[3:]], held) == []
    # a full store says its size just after the ACK; that is no boot, so it is not retried for 30 s
    assert too_many_.result == "MAV_MISSION_NO_SPACE" and out["too_many_s"] < 5.0
    assert re.fullmatch(
        rf"vehicle {v.sysid} rejected the mission: MAV_MISSION_NO_SPACE \(mission items exceed "
        r'storage space\): "Only \d+ items are supported"',
        str(too_many_),
    ), str(too_many_)


FENCE, RALLY = C.MAV_MISSION_TYPE_FENCE, C.MAV_MISSION_TYPE_RALLY
CORNERS = [
    (LAT - 1e-3, LON - 1e-3),
    (LAT - 1e-3, LON + 1.5e-3),
    (LAT + 1.2e-3, LON + 1e-3),
    (LAT + 1e-3, LON - 1.2345678e-3),
]


@pytest.mark.parametrize("kind", KINDS)
def test_what_arducopter_and_ardurover_keep_of_a_fence_and_a_rally_point(netns, kind):
    """Measured for a later issue: a fence comes back in frame 0 without altitude, keeping only param1 (a
    vertex's polygon size, a circle's radius); a rally point keeps its altitude frame (an _INT frame comes
    back without _INT) and whole metres; both come back with autocontinue 0. Each list stays apart."""
    v = vehicle(kind)
    mission = fleet_plan().items[NAME_OF[kind]]
    fence = [
        MissionItem(
            seq=i,
            command=C.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION,
            frame=R,
            param1=4,
            param2=2.5,
            param3=-1.5,
            param4=7.25,
            x=x,
            y=y,
            z=12.345,
            mission_type=FENCE,
        )
        for i, (x, y) in enumerate(CORNERS)
    ]
    fence.append(
        MissionItem(
            seq=4,
            command=C.MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION,
            frame=GI,
            param1=25.7,
            param2=1,
            x=LAT,
            y=LON,
            z=-4.5,
            mission_type=FENCE,
        )
    )
    rally = [
        MissionItem(
            seq=0,
            command=C.MAV_CMD_NAV_RALLY_POINT,
            frame=RI,
            param1=1.5,
            param2=-2,
            param3=3,
            param4=4,
            x=LAT + 5e-4,
            y=LON - 5e-4,
            z=25.678,
            mission_type=RALLY,
        ),
        MissionItem(
            seq=1, command=C.MAV_CMD_NAV_RALLY_POINT, frame=G, x=LAT + 6e-4, y=LON - 6e-4, z=-3.9, mission_type=RALLY
        ),
    ]

    async def body(fleet):
        async with open_link(v.url) as link:
            await link.vehicles.wait_ready(v.sysid, timeout=READY)
            await link.mission.upload(v.sysid, mission)
            await link.mission.upload(v.sysid, fence, mission_type=FENCE)
            await link.mission.upload(v.sysid, rally, mission_type=RALLY)
            got = {t: await link.mission.download(v.sysid, mission_type=t) for t in (FENCE, RALLY)}
            await link.mission.verify(v.sysid, fence)  # as the firmware model keeps them
            await link.mission.verify(v.sysid, rally)
            await link.mission.verify(v.sysid, mission)  # the mission is untouched
            await link.mission.clear(v.sysid, mission_type=FENCE)
            left = [len(await link.mission.download(v.sysid, mission_type=t)) for t in (FENCE, RALLY, 0)]
            return got, left

    got, left = beside_sitl(netns, [v], body)
    want_fence = [
        MissionItem(
            seq=i,
            command=C.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION,
            frame=G,
            param1=4.0,
            param2=0.0,
            param3=0.0,
            param4=0.0,
            x=x,
            y=y,
            z=0.0,
            autocontinue=0,
            mission_type=FENCE,
        )
        for i, (x, y) in enumerate(CORNERS)
    ]
    want_fence.append(
        MissionItem(
            seq=4,
            command=C.MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION,
            frame=G,
            param1=25.7,
            param2=0.0,
            param3=0.0,
            param4=0.0,
            x=LAT,
            y=LON,
            z=0.0,
            autocontinue=0,
            mission_type=FENCE,
        )
    )
    want_rally = [
        MissionItem(
            seq=0,
            command=C.MAV_CMD_NAV_RALLY_POINT,
            frame=R,
            param1=0.0,
            param2=0.0,
            param3=0.0,
            param4=0.0,
            x=LAT + 5e-4,
            y=LON - 5e-4,
            z=25.0,
            autocontinue=0,
            mission_type=RALLY,
        ),
        MissionItem(
            seq=1,
            command=C.MAV_CMD_NAV_RALLY_POINT,
            frame=G,
            param1=0.0,
            param2=0.0,
            param3=0.0,
            param4=0.0,
            x=LAT + 6e-4,
            y=LON - 6e-4,
            z=-3.0,
            autocontinue=0,
            mission_type=RALLY,
        ),
    ]
    assert [wire_differences(w, g) for w, g in zip(want_fence, got[FENCE], strict=True)] == [[]] * 5
    assert [wire_differences(w, g) for w, g in zip(want_rally, got[RALLY], strict=True)] == [[]] * 2
    assert left == [0, 2, len(mission)]
