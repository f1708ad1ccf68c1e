"""Pilot tests of what a field operator reads, at 80×24 and 120×40: the fleet table's telemetry columns, the
vehicle messages pane, the map's scale, north, homes and tracks, the items with lat/lon and all seven params,
the bottom log, the upload bars, the fault menu and the mission clock."""

from __future__ import annotations

from dataclasses import replace

import pytest
from textual.widgets import OptionList

from gcs.console.app import ConsoleApp
from gcs.console.fault_screen import FaultScreen
from gcs.console.messages_view import MessagesView
from gcs.console.model import EventRow, UploadProgress, VehicleMessage
from gcs.console.upload_panel import LINGER_S, UploadPanel
from gcs.demo_faults import FAULTS, DemoFaults
from tests.conftest import until
from tests.console.console_helpers import RecordingBackend, fixed_state, paper, screen_text

SIZES = [(80, 24), (120, 40)]


def row_of(text: str, name: str) -> list[str]:
    return next(line.split() for line in text.splitlines() if line.split()[:1] == [name])


def fits(text: str, size: tuple[int, int]) -> bool:
    lines = text.splitlines()
    return len(lines) == size[1] and max(len(line) for line in lines) <= size[0]


@pytest.mark.parametrize("size", SIZES)
async def test_the_fleet_table_shows_altitude_speed_gps_and_the_distance_home(size):
    app = ConsoleApp(RecordingBackend(fixed_state()))
    async with app.run_test(size=size) as pilot:
        await pilot.pause()
        text = screen_text(app)
        assert fits(text, size)
        a, d = row_of(text, "a"), row_of(text, "d")
        telemetry = ["ARMED", "81%", "30", "9.8", "3D", "14", "484", "●", "ok", "0.4s", "8/17"]
        if size[0] >= 110:  # room for sysid, kind and the link
            assert a == ["a", "1", "copter", "AUTO", *telemetry, "up", "udpin:14550"]
        else:
            assert a == ["a", "AUTO", *telemetry]
        assert " ".join(d[d.index("HOLD") :]).startswith("HOLD ARMED 64% -0.2 0.0 no fix 4 242 ▲ late 3.5s")
        header = next(line for line in text.splitlines() if line.split()[:1] == ["vehicle"])
        assert all(h in header for h in ("alt m", "speed", "gps", "home m", "heartbeat", "item"))


@pytest.mark.parametrize("size", SIZES)
async def test_the_messages_tab_shows_every_vehicle_message_with_its_vehicle_and_severity(size):
    backend = RecordingBackend(fixed_state())
    app = ConsoleApp(backend)
    async with app.run_test(size=size) as pilot:
        await pilot.press("6")
        await pilot.pause()
        text = screen_text(app)
        assert fits(text, size) and "6 vehicle messages, 2 warnings or worse" in text
        assert "✗ 10:00:02     — a   CRITICAL  PreArm: Need Position Estimate" in text
        assert "  10:00:28   48s a   INFO      Reached command #3" in text
        assert "! 10:00:48   97s d   WARNING   GPS 1: not healthy" in text
        done = VehicleMessage(vehicle="b", severity="NOTICE", text="Mission Complete", time=205.0, clock="10:01:31")
        backend.state = replace(backend.state, messages=(*backend.state.messages, done))
        backend.publish(backend.state)
        await pilot.pause()
        text = screen_text(app)
        assert "7 vehicle messages" in text and "10:01:31  205s b   NOTICE    Mission Complete" in text
        # hundreds more: the pane follows the newest
        flood = tuple(
            VehicleMessage(vehicle="c", severity="INFO", text=f"Mission: {i} WP", time=float(i), clock="10:02:00")
            for i in range(600)
        )
        backend.publish(replace(backend.state, messages=flood[-500:]))
        await pilot.pause()
        log_lines = [line for line in screen_text(app).splitlines() if "Mission: " in line]
        assert log_lines[-1].rstrip().endswith("Mission: 599 WP")
        assert app.query_one(MessagesView).messages[0].text == "Mission: 100 WP"


