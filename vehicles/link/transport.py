"""The one module that owns sockets and serial ports: byte transports for MAVLink link URLs.

A transport delivers `(data, peer)` to a callback and sends bytes to a peer. `udpout`, `tcp` and
`serial` have exactly one peer (`single_peer`). `udpin` listens and keeps no table of who spoke:
anyone can send a datagram from a new port, so which addresses are worth answering is the link's
decision (the vehicles' bound addresses), and a flood of new source ports costs no memory here.
"""

from __future__ import annotations

import asyncio
import contextlib
import os
import socket
import termios
import tty
from collections.abc import Callable, Hashable
from dataclasses import dataclass
from urllib.parse import urlsplit

from elaia.link_strings import FORMS, canonical_link
from vehicles.link.errors import BadLinkURL, LinkClosed, LinkError

Receiver = Callable[[bytes, Hashable], None]
READ = 65535  # the buffer a stream is read into: hundreds of MAVLink frames at once
SCHEMES = ("udpin", "udpout", "tcp", "tcpin", "serial")


@dataclass(frozen=True, kw_only=True)
class LinkURL:
    """A parsed link URL: udpin://HOST:PORT, udpout://HOST:PORT, tcp://HOST:PORT, tcpin://HOST:PORT,
    serial://DEVICE:BAUD."""

    scheme: str
    host: str = ""
    port: int = 0
    device: str = ""
    baud: int = 0

    def __str__(self) -> str:
        if self.scheme == "serial":
            return f"serial://{self.device}:{self.baud}"
        host = f"[{self.host}]" if ":" in self.host else self.host
        return f"{self.scheme}://{host}:{self.port}"


def parse_url(text: str) -> LinkURL:
    """Parse a link URL or pymavlink's form of it (`udpin:HOST:PORT`, `/dev/ttyUSB0,57600`), raising BadLinkURL
    with what was expected."""
    url = canonical_link(text)
    scheme, sep, rest = url.partition("://")
    if not sep or scheme not in SCHEMES:
        raise BadLinkURL(f"{text!r}: expected a link ({FORMS})", origin="open")
    if scheme == "serial":
        device, _, baud = rest.rpartition(":")
        if not device or not baud.isdigit() or int(baud) <= 0:
            raise BadLinkURL(f"{url!r}: expected serial://DEVICE:BAUD, e.g. serial:///dev/ttyUSB0:57600", origin="open")
        return LinkURL(scheme=scheme, device=device, baud=int(baud))
    try:
        parts = urlsplit(f"x://{rest}")
        host, port = parts.hostname, parts.port
    except ValueError:
        host = port = None
    if not host or port is None or (parts.path not in ("", "/")):
        raise BadLinkURL(f"{url!r}: expected {scheme}://HOST:PORT", origin="open")
    return LinkURL(scheme=scheme, host=host, port=port)


class Transport:
    """Bytes in and out; subclasses own one socket or device."""

    url: LinkURL
    datagram = False  # True when every read holds whole frames (UDP)
    single_peer = True  # False for udpin: the link says where each frame goes

    def __init__(self, url: LinkURL, receiver: Receiver) -> None:
        self.url, self._receiver = url, receiver
        self.closed = False
        self.error: str | None = None

    @property
    def peers(self) -> tuple[Hashable, ...]:
        raise NotImplementedError

    def send(self, data: bytes, peer: Hashable | None = None) -> None:
        """Send to `peer`; None is the one peer of a single-peer transport (nobody on udpin)."""
        raise NotImplementedError

    def close(self) -> None:
        self.closed = True

    @property
    def local_address(self) -> tuple | None:
        return None


class _Datagrams(asyncio.DatagramProtocol):
    def __init__(self, owner: UdpTransport) -> None:
        self.owner = owner
        self.datagram_received = owner._received  # type: ignore[method-assign]  # one call less per datagram: this is the upload's hot path

    def error_received(self, exc: Exception) -> None:
        # ICMP port unreachable when the peer is not up yet: harmless for MAVLink, keep listening.
        self.owner.error = str(exc)


class UdpTransport(Transport):
    """udpin: listen, send where the link says; udpout: send to one address, accept only its replies
    (a connected socket: the kernel drops datagrams from any other address)."""

    datagram = True

    def __init__(self, url: LinkURL, receiver: Receiver) -> None:
        super().__init__(url, receiver)
        self._udp: asyncio.DatagramTransport | None = None
        self._connected = url.scheme == "udpout"  # the socket has its one peer
        self.single_peer = self._connected

    async def open(self) -> None:
        loop = asyncio.get_running_loop()
        try:
            if self.url.scheme == "udpin":
                self._udp, _ = await loop.create_datagram_endpoint(
                    lambda: _Datagrams(self), local_addr=(self.url.host, self.url.port)
                )
            else:
                self._udp, _ = await loop.create_datagram_endpoint(
                    lambda: _Datagrams(self), remote_addr=(self.url.host, self.url.port)
                )
        except OSError as e:
            raise LinkError(f"cannot open {self.url}: {e.strerror or e}", origin="open") from None

    @property
    def local_address(self) -> tuple | None:
        return self._udp.get_extra_info("sockname") if self._udp else None

    @property
    def peers(self) -> tuple[Hashable, ...]:
        return ((self.url.host, self.url.port),) if self._connected else ()

    def _received(self, data: bytes, addr) -> None:
        self._receiver(data, (addr[0], addr[1]))

    def send(self, data: bytes, peer: Hashable | None = None) -> None:
        udp = self._udp
        if udp is None or self.closed:
            return
        if self._connected:
            udp.sendto(data)
        elif peer is not None:
            assert isinstance(peer, tuple)  # a UDP peer is the (host, port) a datagram came from
            udp.sendto(data, peer)

    def close(self) -> None:
        super().close()
        if self._udp is not None:
            self._udp.close()


