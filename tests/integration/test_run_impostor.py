"""First come must not fly (issue 24, 2): an address claiming vehicle a's sysid before the real vehicle is
heard is bound first; `gcs run` then holds a's upload, says so in a `peer_conflict` record, and uploads to
the address the operator names (stdin `accept a HOST:PORT`). The impostor is sent no mission and nothing
arms it."""

from __future__ import annotations

import signal
import socket
import threading

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from sitl_stub.fleet import StubFleet
from tests.conftest import wait
from tests.harness import GcsRun
from tests.integration.conftest import mission_on_free_port

pytestmark = [pytest.mark.slow, pytest.mark.timeout(150)]
SCALE = 20


class Run(GcsRun):
    time_scale = SCALE
    max_seconds = 120

    def __init__(self, path, tmp) -> None:
        super().__init__(path, tmp, events=False, tlog=False, stdin=True)


class Impostor:
    """A socket heartbeating as a copter of sysid 1 every 0.1 s, keeping every datagram the GCS sends it."""

    def __init__(self, port: int) -> None:
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.settimeout(0.1)
        self.address = f"127.0.0.1:{self.sock.getsockname()[1]}"
        self.got: list[mavlink.MAVLink_message] = []
        self.mav = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
        self.beat = self.mav.heartbeat_encode(
            mavlink.MAV_TYPE_QUADROTOR, mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA, 0, 0, mavlink.MAV_STATE_STANDBY
        ).pack(self.mav)
        self.to, self.stop = ("127.0.0.1", port), threading.Event()
        self.thread = threading.Thread(target=self._run, daemon=True)
        self.thread.start()

    def _run(self) -> None:
        parser = mavlink.MAVLink(None)
        while not self.stop.is_set():
            self.sock.sendto(self.beat, self.to)
            try:
                data = self.sock.recv(65536)
            except (TimeoutError, ConnectionRefusedError):
                continue
            self.got += parser.parse_buffer(data) or []

    def kinds(self) -> set[str]:
        return {m.get_type() for m in list(self.got)}

    def close(self) -> None:
        self.stop.set()
        self.thread.join(5)
        self.sock.close()


def test_two_claimants_of_a_fleet_sysid_hold_its_upload_until_the_operator_names_the_vehicle(tmp_path):
    path, port = mission_on_free_port(tmp_path, "paper.yaml")
    run = Run(path, tmp_path)
    impostor = Impostor(port)
    try:
        wait(lambda: "HEARTBEAT" in impostor.kinds(), what="the GCS bound the impostor (its heartbeat goes there)")
        with StubFleet.from_mission_file(path, speedup=SCALE, ready_after=0.5) as fleet:
            held = run.wait_for(lambda r: r["type"] == "peer_conflict")
            assert held["vehicle"] == "a" and held["sysid"] == 1 and held["bound"] == impostor.address
            real = held["claimant"]
            others = run.wait_for(lambda r: r["type"] == "upload" and r["vehicle"] == "d")
            assert others["ok"]
            assert not [r for r in run.of("upload") if r["vehicle"] == "a"]  # before: a's mission went up
            assert not run.of("started")  # nobody is started while a is held
            run.say(f"accept a {real}")
            accepted = run.wait_for(lambda r: r["type"] == "peer_accepted")
            assert accepted["new"] == f"('127.0.0.1', {real.rsplit(':', 1)[1]})"
            uploaded = run.wait_for(lambda r: r["type"] == "upload" and r["vehicle"] == "a")
            assert uploaded["ok"] and len(fleet.state(1).mission) > 1  # the real vehicle holds it
            run.wait_for(lambda r: r["type"] == "started" and r["vehicle"] == "a")
            run.proc.send_signal(signal.SIGINT)
            run.finish()
    finally:
        impostor.close()
        if run.proc.poll() is None:
            run.kill()
    sent = impostor.kinds()
    assert not sent & {"MISSION_COUNT", "MISSION_ITEM_INT", "MISSION_WRITE_PARTIAL_LIST", "SET_MODE"}, sent
    commands = {m.command for m in impostor.got if m.get_type() == "COMMAND_LONG"}
    assert commands <= {mavlink.MAV_CMD_SET_MESSAGE_INTERVAL}, commands  # its telemetry asked for; never armed
