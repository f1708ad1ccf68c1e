"""Link strings in pymavlink's and MAVProxy's forms (`udpin:H:P`, `tcp:H:P`, `tcpin:H:P`, `/dev/tty…,BAUD`) wherever
a link is named: a mission file's `link:`, `--link` flags, `open_link`; errors name the flag, exit 2."""

from __future__ import annotations

import asyncio
import json
import os
import socket
import subprocess

import pytest

from sitl_stub.fleet import StubFleet
from tests import harness
from tests.conftest import until
from tests.harness import free_port
from tests.integration.conftest import mission_on_free_port
from tests.integration.test_link_transports import heartbeat
from vehicles.link import open_link
from vehicles.link.codec import Encoder

pytestmark = pytest.mark.slow


def gcs(*args: str) -> subprocess.CompletedProcess:
    r = harness.gcs(*args, timeout=120)
    assert "Traceback" not in r.stderr, r.stderr
    return r


def test_upload_reaches_stubs_named_in_pymavlink_form_in_the_file_and_on_the_command_line(tmp_path):
    path, port = mission_on_free_port(tmp_path)
    pymavlink_form = tmp_path / "pymavlink.yaml"
    pymavlink_form.write_text(path.read_text().replace(f"udpin://127.0.0.1:{port}", f"udpin:127.0.0.1:{port}"))
    elsewhere = tmp_path / "elsewhere.yaml"
    elsewhere.write_text(path.read_text().replace(f"127.0.0.1:{port}", "127.0.0.1:9"))
    with StubFleet.from_mission_file(path, speedup=10).run_in_thread():
        for args in (
            [str(pymavlink_form)],
            [str(elsewhere), "--link", f"all=udpin:127.0.0.1:{port}"],
        ):
            r = gcs("upload", *args, "--json", "--wait", "20", "--workers", "1", "--quiet")
            assert r.returncode == 0, r.stderr
            rows = json.loads(r.stdout)
            # one link, in the URL form, for the four vehicles: both forms are the same link
            assert {x["link"] for x in rows} == {f"udpin://127.0.0.1:{port}"} and all(x["ok"] for x in rows)


def test_upload_over_tcp_in_pymavlink_form(tmp_path):
    path, _ = mission_on_free_port(tmp_path)
    port = free_port(socket.SOCK_STREAM)
    with StubFleet.from_mission_file(path, link=f"tcp://127.0.0.1:{port}", speedup=10).run_in_thread():
        r = gcs(
            "upload",
            str(path),
            "--json",
            "--wait",
            "20",
            "--workers",
            "1",
            "--quiet",
            "--link",
            f"all=tcp:127.0.0.1:{port}",
        )
        assert r.returncode == 0, r.stderr
        assert all(x["ok"] for x in json.loads(r.stdout))


@pytest.mark.parametrize(
    ("flag", "message"),
    [
        ("a=udp:127.0.0.1:14550", "gcs: --link a: 'udp:127.0.0.1:14550': say udpin: (this GCS listens) or udpout:"),
        ("a=tcp:127.0.0.1", "gcs: --link a: expected tcp:HOST:PORT or tcp://HOST:PORT, got 'tcp:127.0.0.1'"),
        ("a=radio", "gcs: --link a: expected a link (udpin:HOST:PORT, udpout:HOST:PORT, tcp:HOST:PORT"),
        ("zz=tcp:127.0.0.1:5760", "gcs: --link: no vehicle 'zz'; the fleet is a, b, c, d"),
        ("udpin:127.0.0.1:14550", "gcs: --link: expected NAME=URL, got 'udpin:127.0.0.1:14550'"),
    ],
)
def test_a_bad_link_flag_names_the_flag_not_the_mission_file(tmp_path, flag, message):
    path, _ = mission_on_free_port(tmp_path)
    for command in ("upload", "run"):
        r = gcs(command, str(path), "--link", flag, "--workers", "1", "--quiet")
        assert r.returncode == 2, r.stdout + r.stderr
        assert r.stderr.startswith(message), r.stderr
        assert "invalid mission file" not in r.stderr


def test_a_bad_link_in_the_file_says_both_forms(tmp_path):
    path, port = mission_on_free_port(tmp_path)
    path.write_text(path.read_text().replace(f"udpin://127.0.0.1:{port}", "udpin:127.0.0.1", 1))
    r = gcs("plan", str(path))
    assert r.returncode == 2
    assert "vehicles.a.link: expected udpin:HOST:PORT or udpin://HOST:PORT, got 'udpin:127.0.0.1'" in r.stderr


async def test_tcpin_waits_for_a_vehicle_that_connects_and_again_after_it_drops():
    port = free_port(socket.SOCK_STREAM)
    async with open_link(f"tcpin:127.0.0.1:{port}", heartbeat_interval=0.05) as link:
        for sysid in (21, 22):  # a radio bridge that connects, drops, and connects again as another vehicle
            reader, writer = await asyncio.open_connection("127.0.0.1", port)
            writer.write(heartbeat(Encoder(sysid=sysid, compid=1), mode=4))
            await writer.drain()
            await until(lambda s=sysid: link.registry.get(s) is not None)
            got = await asyncio.wait_for(reader.read(4096), 10)  # the GCS speaks to it over the same connection
            assert got[0] in (0xFD, 0xFE)
            writer.close()
            await writer.wait_closed()
        assert link.transport.connects == 2


async def test_serial_in_mavproxy_form_opens_a_pty():
    master, slave = os.openpty()
    os.set_blocking(master, False)
    try:
        async with open_link(f"{os.ttyname(slave)},57600", heartbeat_interval=0.05) as link:
            assert str(link.transport.url) == f"serial://{os.ttyname(slave)}:57600"
            os.write(master, heartbeat(Encoder(sysid=3, compid=1), mode=10))
            await until(lambda: link.registry.get(3) is not None)
    finally:
        os.close(master)
        os.close(slave)
