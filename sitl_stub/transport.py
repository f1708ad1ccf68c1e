"""The stub's sockets: link URLs, UDP and TCP endpoints, and per-component encoders.

A link URL in a mission file is the GCS's side; the stub takes the opposite role:

- `udpin://H:P` (the GCS listens on H:P): the stub sends to H:P from its own ephemeral
  UDP port and also answers whoever talks to it;
- `udpout://H:P` (the GCS sends to H:P): the stub binds H:P and answers the addresses
  it hears from;
- `tcp://H:P`: the stub is a TCP server on H:P, as ArduPilot SITL is on 5760.

`udp://H:P` is taken as `udpin://` (MAVSDK's and pymavlink's meaning). Every vehicle
sharing a URL shares one endpoint; the fleet routes by system id. (One module a little over 400 lines:
the URL rules and the three endpoints that follow them are read together.)

Who is the GCS: a UDP endpoint binds each sysid that talks to it to the address it first came
from (`PeerBindings`); on `udpin` the URL's own address is the GCS's, always. A frame claiming a
bound sysid from another address is ignored (and logged once), so a third socket cannot wipe a
mission by speaking as the GCS. Only bound addresses are sent to: an address that never sent a
valid frame gets nothing and costs nothing (no table per source port).

Signing (`Signing`): timestamps from the clock, and one table of (link id, sysid, compid) ->
last timestamp for the whole fleet, so a signed frame replayed later, from any address, is refused.
"""

from __future__ import annotations

import asyncio
import hashlib
import hmac
import ipaddress
import logging
import time
from collections.abc import Callable
from dataclasses import dataclass

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from sitl_stub.faults import StubConfigError

log = logging.getLogger("sitl_stub.transport")

MAX_UDP_PEERS = 8  # sysids (GCSs) a UDP endpoint keeps an address for, and so sends to
REBIND_QUIET_S = 3.0  # a sysid's address may move once the bound one has been silent this long
SIGNING_EPOCH = 1420070400  # 2015-01-01, MAVLink 2 signing's time origin
NEW_STREAM_WINDOW = 60 * 100_000  # a stream never seen may be one minute behind us, no more (10 µs units)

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
    return max(int(((time.time() if now is None else now) - SIGNING_EPOCH) * 100_000), 0)


class Signing:
    """The stub's MAVLink 2 signing: one key, our timestamps, and the streams heard (shared by every
    endpoint and encoder of a fleet).

    Outgoing timestamps come from `clock` (wall seconds) and never repeat or go back. An incoming
    signed frame is accepted if its signature verifies and its timestamp is newer than the last one
    of its (link id, sysid, compid) stream; a stream never seen may be up to one minute behind our
    own timestamp. Streams change only after the signature verified.
    """

    def __init__(self, key: bytes, *, clock: Callable[[], float] = time.time, link_id: int = 0) -> None:
        if len(key) != 32:
            raise ValueError("a MAVLink 2 signing key is 32 bytes")
        self.key, self.link_id, self._clock = key, link_id, clock
        self._last = 0
        self._streams: dict[tuple[int, int, int], int] = {}

    def now(self) -> int:
        return max(self._last, signing_timestamp(self._clock()))

    def next_timestamp(self) -> int:
        ts = max(self._last + 1, signing_timestamp(self._clock()))
        self._last = ts
        return ts

    def check(self, frame: bytes, sysid: int, compid: int) -> str | None:
        """None if the frame is accepted, else why not: unsigned, bad signature, replay, too old."""
        if len(frame) < 13 + 12 or frame[0] != mavlink.PROTOCOL_MARKER_V2 or not frame[2] & 0x01:
            return "unsigned"
        if not hmac.compare_digest(hashlib.sha256(self.key + frame[:-6]).digest()[:6], frame[-6:]):
            return "bad signature"
        ts = int.from_bytes(frame[-12:-6], "little")
        stream = (frame[-13], sysid, compid)
        last = self._streams.get(stream)
        if last is not None and ts <= last:
            return "replay"
        if last is None and ts + NEW_STREAM_WINDOW < self.now():
            return "too old"
        self._streams[stream] = ts
        self._last = max(self._last, ts)
        return None


