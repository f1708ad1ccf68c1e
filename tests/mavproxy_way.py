"""Upload mission files to one vehicle the way other tools do, then read every list back: a peer for tests that
shares no code with the GCS. Run in its own process (pymavlink's mavutil picks MAVLink 2 from the environment
at import, a global):

    MAVLINK20=1 python -m tests.mavproxy_way LINK SYSID --wp F.waypoints [--fence F] [--rally F]
    MAVLINK20=1 python -m tests.mavproxy_way LINK SYSID --plan F.plan

`--wp/--fence/--rally` load as MAVProxy's `wp load`, `fence load`, `rally load` do (pymavlink's mavwp loaders,
answered item by item, MISSION_ITEM_INT when asked for it); `--plan` sends a QGroundControl plan as QGC does
(home as item 0 for ArduPilot, `null` as NaN, fence vertices with their polygon's size in param1). Prints JSON:
{"<mission_type>": {"ack": result, "sent": [item...], "got": [item...]}}.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time

os.environ.setdefault("MAVLINK20", "1")

from pymavlink import mavutil, mavwp

M = mavutil.mavlink
FIELDS = ("seq", "frame", "command", "current", "autocontinue", "param1", "param2", "param3", "param4", "x", "y", "z")
DEADLINE = 60.0


def has_location(command: int) -> bool:
    entry = M.enums["MAV_CMD"].get(command)
    return getattr(entry, "has_location", True) if entry is not None else False


def to_int(w, mission_type: int, *, mavproxy: bool):
    """An item as the MISSION_ITEM_INT sent for it: MAVProxy's `wp_to_mission_item_int` (x/y truncated to
    degrees * 1e7 where the command has a location, else raw), QGC's rounded degrees * 1e7."""
    if mavproxy:
        x, y = (int(w.x * 1e7), int(w.y * 1e7)) if has_location(w.command) else (int(w.x), int(w.y))
    else:
        x, y = round(w.x * 1e7), round(w.y * 1e7)
    return M.MAVLink_mission_item_int_message(
        w.target_system,
        w.target_component,
        w.seq,
        w.frame,
        w.command,
        w.current,
        w.autocontinue,
        w.param1,
        w.param2,
        w.param3,
        w.param4,
        x,
        y,
        w.z,
        mission_type,
    )


def row(msg) -> dict:
    return {f: (None if isinstance(v, float) and math.isnan(v) else v) for f in FIELDS for v in [getattr(msg, f)]}


def recv(conn, sysid: int, types: list[str], until: float):
    while time.monotonic() < until:
        msg = conn.recv_match(type=types, blocking=True, timeout=0.5)
        if msg is not None and msg.get_srcSystem() == sysid:
            return msg
    return None


def upload(conn, sysid: int, items: list, mission_type: int) -> int:
    """MISSION_COUNT, then each item asked for (always as MISSION_ITEM_INT, as MAVProxy and QGC send it), until
    the MISSION_ACK; its result (-1: none came)."""
    until = time.monotonic() + DEADLINE
    conn.mav.mission_count_send(sysid, 1, len(items), mission_type)
    last = time.monotonic()
    while time.monotonic() < until:
        msg = recv(conn, sysid, ["MISSION_REQUEST", "MISSION_REQUEST_INT", "MISSION_ACK"], time.monotonic() + 2)
        if msg is None:
            if time.monotonic() - last > 2:  # nothing asked: say the count again, as MAVProxy's retry does
                conn.mav.mission_count_send(sysid, 1, len(items), mission_type)
                last = time.monotonic()
            continue
        if getattr(msg, "mission_type", 0) != mission_type:
            continue
        if msg.get_type() == "MISSION_ACK":
            return msg.type
        last = time.monotonic()
        conn.mav.send(items[msg.seq])
    return -1


def download(conn, sysid: int, mission_type: int) -> list[dict]:
    until = time.monotonic() + DEADLINE
    count = None
    while count is None and time.monotonic() < until:
        conn.mav.mission_request_list_send(sysid, 1, mission_type)
        msg = recv(conn, sysid, ["MISSION_COUNT"], time.monotonic() + 2)
        if msg is not None and msg.mission_type == mission_type:
            count = msg.count
    got: list[dict] = []
    while count is not None and len(got) < count and time.monotonic() < until:
        conn.mav.mission_request_int_send(sysid, 1, len(got), mission_type)
        msg = recv(conn, sysid, ["MISSION_ITEM_INT"], time.monotonic() + 2)
        if msg is not None and msg.seq == len(got) and msg.mission_type == mission_type:
            got.append(row(msg))
    conn.mav.mission_ack_send(sysid, 1, M.MAV_MISSION_ACCEPTED, mission_type)
    return got