class _StreamBytes(asyncio.BufferedProtocol):
    """One TCP connection, read into one reused buffer and each read handed to the link in the callback that read
    it. A StreamReader puts a task wake-up (a second turn of the loop) between the socket and our reply, and
    ArduPilot SITL takes the next item in the loop pass that asked for it only when the reply is back within
    about 0.1 ms (docs/benchmarks.md, "Link: where a round trip's time goes")."""

    def __init__(self, owner: _Stream) -> None:
        self.owner = owner
        self.conn: asyncio.Transport | None = None
        self._buf = bytearray(READ)
        self._view = memoryview(self._buf)

    def connection_made(self, transport: asyncio.BaseTransport) -> None:
        assert isinstance(transport, asyncio.Transport)
        self.conn = transport
        self.owner._attach(self)

    def get_buffer(self, sizehint: int) -> memoryview:
        return self._view

    def buffer_updated(self, nbytes: int) -> None:
        self.owner._receiver(bytes(self._view[:nbytes]), self.owner.PEER)

    def connection_lost(self, exc: Exception | None) -> None:
        self.owner._lost(self, exc)


class _Stream(Transport):
    """A TCP stream, its one peer the connection of the moment (what is sent while there is none is dropped).
    asyncio turns Nagle off (TCP_NODELAY) on every TCP socket it makes: each frame leaves in its own segment."""

    PEER = "tcp"

    def __init__(self, url: LinkURL, receiver: Receiver) -> None:
        super().__init__(url, receiver)
        self._conn: _StreamBytes | None = None
        self.connects = 0

    @property
    def peers(self) -> tuple[Hashable, ...]:
        return (self.PEER,)

    @property
    def socket(self) -> socket.socket | None:
        """The connection's socket (None while there is none)."""
        return self._conn.conn.get_extra_info("socket") if self._conn is not None and self._conn.conn else None

    def send(self, data: bytes, peer: Hashable | None = None) -> None:
        conn = self._conn.conn if self._conn is not None else None
        if conn is not None and not self.closed:
            conn.write(data)

    def _attach(self, conn: _StreamBytes) -> None:
        if self._conn is not None and self._conn.conn is not None:
            self._conn.conn.close()  # a vehicle that connects again replaces its old connection
        self._conn = conn
        self.connects += 1

    def _lost(self, conn: _StreamBytes, exc: Exception | None) -> None:
        if conn is not self._conn:
            return  # a connection replaced by a newer one
        self._conn = None
        self.error = str(exc) if exc is not None else "the vehicle closed the connection"

    def close(self) -> None:
        super().close()
        if self._conn is not None and self._conn.conn is not None:
            self._conn.conn.close()


class TcpTransport(_Stream):
    """tcp://HOST:PORT as a client (ArduPilot SITL listens on 5760).

    A vehicle that is not listening yet (SITL still starting) is waited for up to CONNECT_WAIT seconds;
    a connection that drops (the autopilot rebooted) is made again in the background, as QGroundControl
    and MAVProxy do, while what is sent meanwhile is dropped, as a radio out of range would.
    """

    PEER = "tcp"
    CONNECT_WAIT = 5.0
    RECONNECT_EVERY = 1.0

    def __init__(self, url: LinkURL, receiver: Receiver, connect_wait: float | None = None) -> None:
        super().__init__(url, receiver)
        self._reconnect_task: asyncio.Task | None = None
        self.connect_wait = self.CONNECT_WAIT if connect_wait is None else connect_wait

    async def _connect(self) -> None:
        await asyncio.get_running_loop().create_connection(lambda: _StreamBytes(self), self.url.host, self.url.port)

    async def open(self) -> None:
        loop = asyncio.get_running_loop()
        deadline = loop.time() + self.connect_wait
        while True:
            try:
                await self._connect()
                return
            except OSError as e:
                if loop.time() >= deadline:
                    raise LinkError(
                        f"cannot connect to {self.url} within {self.connect_wait:g} s: {e.strerror or e}", origin="open"
                    ) from None
                await asyncio.sleep(0.2)

    def _lost(self, conn: _StreamBytes, exc: Exception | None) -> None:
        super()._lost(conn, exc)
        if not self.closed and self._conn is None:
            self._reconnect_task = asyncio.get_running_loop().create_task(self._reconnect())

    async def _reconnect(self) -> None:
        while True:  # until connected, or close() cancels this task
            await asyncio.sleep(self.RECONNECT_EVERY)
            try:
                await self._connect()
                return
            except OSError:
                continue

    def close(self) -> None:
        super().close()
        if self._reconnect_task is not None:
            self._reconnect_task.cancel()