def make_parser(key: bytes | None = None) -> mavlink.MAVLink:
    """A pymavlink decoder (robust parsing). With a key it checks signatures pymavlink's way, per
    decoder; the stub's endpoints do not use that (see `Signing`), test peers may."""
    mav = mavlink.MAVLink(None, 0, 0)
    mav.robust_parsing = True
    if key is not None:
        mav.signing.secret_key = key
    return mav


class Encoder:
    """Packs messages as one (sysid, compid) with its own sequence numbers, signed when given a key."""

    def __init__(self, sysid: int, compid: int, key: bytes | None = None, *, signing: Signing | None = None) -> None:
        self._mav = mavlink.MAVLink(None, sysid, compid)
        self._signing = signing if signing is not None else (Signing(key) if key is not None else None)
        if self._signing is not None:
            self._mav.signing.secret_key = self._signing.key
            self._mav.signing.sign_outgoing = True
            self._mav.signing.link_id = self._signing.link_id

    def encode(self, msg: mavlink.MAVLink_message) -> bytes:
        """Bytes of `msg` as sent by this component (advances the sequence number)."""
        if self._signing is not None:
            # pymavlink would count on from the encoder's creation (and fall behind the clock)
            self._mav.signing.timestamp = self._signing.next_timestamp()
        buf = msg.pack(self._mav)
        self._mav.seq = (self._mav.seq + 1) % 256
        return bytes(buf)