def plan_lists(path: str, sysid: int) -> dict[int, list]:
    """A QGC plan's mission, fence and rally items as QGroundControl sends them."""
    with open(path) as f:
        doc = json.load(f)
    mission = doc["mission"]
    ardupilot = mission.get("firmwareType") == M.MAV_AUTOPILOT_ARDUPILOTMEGA

    def item(seq, frame, command, params, autocontinue=1, mission_type=0):
        p = [math.nan if v is None else float(v) for v in params]
        return M.MAVLink_mission_item_message(sysid, 1, seq, frame, command, 0, autocontinue, *p, mission_type)

    items = []
    if ardupilot:
        lat, lon, alt = mission["plannedHomePosition"]
        items.append(item(0, M.MAV_FRAME_GLOBAL, M.MAV_CMD_NAV_WAYPOINT, [0, 0, 0, 0, lat, lon, alt]))
    for raw in mission["items"]:
        items.append(item(len(items), raw["frame"], raw["command"], raw["params"], int(raw["autoContinue"])))
    fence = []
    for poly in doc["geoFence"]["polygons"]:
        cmd = 5001 if poly["inclusion"] else 5002
        for lat, lon in poly["polygon"]:
            fence.append(item(len(fence), M.MAV_FRAME_GLOBAL, cmd, [len(poly["polygon"]), 0, 0, 0, lat, lon, 0], 0, 1))
    for c in doc["geoFence"]["circles"]:
        cmd = 5003 if c["inclusion"] else 5004
        lat, lon = c["circle"]["center"]
        fence.append(item(len(fence), M.MAV_FRAME_GLOBAL, cmd, [c["circle"]["radius"], 0, 0, 0, lat, lon, 0], 0, 1))
    rally = [
        item(i, M.MAV_FRAME_GLOBAL_RELATIVE_ALT, M.MAV_CMD_NAV_RALLY_POINT, [0, 0, 0, 0, *p], 0, 2)
        for i, p in enumerate(doc["rallyPoints"]["points"])
    ]
    return {0: items, 1: fence, 2: rally}


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("link")
    ap.add_argument("sysid", type=int)
    ap.add_argument("--wp")
    ap.add_argument("--fence")
    ap.add_argument("--rally")
    ap.add_argument("--plan")
    args = ap.parse_args()
    lists: dict[int, list] = {}
    if args.plan:
        lists = {t: [to_int(w, t, mavproxy=False) for w in ws] for t, ws in plan_lists(args.plan, args.sysid).items()}
    for mission_type, path, loader in (
        (0, args.wp, mavwp.MAVWPLoader),
        (1, args.fence, mavwp.MissionItemProtocol_Fence),
        (2, args.rally, mavwp.MissionItemProtocol_Rally),
    ):
        if path:
            wp = loader(target_system=args.sysid, target_component=1)
            wp.load(path)
            lists[mission_type] = [to_int(wp.wp(i), mission_type, mavproxy=True) for i in range(wp.count())]
    conn = mavutil.mavlink_connection(args.link, source_system=255, dialect="ardupilotmega")
    until = time.monotonic() + DEADLINE
    while True:  # a user waits for the vehicle to have booted (ArduPilot answers NO_SPACE while it boots)
        hb = recv(conn, args.sysid, ["HEARTBEAT"], until)
        if hb is None:
            print(f"no booted heartbeat from vehicle {args.sysid} on {args.link}", file=sys.stderr)
            return 1
        if hb.system_status not in (M.MAV_STATE_BOOT, M.MAV_STATE_CALIBRATING):
            break
    out = {}
    for mission_type, items in lists.items():
        ack = upload(conn, args.sysid, items, mission_type)
        out[str(mission_type)] = {
            "ack": ack,
            "sent": [row(w) for w in items],
            "got": download(conn, args.sysid, mission_type) if ack == 0 else [],
        }
    print(json.dumps(out))
    return 0


if __name__ == "__main__":
    sys.exit(main())
