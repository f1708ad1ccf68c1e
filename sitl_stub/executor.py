"""The mission executor, as AP_Mission runs it: one nav command and one DO command loaded at a time.

When a nav command completes, the DO commands after it start (the first at once, the next when it is
done) while the following nav command runs, so a camera shot listed after a waypoint is taken on
reaching it. DO_JUMPs are followed with their counts; a mission changed under a running waypoint
restarts it (AP_Mission_ChangeDetector). Mixed into `SimVehicle`, whose state it reads and moves.
"""

from __future__ import annotations

import math
from dataclasses import replace

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from sitl_stub import payloads, storage
from sitl_stub.dispatch import MAX_SPEED
from sitl_stub.kinds.base import WP_LIKE
from sitl_stub.kinematics import Position, horizontal_distance
from sitl_stub.mission_protocol import MISSION, Item
from sitl_stub.wire import finite

C = mavlink
Out = tuple[int, mavlink.MAVLink_message]

UPDATES_PER_STEP = 16  # mission updates per physics step: chains of instant commands finish at once
CHANGE_WINDOW = 3  # AP_Mission_ChangeDetector compares the next three nav commands


def is_nav(command: int) -> bool:
    """AP_Mission::is_nav_cmd: ids up to MAV_CMD_NAV_LAST, and the few nav commands past it."""
    return command <= C.MAV_CMD_NAV_LAST or command in (
        C.MAV_CMD_NAV_SET_YAW_SPEED,
        C.MAV_CMD_NAV_SCRIPT_TIME,
        C.MAV_CMD_NAV_ATTITUDE_TIME,
    )


def executable(it: Item) -> Item:
    """The item with non-finite numbers read as 0 (a Float16 argument may read back inf)."""
    if all(math.isfinite(v) for v in (it.param1, it.param2, it.param3, it.param4, it.z)):
        return it
    return replace(
        it,
        param1=finite(it.param1),
        param2=finite(it.param2),
        param3=finite(it.param3),
        param4=finite(it.param4),
        z=finite(it.z),
    )


