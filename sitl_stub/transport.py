"""The stub's sockets: link URLs, UDP and TCP endpoints, and per-component encoders.

A link URL in a mission file is the GCS's side; the stub takes the opposite role:

- `udpin://H:P` (the GCS listens on H:P): the stub sends to H:P from its own ephemeral
  UDP port and also answers whoever talks to it;
- `udpout://H:P` (the GCS sends to H:P): the stub binds H:P and answers the addresses
  it hears from;
- `tcp://H:P`: the stub is a TCP server on H:P, as ArduPilot SITL is on 5760.

`udp://H:P` is taken as `udpin://` (MAVSDK's and pymavlink's meaning). Every vehicle
sharing a URL shares one endpoint; the fleet routes by system id.
"""

from __future__ import annotations

import asyncio
import ipaddress
import logging
import time
from collections import OrderedDict
from collections.abc import Callable
from dataclasses import dataclass

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from sitl_stub.faults import StubConfigError

log = logging.getLogger("sitl_stub.transport")

MAX_UDP_PEERS = 8  # addresses a bound endpoint answers to, most recent first
SIGNING_EPOCH = 1420070400  # 2015-01-01, MAVLink 2 signing's time origin

Receiver = Callable[["Endpoint", mavlink.MAVLink_message], None]


@dataclass(frozen=True, kw_only=True)
class LinkUrl:
    """A parsed GCS-side link URL and the role the stub takes on it."""

    url: str
    scheme: str  # udpin | udpout | tcp
    host: str
    port: int

    @property
    def stub_role(self) -> str:
        """send (stub sends to host:port), bind (stub binds host:port) or tcp-server."""
        return {"udpin": "send", "udpout": "bind", "tcp": "tcp-server"}[self.scheme]


def parse_link(url: str) -> LinkUrl:
    """Parse `udpin://H:P`, `udpout://H:P`, `udp://H:P` or `tcp://H:P` (H may be `[::1]`)."""
    if not isinstance(url, str) or "://" not in url:
        raise StubConfigError(f"link {url!r}: expected udpin://HOST:PORT, udpout://HOST:PORT or tcp://HOST:PORT")
    scheme, rest = url.split("://", 1)
    scheme = {"udp": "udpin", "tcpin": "tcp"}.get(scheme, scheme)
    if scheme not in ("udpin", "udpout", "tcp"):
        raise StubConfigError(f"link {url!r}: unknown scheme {scheme!r} (udpin, udpout or tcp)")
    if rest.startswith("["):
        host, _, port_s = rest[1:].partition("]")
        port_s = port_s.removeprefix(":")
    else:
        host, _, port_s = rest.rpartition(":")
    try:
        port = int(port_s)
    except ValueError:
        raise StubConfigError(f"link {url!r}: port must be a number") from None
    if not 0 <= port <= 65535:
        raise StubConfigError(f"link {url!r}: port must be 0..65535")
    host = host or "127.0.0.1"
    if host == "localhost":
        host = "127.0.0.1"
    if scheme == "udpin" and port == 0:
        raise StubConfigError(f"link {url!r}: the stub sends to this port, it cannot be 0")
    return LinkUrl(url=url, scheme=scheme, host=host, port=port)


def signing_timestamp(now: float | None = None) -> int:
    """MAVLink 2 signing timestamp (10 µs units since 2015-01-01) for wall time `now`."""
    return int(((time.time() if now is None else now) - SIGNING_EPOCH) * 100_000)


def make_parser(key: bytes | None) -> mavlink.MAVLink:
    """A decoder; with a key it rejects unsigned and wrongly signed packets."""
    mav = mavlink.MAVLink(None, 0, 0)
    mav.robust_parsing = True
    if key is not None:
        mav.signing.secret_key = key
    return mav


class Encoder:
    """Packs messages as one (sysid, compid) with its own sequence numbers."""

    def __init__(self, sysid: int, compid: int, key: bytes | None = None) -> None:
        self._mav = mavlink.MAVLink(None, sysid, compid)
        if key is not None:
            self._mav.signing.secret_key = key
            self._mav.signing.sign_outgoing = True
            self._mav.signing.timestamp = signing_timestamp()

    def encode(self, msg: mavlink.MAVLink_message) -> bytes:
        """Bytes of `msg` as sent by this component (advances the sequence number)."""
        buf = msg.pack(self._mav)
        self._mav.seq = (self._mav.seq + 1) % 256
        return bytes(buf)


class Endpoint:
    """One socket (or TCP server) shared by the vehicles on one link URL."""

    def __init__(self, link: LinkUrl, receiver: Receiver, key: bytes | None) -> None:
        self.link = link
        self._receiver = receiver
        self._key = key
        self._parsers: dict[object, mavlink.MAVLink] = {}
        self.rejected = 0  # packets that failed CRC or signature checks

    @property
    def local_address(self) -> tuple[str, int]:
        """The address the stub's socket is bound to (useful with port 0)."""
        raise NotImplementedError

    async def open(self) -> None:
        """Create the socket or server."""
        raise NotImplementedError

    def send(self, data: bytes) -> None:
        """Send one packet to every peer."""
        raise NotImplementedError

    def close(self) -> None:
        """Close the socket and every connection."""
        raise NotImplementedError

    async def wait_closed(self) -> None:
        """Wait until every connection has ended (after `close`)."""
        return

    def _feed(self, peer: object, data: bytes, *, datagram: bool = False) -> None:
        parser = self._parsers.get(peer)
        if parser is None:
            parser = self._parsers[peer] = make_parser(self._key)
        elif datagram:
            # A UDP packet never continues in the next datagram: start each one afresh, so
            # a junk header cannot swallow the packets after it. Signing state is kept.
            fresh = make_parser(None)
            fresh.signing = parser.signing
            parser = self._parsers[peer] = fresh
        try:
            msgs = parser.parse_buffer(data) or []
        except mavlink.MAVError as exc:
            # robust_parsing turns most errors into bad_data; anything left is garbage too
            log.debug("undecodable packet from %s: %s", peer, exc)
            self.rejected += 1
            return
        if datagram and parser.buf_len() > 0:
            self.rejected += 1  # a truncated packet at the end of the datagram
        for msg in msgs:
            if isinstance(msg, mavlink.MAVLink_bad_data):
                self.rejected += 1
                continue
            if isinstance(msg, mavlink.MAVLink_unknown):
                continue
            self._receiver(self, msg)


