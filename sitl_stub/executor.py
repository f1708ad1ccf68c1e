"""The mission executor, as AP_Mission runs it: one nav command and one DO command loaded at a time.

When a nav command completes, the DO commands after it start (the first at once, the next when it is
done) while the following nav command runs, so a camera shot listed after a waypoint is taken on
reaching it. DO_JUMPs are followed with their counts; a mission changed under a running waypoint
restarts it (AP_Mission_ChangeDetector). It owns the run's state; as AP_Mission calls its vehicle's
start_command/verify_command, it hands each command to mode_auto's side (`auto_commands`), and reads the
stored mission and whether the vehicle is in AUTO through its ports.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import replace

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from sitl_stub import storage
from sitl_stub.auto_commands import AutoCommands
from sitl_stub.item import Item, executable, is_nav
from sitl_stub.kinds.base import WP_LIKE
from sitl_stub.mission_protocol import MISSION, MissionServer
from sitl_stub.voice import Voice
from sitl_stub.wire import Out

C = mavlink

UPDATES_PER_STEP = 16  # mission updates per physics step: chains of instant commands finish at once
CHANGE_WINDOW = 3  # AP_Mission_ChangeDetector compares the next three nav commands


class MissionExecutor:
    """AP_Mission's state and steps (current nav and DO command, jumps, start, resume, set current)."""

    def __init__(
        self, *, store: MissionServer, auto: AutoCommands, voice: Voice, seq_offset: int, in_auto: Callable[[], bool]
    ) -> None:
        self.store = store  # the mission as stored
        self.auto = auto  # mode_auto's side: starts, verifies and flies the commands
        self.voice = voice
        self.seq_offset = seq_offset  # wire seq + offset = index here (PX4 has no home item)
        self.in_auto = in_auto
        self._items_cache: tuple[int, tuple[Item, ...]] | None = None
        self.reset_run()

    def reset_run(self) -> None:
        """Everything AP_Mission knows of a run, as at boot."""
        self.mstate = "stopped"  # AP_Mission's state: stopped | running | complete
        self.paused = False
        self.waiting_to_start = False
        self.reached: list[int] = []
        self._window: tuple | None = None
        self.reset()

    def reset(self) -> None:
        """AP_Mission::reset: back to the first command, jump counts cleared; the state stays."""
        self.nav_idx: int | None = None
        self.nav_item: Item | None = None
        self.nav_loaded = False
        self.do_idx: int | None = None
        self.do_item: Item | None = None
        self.do_loaded = False
        self.do_all_done = False
        self.jumps: dict[int, int] = {}
        self.set_seq: int | None = None  # the index a set-current asked for, while it is not run
        self.auto.reset()
        self._reached_slot: int | None = None

    @property
    def current_seq(self) -> int:
        """The current mission item (internal numbering: 0 is home; 0 when none is loaded)."""
        return self.nav_idx if self.nav_idx is not None else 0

    @property
    def complete(self) -> bool:
        """AP_Mission has run its last command."""
        return self.mstate == "complete"

    @property
    def running(self) -> bool:
        """AP_Mission's state is MISSION_RUNNING."""
        return self.mstate == "running"

    def stop(self) -> None:
        """AP_Mission::stop (AUTO left): a running mission stops where it is."""
        if self.mstate == "running":
            self.mstate = "stopped"

    def mission_items(self) -> tuple[Item, ...]:
        """The stored mission as it is executed (home at 0, whatever the firmware sends)."""
        version = self.store.version
        if self._items_cache is None or self._items_cache[0] != version:
            self._items_cache = (version, tuple(executable(it) for it in self.store.stored(MISSION)))
        return self._items_cache[1]

    def _next_cmd(self, idx: int, *, increment: bool = True) -> tuple[int, Item] | None:
        """AP_Mission::get_next_cmd: the command at or after `idx`, DO_JUMPs followed."""
        items = self.mission_items()
        jumps = self.jumps if increment else dict(self.jumps)
        for _ in range(256):
            if not 1 <= idx < len(items):
                return None
            it = items[idx]
            if it.command != C.MAV_CMD_DO_JUMP:
                return idx, it
            target, times = int(it.param1), int(it.param2)
            run = jumps.get(idx, 0)
            if (times < 0 or run < times) and 1 <= target < len(items):
                jumps[idx] = run + 1
                idx = target
            else:
                idx += 1
        return None

    def start(self, out: list[Out]) -> None:
        """AP_Mission::start: from the first command."""
        self.mstate = "running"
        self.reset()
        if not self.advance_nav(1, out):
            self.complete_run(out)

    def resume(self, out: list[Out]) -> None:
        """AP_Mission::resume (MIS_RESTART 0): go on from the loaded command, restarting it."""
        if self.mstate == "complete" or (self.mstate == "stopped" and self.nav_idx is None):
            self.start(out)
            return
        self.mstate = "running"
        idx = self.do_idx if self.do_loaded and self.do_idx is not None else self.nav_idx
        if idx is not None and not self.advance_nav(idx, out):
            self.complete_run(out)

    def advance_nav(self, start: int, out: list[Out]) -> bool:
        """AP_Mission::advance_current_nav_cmd: start the first DO passed, then the next nav command."""
        self.set_seq = None
        self.do_idx, self.do_item, self.do_loaded, self.do_all_done = None, None, False, False
        idx = max(1, start)
        for _ in range(255):
            nxt = self._next_cmd(idx)
            if nxt is None:
                return False
            i, it = nxt
            if is_nav(it.command):
                self.nav_idx, self.nav_item = i, it
                if self.auto.start_nav(i, it, out):
                    self.nav_loaded = True
                    break
            elif not self.do_loaded:
                self.do_idx, self.do_item, self.do_loaded = i, it, True
                self.auto.start_do(i, it, out)
            idx = i + 1
        else:
            return False
        if not self.do_loaded:
            self.do_all_done = True
        self._window = self._nav_window()
        return True

    def _advance_do(self, out: list[Out]) -> None:
        """AP_Mission::advance_current_do_cmd: the next DO command before the next nav command."""
        if self.do_all_done:
            return
        nxt = self._next_cmd(1 if self.do_idx is None else self.do_idx + 1)
        if nxt is None or is_nav(nxt[1].command):
            self.do_all_done = True
            return
        self.do_idx, self.do_item = nxt
        self.do_loaded = True
        self.auto.start_do(nxt[0], nxt[1], out)

    def _update(self, out: list[Out]) -> None:
        """AP_Mission::update, once: verify the nav command (then advance), then the DO command."""
        if self.mstate != "running" or self.store.count(MISSION) == 0:
            return
        if not self.nav_loaded or self.nav_idx is None:
            if not self.advance_nav(1 if self.nav_idx is None else self.nav_idx + 1, out):
                self.complete_run(out)
                return
        elif self.auto.verify_nav(self.nav_idx, _loaded(self.nav_item), out):
            self._reached_slot = self.nav_idx
            self.nav_loaded = False
            if not self.advance_nav(self.nav_idx + 1, out):
                self.complete_run(out)
                return
        if not self.do_loaded:
            self._advance_do(out)
        elif _loaded(self.do_item).command in storage.SELF_VERIFIED:
            self.do_loaded = False  # AP_Mission's own: done, and no MISSION_ITEM_REACHED
        elif self.auto.verify_do(_loaded(self.do_item), out):
            self._reached_slot = self.do_idx
            self.do_loaded = False

    def run_updates(self, out: list[Out]) -> None:
        # ArduPilot runs its mission at 50-400 Hz: a chain of instant commands ends within one
        # physics step here. MISSION_ITEM_REACHED is a single deferred slot on ArduPilot, so of
        # the commands completing in one update only the last is reported (measured: a NAV_DELAY
        # followed by DO_CHANGE_SPEED reports only the latter).
        for _ in range(UPDATES_PER_STEP):
            before = (self.nav_idx, self.nav_loaded, self.do_idx, self.do_loaded, self.mstate)
            self._update(out)
            if self._reached_slot is not None:
                seq, self._reached_slot = self._reached_slot, None
                self.reached.append(seq)
                out.append((1, mavlink.MAVLink_mission_item_reached_message(seq - self.seq_offset)))
            if before == (self.nav_idx, self.nav_loaded, self.do_idx, self.do_loaded, self.mstate):
                return

    def complete_run(self, out: list[Out]) -> None:
        """AP_Mission::complete and the vehicle's exit_mission."""
        self.mstate = "complete"
        self.nav_loaded = False
        self.auto.exit_mission(out)

    def _nav_window(self) -> tuple:
        """The nav commands from the current one on, as AP_Mission_ChangeDetector watches them."""
        if self.nav_idx is None:
            return ()
        out: list[Item] = []
        idx = self.nav_idx
        while len(out) < CHANGE_WINDOW:
            nxt = self._next_cmd(idx, increment=False)
            while nxt is not None and not is_nav(nxt[1].command):
                nxt = self._next_cmd(nxt[0] + 1, increment=False)
            if nxt is None:
                break
            out.append(replace(nxt[1], current=0))
            idx = nxt[0] + 1
        return (self.nav_idx, tuple(out))

    def check_change(self, out: list[Out]) -> None:
        # Items are written as they arrive: when the commands ahead change under a waypoint,
        # mode_auto restarts the current index from the new list (measured texts).
        if self._items_cache is not None and self._items_cache[0] == self.store.version:
            return
        window = self._nav_window()
        if window == self._window:
            return
        old, self._window = self._window, window
        if old is None or not old or old[0] != self.nav_idx or self.nav_item is None:
            return
        if self.nav_item.command not in WP_LIKE:
            return
        idx = self.nav_idx
        assert idx is not None  # the window, taken at this index, is not empty
        if idx == 0 or idx >= self.store.count(MISSION):
            self.voice.narrate(out, C.MAV_SEVERITY_CRITICAL, "Auto mission changed but failed to restart command")
            return
        self.voice.narrate(out, C.MAV_SEVERITY_CRITICAL, "Auto mission changed, restarted command")
        self.nav_loaded = False
        if not self.advance_nav(idx, out):
            self.complete_run(out)

    def set_current(self, seq: int, out: list[Out]) -> bool:
        """AP_Mission::set_current_cmd (internal numbering: 0 is home)."""
        n = self.store.count(MISSION)
        if not 0 <= seq < n or n == 1:
            return False
        self.set_seq = max(seq, 1)
        self.do_idx, self.do_item, self.do_loaded, self.do_all_done = None, None, False, False
        self.nav_loaded = False
        if seq == 0 or self.mstate == "complete":
            self.jumps = {}
            seq = max(seq, 1)
        if self.mstate != "running" or not self.in_auto():
            # stopped or complete: move there, to be resumed from there
            idx = seq
            while True:
                nxt = self._next_cmd(idx)
                if nxt is None:
                    self.nav_idx = None
                    return False
                if is_nav(nxt[1].command):
                    self.nav_idx, self.nav_item = nxt
                    break
                if not self.do_loaded:
                    self.do_idx, self.do_item = nxt
                    self.do_loaded = True
                idx = nxt[0] + 1
            if not self.do_loaded:
                self.do_all_done = True
            self.mstate = "stopped"
            return True
        if not self.advance_nav(seq, out):
            self.complete_run(out)
            return False
        return True

    def starts_with_takeoff(self) -> bool:
        """AP_Mission::starts_with_takeoff_cmd: the next nav command (NAV_DELAYs skipped) takes off."""
        idx = self.nav_idx if self.nav_idx is not None and self.mstate != "complete" else 1
        for _ in range(16):
            nxt = self._next_cmd(idx, increment=False)
            while nxt is not None and not is_nav(nxt[1].command):
                nxt = self._next_cmd(nxt[0] + 1, increment=False)
            if nxt is None:
                return False
            if nxt[1].command == C.MAV_CMD_NAV_TAKEOFF:
                return True
            if nxt[1].command != C.MAV_CMD_NAV_DELAY:
                return False
            idx = nxt[0] + 1
        return False

    def fly(self, h: float, out: list[Out]) -> bool:
        """Fly or drive towards what the loaded nav command asks; True while moving."""
        if self.nav_item is None or not self.nav_loaded or self.nav_idx is None:
            return False
        return self.auto.fly(self.nav_idx, self.nav_item, h, out)

    def list_changed(self) -> None:
        """The mission was written: read it afresh (mode_auto drops the blocks it met on the old route)."""
        self._items_cache = None
        self.auto.list_changed()
        # AP_Mission keeps its place (nav index, state) through uploads: a stopped mission
        # resumes at the same index of the new list; a running one is handled by the change check.


def _loaded(item: Item | None) -> Item:
    """The item of a loaded command (loading one sets it)."""
    assert item is not None, "a command is loaded with its item"
    return item