@pytest.mark.parametrize("size", SIZES)
async def test_the_map_has_a_scale_bar_north_the_homes_and_the_tracks(size):
    app = ConsoleApp(RecordingBackend(fixed_state()))
    async with app.run_test(size=size) as pilot:
        await pilot.press("2")
        await pilot.pause()
        app.clear_notifications()
        await pilot.pause()
        text = screen_text(app)
        assert fits(text, size)
        assert "↑N" in text and "⌂ base" in text and text.count("•") > 20
        bar = next(line for line in text.splitlines() if line.startswith("├"))
        assert bar.split("┤")[1].split()[:2] in (["100", "m"], ["200", "m"])
        assert "• track" in text and "⌂ home" in text


async def test_the_items_tab_shows_lat_lon_and_all_seven_params():
    app = ConsoleApp(RecordingBackend(fixed_state()))
    async with app.run_test(size=(120, 40)) as pilot:
        await pilot.press("4")
        await pilot.pause()
        text = screen_text(app)
        header = next(line for line in text.splitlines() if "command" in line).split()
        assert header[:10] == ["seq", "command", "p1", "p2", "p3", "p4", "lat|p5", "lon|p6", "alt|p7", "frame"]
        digicam = next(line.split() for line in text.splitlines() if "DO_DIGICAM_CONTROL" in line)
        # a command without a position: its param5..7 (shoot = 1) where a position would be
        assert digicam[1:10] == ["DO_DIGICAM_CONTROL", "0", "0", "0", "0", "1", "0", "0", "mission"]
        waypoint = next(line.split() for line in text.splitlines() if line.split()[:1] == ["▶"])
        assert waypoint[1:14] == [
            "8",
            "WAYPOINT",
            "0",
            "0",
            "0",
            "—",
            "43.5673356",
            "1.4792070",
            "30",
            "rel",
            "420",
            "260",
            "p:transit:a:2",
        ]
    async with ConsoleApp(RecordingBackend(fixed_state())).run_test(size=(80, 24)) as pilot:
        await pilot.press("4")
        await pilot.pause()
        text = screen_text(pilot.app)
        assert fits(text, (80, 24)) and "lat|p5" in text and "43.5673356" in text


async def test_the_bottom_log_shows_the_newest_lines_as_they_come_one_line_each():
    start = fixed_state()
    backend = RecordingBackend(replace(start, events=start.events[:1]))
    app = ConsoleApp(backend)
    async with app.run_test(size=(120, 40)) as pilot:
        await pilot.pause()
        for i in range(8):  # the log grows from one line: it must not keep its first height
            text = "mission file error:\nline 3: bad" if i == 6 else f"line {i}"
            backend.state = replace(
                backend.state, events=(*backend.state.events, EventRow(time=130.0 + i, kind="event", text=text))
            )
            backend.publish(backend.state)
            await pilot.pause()
        app.clear_notifications()
        await pilot.pause()
        lines = screen_text(app).splitlines()
        status = next(i for i, line in enumerate(lines) if line.startswith("stereo-survey t="))
        assert [line.split(maxsplit=2)[-1] for line in lines[status - 6 : status]] == [
            "line 2",
            "line 3",
            "line 4",
            "line 5",
            "mission file error: ⏎ line 3: bad",
            "line 7",
        ]


