"""Private network namespaces for real firmware: SITL and PX4 open ports on every interface, so they only
ever run where loopback is all there is, with the GCS beside them.

- `NetNamespace()` makes one (held by a sleeping `unshare -n` child); `with ns.entered():` moves the
  calling thread into it, and processes started from that thread are born in it;
- `reexec_in_private_netns(argv)` runs a whole command in a fresh one (the demos and the benches do);
- `only_loopback()` is what the fleets check before they start anything.
"""

from __future__ import annotations

import contextlib
import ctypes
import fcntl
import os
import signal
import socket
import struct
import subprocess
import sys
import threading
from collections.abc import Iterator, Sequence
from pathlib import Path

from missions.errors import ElaiaError

_CLONE_NEWNET = 0x40000000
_PR_SET_PDEATHSIG = 1
_IN_NETNS = "ELAIA_IN_PRIVATE_NETNS"


class SitlError(ElaiaError):
    """Real firmware could not be started or reached in its private network namespace."""

    title = "SITL"


def only_loopback() -> bool:
    """Whether the calling thread's network namespace has no interface but loopback."""
    return [name for _, name in socket.if_nameindex()] == ["lo"]


def loopback_up() -> None:
    """Bring `lo` up (a new network namespace starts with it down), without the `ip` command."""
    siocgifflags, siocsifflags, iff_up = 0x8913, 0x8914, 0x1
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        req = struct.pack("16sH14s", b"lo", 0, b"")
        flags = struct.unpack("16sH14s", fcntl.ioctl(s, siocgifflags, req))[1]
        fcntl.ioctl(s, siocsifflags, struct.pack("16sH14s", b"lo", flags | iff_up, b""))


def reexec_in_private_netns(argv: Sequence[str]) -> int:
    """Run `python -m gcs.cli ARGV` in a fresh private network namespace; its exit code."""
    env = {**os.environ, _IN_NETNS: "1"}
    return subprocess.call(["unshare", "-n", sys.executable, "-m", "gcs.cli", *argv], env=env)


def enter_reexec_namespace() -> bool:
    """In a process started by `reexec_in_private_netns`: bring loopback up; True if this is one."""
    if os.environ.get(_IN_NETNS) != "1" or not only_loopback():
        return False
    loopback_up()
    return True


_HOLDER = "import sys, gcs.netns as s; s.loopback_up(); print('ready', flush=True); sys.stdin.read()"


class NetNamespace:
    """A private network namespace with loopback up, alive until `close()`."""

    def __init__(self) -> None:
        self._holder = subprocess.Popen(
            ["unshare", "-n", sys.executable, "-c", _HOLDER],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            text=True,
            cwd=Path(__file__).resolve().parents[1],
        )
        assert self._holder.stdout is not None  # piped
        line = self._holder.stdout.readline()
        if line.strip() != "ready":
            self._holder.kill()
            raise SitlError(f"could not make a private network namespace ({line.strip() or 'unshare -n failed'})")
        self._fd = os.open(f"/proc/{self._holder.pid}/ns/net", os.O_RDONLY)
        self._libc = ctypes.CDLL(None, use_errno=True)

    @contextlib.contextmanager
    def entered(self) -> Iterator[None]:
        """Move the calling thread into the namespace for the block (sockets made there stay there)."""
        home = os.open(f"/proc/self/task/{threading.get_native_id()}/ns/net", os.O_RDONLY)
        try:
            self._setns(self._fd)
            yield
        finally:
            self._setns(home)
            os.close(home)

    def _setns(self, fd: int) -> None:
        if self._libc.setns(fd, _CLONE_NEWNET) != 0:
            err = ctypes.get_errno()
            raise SitlError(f"setns failed: {os.strerror(err)}")

    def close(self) -> None:
        os.close(self._fd)
        if self._holder.poll() is None:
            assert self._holder.stdin is not None  # piped
            self._holder.stdin.close()
            try:
                self._holder.wait(timeout=5)
            except subprocess.TimeoutExpired:
                self._holder.kill()

    def __enter__(self) -> NetNamespace:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def _die_with_parent() -> None:
    ctypes.CDLL(None).prctl(_PR_SET_PDEATHSIG, signal.SIGKILL)
