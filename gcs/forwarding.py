"""`--out URL`: every vehicle's traffic forwarded to another ground station and its frames back to the vehicle
each targets, as MAVProxy's `--out` does; missions that station changes are reported.

Frames go as the bytes that came (a signed frame keeps its signature: the vehicle checks it, not us)."""

from __future__ import annotations

import contextlib
from collections.abc import Callable, Mapping, Sequence
from functools import partial
from typing import Any

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from elaia.link_strings import canonical_link
from vehicles.link import Link
from vehicles.link.mission_watch import MissionChanged, MissionWatch
from vehicles.link.transport import Transport, open_transport


class _Capture:
    """The file pymavlink's parser wants; nothing is written to it."""

    def write(self, data: bytes) -> None:
        pass


def _parser():
    """pymavlink's parser of the other station's frames: no key, so a signed frame is read, not checked."""
    parser = mavlink.MAVLink(_Capture())
    parser.robust_parsing = True
    return parser


class Forwarding:
    """The out links of a run. Its ports: the fleet's links by sysid (where a frame for that vehicle goes)
    and `changed`, told of each mission change by the other station with the out URL it came through."""

    def __init__(
        self,
        urls: Sequence[str],
        links: Mapping[int, Link],
        changed: Callable[[MissionChanged, str], None],
    ) -> None:
        self.urls = [canonical_link(u) for u in urls]
        self.links, self.changed = dict(links), changed
        self.watch = MissionWatch()
        self.outs: dict[str, Transport] = {}
        self._parsers: dict[str, Any] = {}
        self._came_from: dict[int, str] = {}  # the other station's sysid -> the out URL it speaks on
        self.forwarded = self.returned = 0  # frames out to the other stations, frames of theirs to the vehicles

    async def open(self) -> Forwarding:
        for url in self.urls:
            self._parsers[url] = _parser()
            self.outs[url] = await open_transport(url, partial(self._from_out, url))
        for link in {id(lk): lk for lk in self.links.values()}.values():
            link.taps.append(self._from_vehicle)
        return self

    def close(self) -> None:
        for link in {id(lk): lk for lk in self.links.values()}.values():
            with contextlib.suppress(ValueError):
                link.taps.remove(self._from_vehicle)
        for transport in self.outs.values():
            transport.close()

    def _from_vehicle(self, msg) -> None:
        frame = bytes(msg.get_msgbuf())
        for transport in self.outs.values():
            transport.send(frame)
            self.forwarded += 1
        for change in self.watch.from_vehicle(msg):
            self.changed(change, self._came_from.get(change.by, "?"))

    def _from_out(self, url: str, data: bytes, peer) -> None:
        try:
            msgs = self._parsers[url].parse_buffer(data) or []
        except (mavlink.MAVError, ValueError, IndexError, TypeError):
            # pymavlink raises on some malformed frames even in robust mode: a fresh parser, the datagram dropped
            self._parsers[url] = _parser()
            return
        for msg in msgs:
            if msg.get_type() == "BAD_DATA" or isinstance(msg, mavlink.MAVLink_unknown):
                continue
            self._came_from[msg.get_srcSystem()] = url
            self._route(msg)
            for change in self.watch.from_other(msg):
                self.changed(change, url)

    def _route(self, msg) -> None:
        """To the vehicle the frame targets, or to every vehicle (a heartbeat, a broadcast)."""
        frame = bytes(msg.get_msgbuf())
        target = getattr(msg, "target_system", 0)
        if target:
            link = self.links.get(target)
            if link is not None:
                self._send(link, frame, target)
            return
        for link in {id(lk): lk for lk in self.links.values()}.values():
            self._send(link, frame, None)

    def _send(self, link: Link, frame: bytes, sysid: int | None) -> None:
        transport = link.transport
        if transport is None or transport.closed:
            return
        self.returned += 1
        if transport.single_peer:
            transport.send(frame)
            return
        peer = link.peers.address(sysid) if sysid is not None else None
        for p in (peer,) if peer is not None else link.peers.addresses:
            transport.send(frame, p)