async def test_upload_bars_go_once_every_upload_is_done_and_come_back_with_the_next():
    backend = RecordingBackend(fixed_state())
    app = ConsoleApp(backend)
    async with app.run_test(size=(100, 30)) as pilot:
        panel = app.query_one(UploadPanel)
        backend.publish(replace(backend.state, uploads={"c": UploadProgress(done=4, total=9)}))
        await pilot.pause()
        assert panel.display and "upload c" in screen_text(app)
        backend.state = replace(
            backend.state, uploads={"c": UploadProgress(done=9, total=9), "d": UploadProgress(done=9, total=9)}
        )
        backend.publish(backend.state)
        await pilot.pause()
        assert panel.display  # for a moment, at 100 %
        await until(lambda: not panel.display, LINGER_S + 20, "the finished bars hidden", pause=pilot.pause, step=0.05)
        backend.publish(replace(backend.state))  # the same uploads again: nothing new
        await pilot.pause()
        assert not panel.display and "upload c" not in screen_text(app)
        backend.publish(
            replace(backend.state, uploads={**backend.state.uploads, "b": UploadProgress(done=1, total=12)})
        )
        await pilot.pause()
        assert panel.display and "upload b" in screen_text(app) and "upload c" not in screen_text(app)
        failed = {"b": UploadProgress(done=1, total=12, failed="no reply")}
        backend.publish(replace(backend.state, uploads=failed))
        await pilot.pause(LINGER_S + 0.5)
        assert panel.display and "✗ b: no reply" in screen_text(app)  # a failure stays until the next upload


async def test_the_fault_menu_marks_the_faults_injected_and_offers_them_no_more():
    backend = RecordingBackend(fixed_state(), faults=("camera-loss", "link-loss", "slow-rover"))
    app = ConsoleApp(backend)
    async with app.run_test(size=(80, 24)) as pilot:
        backend.state = replace(backend.state, faults_injected=("camera-loss",))
        backend.publish(backend.state)
        await pilot.pause()
        titles = {c.title for c in app.get_system_commands(app.screen)}
        assert "Inject fault: link-loss" in titles and "Inject fault: camera-loss" not in titles
        await pilot.press("f")
        await pilot.pause()
        assert isinstance(app.screen, FaultScreen)
        options = app.screen.query_one(OptionList)
        assert [
            (str(options.get_option_at_index(i).prompt), options.get_option_at_index(i).disabled) for i in range(3)
        ] == [("✓ camera-loss  (injected)", True), ("  link-loss", False), ("  slow-rover", False)]
        assert "✓ camera-loss  (injected)" in screen_text(app)
        await pilot.press("down", "enter")
        await app.workers.wait_for_complete()
        await pilot.pause()
        assert backend.calls[-1] in (("fault", "link-loss"), ("fault", "slow-rover"))
        assert ("fault", "camera-loss") not in backend.calls
        backend.publish(replace(backend.state, faults_injected=("camera-loss", "link-loss", "slow-rover")))
        await pilot.pause()
        await pilot.press("f")
        await pilot.pause()
        assert not isinstance(app.screen, FaultScreen)
        assert "every fault of the demo has been injected already" in "\n".join(e.text for e in app.events())


def test_the_demo_injects_each_fault_once_and_says_which():
    class Stub:
        def __init__(self) -> None:
            self.injected: list[tuple[str, object]] = []

        def inject(self, vehicle: str, fault: object) -> None:
            self.injected.append((vehicle, fault))

    stub = Stub()
    faults = DemoFaults(stub, paper())
    slow = next(f for f in FAULTS if f.key == "slow-rover")
    assert faults.injected() == ()
    state = fixed_state()
    assert "quarter of its speed" in faults.inject(slow.label, state)
    assert faults.injected() == (slow.label,)
    with pytest.raises(ValueError, match="injected already"):
        faults.inject("slow-rover", state)
    assert len(stub.injected) == 1


async def test_the_mission_clock_reads_in_whole_seconds():
    backend = RecordingBackend(fixed_state())
    app = ConsoleApp(backend)
    async with app.run_test(size=(80, 24)) as pilot:
        backend.publish(replace(backend.state, now=16.4441))
        await pilot.pause()
        text = screen_text(app)
        assert "now 16 s" in text and "t=16s" in text and "16.44" not in text