class MissionExecutor:
    """AP_Mission's state and steps (current nav and DO command, jumps, start, resume, set current)."""

    def _reset_mission(self) -> None:
        """Everything AP_Mission knows of a run, as at boot."""
        self.mstate = "stopped"  # AP_Mission's state: stopped | running | complete
        self.paused = False
        self.waiting_to_start = False
        self.reached: list[int] = []
        self.blocked_said: set[int] = set()
        self._window: tuple | None = None
        self._mission_reset()

    def _mission_reset(self) -> None:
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
        self._nav_start()
        self.do_timer: float | None = None
        self._reached_slot: int | None = None

    def _nav_start(self) -> None:
        self.nav_phase = "go"
        self.nav_timer: float | None = None
        self.nav_said = False
        self.nav_target: Position | None = None

    @property
    def current_seq(self) -> int:
        """The current mission item (internal numbering: 0 is home; 0 when none is loaded)."""
        return self.nav_idx if self.nav_idx is not None else 0

    @property
    def started(self) -> bool:
        """Whether the mission has been started (and not reset to its beginning since)."""
        return self.mstate != "stopped" or self.nav_idx is not None

    @property
    def complete(self) -> bool:
        """AP_Mission has run its last command."""
        return self.mstate == "complete"

    def mission_items(self) -> tuple[Item, ...]:
        """The stored mission as it is executed (home at 0, whatever the firmware sends)."""
        version = self.protocol.version
        if self._items_cache is None or self._items_cache[0] != version:
            self._items_cache = (version, tuple(executable(it) for it in self.protocol.stored(MISSION)))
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

    def _start(self, out: list[Out]) -> None:
        """AP_Mission::start: from the first command."""
        self.mstate = "running"
        self._mission_reset()
        if not self._advance_nav(1, out):
            self._complete(out)

    def _resume(self, out: list[Out]) -> None:
        """AP_Mission::resume (MIS_RESTART 0): go on from the loaded command, restarting it."""
        if self.mstate == "complete" or (self.mstate == "stopped" and self.nav_idx is None):
            self._start(out)
            return
        self.mstate = "running"
        idx = self.do_idx if self.do_loaded and self.do_idx is not None else self.nav_idx
        if idx is not None and not self._advance_nav(idx, out):
            self._complete(out)

    def _advance_nav(self, start: int, out: list[Out]) -> bool:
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
                if self._start_nav(i, it, out):
                    self.nav_loaded = True
                    break
            elif not self.do_loaded:
                self.do_idx, self.do_item, self.do_loaded = i, it, True
                self._start_do(i, it, out)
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
        self._start_do(nxt[0], nxt[1], out)

    def _update(self, out: list[Out]) -> None:
        """AP_Mission::update, once: verify the nav command (then advance), then the DO command."""
        if self.mstate != "running" or self.protocol.count(MISSION) == 0:
            return
        if not self.nav_loaded or self.nav_idx is None:
            if not self._advance_nav(1 if self.nav_idx is None else self.nav_idx + 1, out):
                self._complete(out)
                return
        elif self._verify_nav(out):
            self.nav_loaded = False
            if not self._advance_nav(self.nav_idx + 1, out):
                self._complete(out)
                return
        if not self.do_loaded:
            self._advance_do(out)
        elif self._verify_do(out):
            self.do_loaded = False

    def _run_updates(self, out: list[Out]) -> None:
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
                out.append((1, mavlink.MAVLink_mission_item_reached_message(seq - self.firmware.mission.seq_offset)))
            if before == (self.nav_idx, self.nav_loaded, self.do_idx, self.do_loaded, self.mstate):
                return

    def _complete(self, out: list[Out]) -> None:
        """AP_Mission::complete and the vehicle's exit_mission."""
        self.mstate = "complete"
        self.nav_loaded = False
        self.platform.end_of_mission(self, out)

    def _say_start(self, i: int, it: Item, out: list[Out]) -> None:
        name = storage.mission_text(it.command)
        if name is not None:
            self.narrate(out, C.MAV_SEVERITY_INFO, f"Mission: {i} {name}")

    def _start_nav(self, i: int, it: Item, out: list[Out]) -> bool:
        self._say_start(i, it, out)
        self._nav_start()
        if it.command not in self.platform.nav_supported:
            return False  # mode_auto cannot run it: the mission moves on (rover: takeoff, land)
        cmd = it.command
        if cmd == C.MAV_CMD_NAV_TAKEOFF:
            alt = self._target_of(it).alt
            self.nav_target = replace(self.pos, alt=max(alt, self.pos.alt + (1.0 if self.landed else 0.0)))
        elif cmd == C.MAV_CMD_NAV_DELAY:
            seconds = it.param1 if it.param1 > 0 else 0.0  # an absolute UTC time is not simulated
            self.nav_timer = self.sim_t
            self.narrate(out, C.MAV_SEVERITY_INFO, f"Delaying {int(seconds)} sec")
        elif cmd == C.MAV_CMD_NAV_RETURN_TO_LAUNCH:
            self.nav_phase = "rtl"
        elif cmd == C.MAV_CMD_NAV_LAND and it.x == 0 and it.y == 0:
            self.nav_phase = "descend"
        else:
            self.nav_target = self._target_of(it)
        return True

    def _target_of(self, it: Item) -> Position:
        if it.x == 0 and it.y == 0:
            lat, lon = self.pos.lat, self.pos.lon
        else:
            lat, lon = it.x / 1e7, it.y / 1e7
        alt = it.z
        if it.frame in (C.MAV_FRAME_GLOBAL, C.MAV_FRAME_GLOBAL_INT):
            alt = it.z - self.home_amsl
        if not self.platform.flies:
            alt = 0.0
        return Position(lat=lat, lon=lon, alt=alt)

    def _verify_nav(self, out: list[Out]) -> bool:
        it, seq = self.nav_item, self.nav_idx
        cmd = it.command
        done = False
        if cmd == C.MAV_CMD_NAV_TAKEOFF:
            done = self.pos.alt >= self.nav_target.alt - 0.01
        elif cmd == C.MAV_CMD_NAV_DELAY:
            done = self.sim_t - self.nav_timer > max(0.0, it.param1) - 1e-9
        elif cmd in (C.MAV_CMD_NAV_LAND, C.MAV_CMD_NAV_LOITER_UNLIM):
            return False  # a copter's landing ends in disarming; an unlimited loiter never ends
        elif cmd == C.MAV_CMD_NAV_RETURN_TO_LAUNCH:
            if self.platform.flies:
                return False  # lands and disarms, like a landing
            done = horizontal_distance(self.pos, self.home) <= 0.01
        elif self.nav_phase == "hold":
            if cmd == C.MAV_CMD_NAV_LOITER_TURNS:
                radius = max(abs(it.param3), 1.0)
                hold = max(0.0, it.param1) * 2 * math.pi * radius / max(self.speed, 0.1)
            else:
                hold = self.platform.hold_seconds(it.param1)
            done = self.sim_t - self.nav_timer >= hold - 1e-9
            if done:
                for sev, t in self.platform.done_texts(cmd, seq):
                    self.narrate(out, sev, t)
        if done:
            self._reached_slot = seq
        return done

    def _start_do(self, i: int, it: Item, out: list[Out]) -> None:
        self._say_start(i, it, out)
        self.do_timer = self.sim_t
        cmd = it.command
        if cmd == C.MAV_CMD_DO_CHANGE_SPEED:
            if it.param2 > 0:
                self.speed = min(it.param2, MAX_SPEED)
                said = self.platform.speed_text(it.param2)
                if said is not None:
                    self.narrate(out, C.MAV_SEVERITY_INFO, said)
        elif cmd == C.MAV_CMD_DO_SET_RELAY:
            n, v = int(it.param1), it.param2
            self.relays[n] = (not self.relays.get(n, False)) if v == 2 else bool(v)
        elif cmd == C.MAV_CMD_DO_DIGICAM_CONTROL:
            if it.x == 1:  # shooting_cmd: AP_Camera takes a picture only for 1
                out += payloads.capture(self, None)
        elif cmd == C.MAV_CMD_IMAGE_START_CAPTURE:
            out += payloads.capture(self, None)  # one picture per command (an interval series is not simulated)
        # Other DO commands are accepted and have no simulated effect.

    def _verify_do(self, out: list[Out]) -> bool:
        it, seq = self.do_item, self.do_idx
        cmd = it.command
        if cmd in storage.SELF_VERIFIED:
            return True  # AP_Mission's own: done, and no MISSION_ITEM_REACHED
        if cmd == C.MAV_CMD_CONDITION_DELAY:
            done = self.sim_t - self.do_timer > max(0.0, it.param1) - 1e-9
        elif cmd == C.MAV_CMD_CONDITION_DISTANCE:
            target = self.nav_target
            done = target is None or horizontal_distance(self.pos, target) < it.param1
        elif cmd == C.MAV_CMD_CONDITION_YAW:
            done = self.sim_t - self.do_timer >= 1.0  # the turn itself is not simulated
        elif cmd in self.platform.do_known:
            done = True
        else:
            self.narrate(out, C.MAV_SEVERITY_WARNING, f"Skipping invalid cmd #{cmd}")
            done = True
        if done:
            self._reached_slot = seq
        return done

    def _nav_window(self) -> tuple:
        """The nav commands from the current one on, as AP_Mission_ChangeDetector watches them."""
        if self.nav_idx is None:
            return ()
        out, idx = [], self.nav_idx
        while len(out) < CHANGE_WINDOW:
            nxt = self._next_cmd(idx, increment=False)
            while nxt is not None and not is_nav(nxt[1].command):
                nxt = self._next_cmd(nxt[0] + 1, increment=False)
            if nxt is None:
                break
            out.append(replace(nxt[1], current=0))
            idx = nxt[0] + 1
        return (self.nav_idx, tuple(out))

    def _check_mission_change(self, out: list[Out]) -> None:
        # Items are written as they arrive: when the commands ahead change under a waypoint,
        # mode_auto restarts the current index from the new list (measured texts).
        if self._items_cache is not None and self._items_cache[0] == self.protocol.version:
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
        if idx == 0 or idx >= self.protocol.count(MISSION):
            self.narrate(out, C.MAV_SEVERITY_CRITICAL, "Auto mission changed but failed to restart command")
            return
        self.narrate(out, C.MAV_SEVERITY_CRITICAL, "Auto mission changed, restarted command")
        self.nav_loaded = False
        if not self._advance_nav(idx, out):
            self._complete(out)

    def set_current(self, seq: int, out: list[Out]) -> bool:
        """AP_Mission::set_current_cmd (internal numbering: 0 is home)."""
        n = self.protocol.count(MISSION)
        if not 0 <= seq < n or n == 1:
            return False
        self.set_seq = max(seq, 1)
        self.do_idx, self.do_item, self.do_loaded, self.do_all_done = None, None, False, False
        self.nav_loaded = False
        if seq == 0 or self.mstate == "complete":
            self.jumps = {}
            seq = max(seq, 1)
        if self.mstate != "running" or self.mode != self.modes["AUTO"]:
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
        if not self._advance_nav(seq, out):
            self._complete(out)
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