class PeerBindings:
    """For each sysid that talks to a UDP endpoint, the one address it speaks from.

    The first address a sysid is heard from is bound (`fixed`, the GCS's address on a udpin URL, is
    bound to whatever sysid it speaks with, always). A bound sysid from another address is ignored,
    unless the bound address has been silent for `quiet` seconds: a GCS restarted on a udpout link
    comes back from a new source port, and unsigned MAVLink cannot tell it from anyone else (signing
    can: with a key, only key holders get this far). At most `limit` sysids are bound; when full, a
    new one takes the place of the quietest binding that has been silent `quiet` seconds, else waits.
    """

    def __init__(
        self,
        fixed: tuple | None,
        *,
        quiet: float = REBIND_QUIET_S,
        limit: int = MAX_UDP_PEERS,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        self.fixed, self.quiet, self.limit, self._clock = fixed, quiet, limit, clock
        self._bound: dict[int, tuple] = {}
        self._heard: dict[int, float] = {}
        self._warned: dict[int, tuple] = {}  # sysid -> the claimant last logged (once each)
        self.ignored = 0  # frames from an address claiming a sysid bound elsewhere
        self.addresses: tuple = () if fixed is None else (fixed,)

    def bound(self, sysid: int) -> tuple | None:
        return self._bound.get(sysid)

    def admit(self, sysid: int, addr: tuple) -> bool:
        """True if a frame of `sysid` from `addr` is to be used (binding it if need be)."""
        bound = self._bound.get(sysid)
        now = self._clock()
        if bound == addr:
            self._heard[sysid] = now
            return True
        if bound is None or addr == self.fixed or (bound != self.fixed and now - self._heard[sysid] >= self.quiet):
            if bound is None and len(self._bound) >= self.limit and not self._evict(now):
                self.ignored += 1
                return False
            if bound is not None:
                log.info(
                    "sysid %d now speaks from %s (was %s, silent for %.1f s)",
                    sysid,
                    addr,
                    bound,
                    now - self._heard[sysid],
                )
            self._bound[sysid], self._heard[sysid] = addr, now
            self._warned.pop(sysid, None)
            self.addresses = tuple(
                dict.fromkeys(([self.fixed] if self.fixed is not None else []) + list(self._bound.values()))
            )
            return True
        self.ignored += 1
        if self._warned.get(sysid) != addr:
            self._warned[sysid] = addr
            log.warning("ignoring frames claiming sysid %d from %s: it is bound to %s", sysid, addr, bound)
        return False

    def _evict(self, now: float) -> bool:
        quiet = [
            (self._heard[s], s)
            for s, a in self._bound.items()
            if a != self.fixed and now - self._heard[s] >= self.quiet
        ]
        if not quiet:
            return False
        _, sysid = min(quiet)
        del self._bound[sysid], self._heard[sysid]
        return True


class Endpoint:
    """One socket (or TCP server) shared by the vehicles on one link URL."""

    def __init__(self, link: LinkUrl, receiver: Receiver, signing: Signing | None) -> None:
        self.link = link
        self._receiver = receiver
        self._signing = signing
        self._parsers: dict[object, mavlink.MAVLink] = {}  # stream peers (TCP connections) only
        self._datagrams = make_parser()  # one for every UDP peer: nothing spans datagrams
        self.rejected = 0  # packets that failed CRC or signature checks
        self.refused: dict[str, int] = {}  # signing refusals by reason (unsigned, bad signature, replay…)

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

    def _admit(self, msg: mavlink.MAVLink_message, peer: object) -> bool:
        """Whether a decoded (and, with a key, verified) message is to be used: UDP checks its sender."""
        return True

    def _feed(self, peer: object, data: bytes, *, datagram: bool = False) -> None:
        if datagram:
            # A UDP packet never continues in the next datagram: start each one afresh, so
            # a junk header cannot swallow the packets after it.
            parser = self._datagrams
            parser.buf, parser.buf_index, parser.have_prefix_error = bytearray(), 0, False
            parser.expected_length = mavlink.HEADER_LEN_V1 + 2
        else:
            parser = self._parsers.get(peer)
            if parser is None:
                parser = self._parsers[peer] = make_parser()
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
            if self._signing is not None:
                why = self._signing.check(bytes(msg.get_msgbuf()), msg.get_srcSystem(), msg.get_srcComponent())
                if why is not None:
                    self.rejected += 1
                    self.refused[why] = self.refused.get(why, 0) + 1
                    log.debug("refused a %s frame from %s: %s", msg.get_type(), peer, why)
                    continue
                msg._signed = True
            if not self._admit(msg, peer):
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

    def __init__(self, link: LinkUrl, receiver: Receiver, signing: Signing | None) -> None:
        super().__init__(link, receiver, signing)
        self._transport: asyncio.DatagramTransport | None = None
        self._fixed: tuple | None = None
        self.bindings = PeerBindings(None)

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
        self.bindings = PeerBindings(self._fixed)
        self._transport, _ = await loop.create_datagram_endpoint(lambda: self, local_addr=local)

    @property
    def local_address(self) -> tuple[str, int]:
        assert self._transport is not None, "endpoint not open"
        sock = self._transport.get_extra_info("sockname")
        return sock[0], sock[1]

    def datagram_received(self, data: bytes, addr: tuple) -> None:
        self._feed((addr[0], addr[1]), data, datagram=True)

    def _admit(self, msg: mavlink.MAVLink_message, peer: object) -> bool:
        assert isinstance(peer, tuple)  # datagram_received feeds the sender's (host, port)
        return self.bindings.admit(msg.get_srcSystem(), peer)

    def error_received(self, exc: Exception) -> None:
        # ICMP port unreachable while the GCS is not up yet: keep sending, as a radio would.
        log.debug("udp error on %s: %s", self.link.url, exc)

    def send(self, data: bytes) -> None:
        if self._transport is None or self._transport.is_closing():
            return
        for peer in self.bindings.addresses:  # the URL's GCS and the addresses bound to a sysid: no one else
            self._transport.sendto(data, peer)

    def close(self) -> None:
        if self._transport is not None:
            self._transport.close()


class TcpEndpoint(Endpoint):
    """A TCP server; every connected client gets every packet."""

    def __init__(self, link: LinkUrl, receiver: Receiver, signing: Signing | None) -> None:
        super().__init__(link, receiver, signing)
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


def make_endpoint(link: LinkUrl, receiver: Receiver, signing: Signing | None) -> Endpoint:
    """The endpoint class for the link's scheme."""
    cls = TcpEndpoint if link.scheme == "tcp" else UdpEndpoint
    return cls(link, receiver, signing)