def _loopback_for(host: str) -> str:
    try:
        ip = ipaddress.ip_address(host)
    except ValueError:
        return "0.0.0.0"
    if ip.is_loopback or ip.is_unspecified:
        return "::1" if ip.version == 6 else "127.0.0.1"
    return "::" if ip.version == 6 else "0.0.0.0"


class UdpEndpoint(Endpoint, asyncio.DatagramProtocol):
    """UDP: either sends to the GCS's port (udpin) or binds the port the GCS sends to."""

    def __init__(self, link: LinkUrl, receiver: Receiver, key: bytes | None) -> None:
        super().__init__(link, receiver, key)
        self._transport: asyncio.DatagramTransport | None = None
        self._peers: OrderedDict[tuple, None] = OrderedDict()
        self._fixed: tuple | None = None

    async def open(self) -> None:
        loop = asyncio.get_running_loop()
        if self.link.stub_role == "send":
            host = self.link.host
            if host in ("0.0.0.0", "::"):
                host = "::1" if host == "::" else "127.0.0.1"  # a GCS on 'any' is reachable here
            self._fixed = (host, self.link.port)
            local = (_loopback_for(host), 0)
        else:
            local = (self.link.host, self.link.port)
        self._transport, _ = await loop.create_datagram_endpoint(lambda: self, local_addr=local)

    @property
    def local_address(self) -> tuple[str, int]:
        assert self._transport is not None, "endpoint not open"
        sock = self._transport.get_extra_info("sockname")
        return sock[0], sock[1]

    def datagram_received(self, data: bytes, addr: tuple) -> None:
        if addr != self._fixed:
            self._peers[addr] = None
            self._peers.move_to_end(addr)
            while len(self._peers) > MAX_UDP_PEERS:
                self._peers.popitem(last=False)
        self._feed(addr, data, datagram=True)

    def error_received(self, exc: Exception) -> None:
        # ICMP port unreachable while the GCS is not up yet: keep sending, as a radio would.
        log.debug("udp error on %s: %s", self.link.url, exc)

    def send(self, data: bytes) -> None:
        if self._transport is None or self._transport.is_closing():
            return
        if self._fixed is not None:
            self._transport.sendto(data, self._fixed)
        for peer in self._peers:
            self._transport.sendto(data, peer)

    def close(self) -> None:
        if self._transport is not None:
            self._transport.close()


class TcpEndpoint(Endpoint):
    """A TCP server; every connected client gets every packet."""

    def __init__(self, link: LinkUrl, receiver: Receiver, key: bytes | None) -> None:
        super().__init__(link, receiver, key)
        self._server: asyncio.Server | None = None
        self._writers: set[asyncio.StreamWriter] = set()
        self._tasks: set[asyncio.Task] = set()

    async def open(self) -> None:
        self._server = await asyncio.start_server(self._client, self.link.host, self.link.port)

    @property
    def local_address(self) -> tuple[str, int]:
        assert self._server is not None, "endpoint not open"
        sock = self._server.sockets[0].getsockname()
        return sock[0], sock[1]

    async def _client(self, reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
        self._writers.add(writer)
        task = asyncio.current_task()
        if task is not None:
            self._tasks.add(task)
        peer = writer.get_extra_info("peername")
        try:
            while data := await reader.read(4096):
                self._feed(peer, data)
        except (ConnectionError, OSError) as exc:
            log.debug("tcp client %s dropped: %s", peer, exc)
        finally:
            self._writers.discard(writer)
            self._parsers.pop(peer, None)
            if task is not None:
                self._tasks.discard(task)
            writer.close()

    def send(self, data: bytes) -> None:
        for w in list(self._writers):
            if w.is_closing():
                self._writers.discard(w)
                continue
            w.write(data)

    def close(self) -> None:
        if self._server is not None:
            self._server.close()
        # Closing each connection ends its reader loop; cancelling the handler tasks instead
        # makes asyncio's stream callback log a spurious traceback.
        for w in list(self._writers):
            w.close()

    async def wait_closed(self) -> None:
        tasks = list(self._tasks)
        if tasks:
            _, pending = await asyncio.wait(tasks, timeout=2.0)
            for t in pending:
                t.cancel()


def make_endpoint(link: LinkUrl, receiver: Receiver, key: bytes | None) -> Endpoint:
    """The endpoint class for the link's scheme."""
    cls = TcpEndpoint if link.scheme == "tcp" else UdpEndpoint
    return cls(link, receiver, key)