class TcpServerTransport(_Stream):
    """tcpin://HOST:PORT: this GCS listens and the vehicle (a radio bridge, a companion computer) connects; the
    latest connection is the link's one peer, and a dropped one is waited for again."""

    PEER = "tcpin"

    def __init__(self, url: LinkURL, receiver: Receiver) -> None:
        super().__init__(url, receiver)
        self._server: asyncio.Server | None = None

    async def open(self) -> None:
        try:
            self._server = await asyncio.get_running_loop().create_server(
                lambda: _StreamBytes(self), self.url.host, self.url.port
            )
        except OSError as e:
            raise LinkError(f"cannot listen on {self.url}: {e.strerror or e}", origin="open") from None

    @property
    def local_address(self) -> tuple | None:
        return self._server.sockets[0].getsockname() if self._server and self._server.sockets else None

    def close(self) -> None:
        super().close()
        if self._server is not None:
            self._server.close()


_BAUDS = {
    b: getattr(termios, f"B{b}")
    for b in (9600, 19200, 38400, 57600, 115200, 230400, 460800, 500000, 921600, 1000000, 1500000, 2000000)
    if hasattr(termios, f"B{b}")
}


class SerialTransport(Transport):
    """serial://DEVICE:BAUD on a raw, non-blocking file descriptor watched by the event loop."""

    PEER = "serial"

    def __init__(self, url: LinkURL, receiver: Receiver) -> None:
        super().__init__(url, receiver)
        self._fd: int | None = None
        self._pending = bytearray()

    async def open(self) -> None:
        if self.url.baud not in _BAUDS:
            raise BadLinkURL(f"{self.url}: unsupported baud rate (one of {', '.join(map(str, _BAUDS))})", origin="open")
        try:
            fd = os.open(self.url.device, os.O_RDWR | os.O_NOCTTY | os.O_NONBLOCK)
        except OSError as e:
            raise LinkError(f"cannot open {self.url.device}: {e.strerror}", origin="open") from None
        try:
            tty.setraw(fd)
            attrs = termios.tcgetattr(fd)
            attrs[4] = attrs[5] = _BAUDS[self.url.baud]  # ispeed, ospeed
            termios.tcsetattr(fd, termios.TCSANOW, attrs)
        except termios.error as e:
            os.close(fd)
            raise LinkError(f"{self.url.device} is not a serial port: {e}", origin="open") from None
        self._fd = fd
        asyncio.get_running_loop().add_reader(fd, self._readable)

    def _readable(self) -> None:
        assert self._fd is not None  # the loop watches the port only while it is open
        try:
            data = os.read(self._fd, 65536)
        except BlockingIOError:
            return
        except OSError as e:
            self.error = e.strerror
            data = b""
        if not data:
            self._detach()
            return
        self._receiver(data, self.PEER)

    def _writable(self) -> None:
        self._flush()

    def _flush(self) -> None:
        assert self._fd is not None  # send() and the writer callback flush only an open port
        loop = asyncio.get_running_loop()
        try:
            while self._pending:
                n = os.write(self._fd, self._pending)
                del self._pending[:n]
        except BlockingIOError:
            loop.add_writer(self._fd, self._writable)
            return
        except OSError as e:
            self.error = e.strerror
            self._detach()
            return
        loop.remove_writer(self._fd)

    def _detach(self) -> None:
        if self._fd is None:
            return
        loop = asyncio.get_running_loop()
        loop.remove_reader(self._fd)
        loop.remove_writer(self._fd)
        with contextlib.suppress(OSError):
            os.close(self._fd)
        self._fd = None
        self.closed = True

    @property
    def peers(self) -> tuple[Hashable, ...]:
        return (self.PEER,)

    def send(self, data: bytes, peer: Hashable | None = None) -> None:
        if self._fd is None:
            return
        self._pending += data
        self._flush()

    def close(self) -> None:
        self._detach()
        super().close()


async def open_transport(url: str | LinkURL, receiver: Receiver, *, connect_wait: float | None = None) -> Transport:
    """Open the transport for a link URL; raises BadLinkURL or LinkError. `connect_wait`: seconds a tcp link
    keeps trying to connect to a vehicle not listening yet (default TcpTransport.CONNECT_WAIT)."""
    parsed = parse_url(url) if isinstance(url, str) else url
    cls = {
        "udpin": UdpTransport,
        "udpout": UdpTransport,
        "tcp": TcpTransport,
        "tcpin": TcpServerTransport,
        "serial": SerialTransport,
    }[parsed.scheme]
    transport = TcpTransport(parsed, receiver, connect_wait) if cls is TcpTransport else cls(parsed, receiver)
    await transport.open()
    return transport


__all__ = ["LinkClosed", "LinkURL", "Transport", "open_transport", "parse_url"]
