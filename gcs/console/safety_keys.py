"""The console's safety keys: hold, RTL, land, disarm for the selected vehicle, or for every vehicle after
saying what each will do; the force-disarm that asks first; quitting, which asks first while vehicles are armed."""

from __future__ import annotations

from collections.abc import Awaitable, Callable
from functools import partial

from gcs.console.choice_screen import Choice, ChoiceScreen
from gcs.console.confirmations import fleet_question
from gcs.console.ports import Handlers, Ports
from gcs.safety import SafetyCommand
from missions.errors import ElaiaError

# action -> (label, command, the key that confirms it for every vehicle)
FLEET_KEYS: dict[str, tuple[str, SafetyCommand, str]] = {
    "hold": ("hold", "hold", "H"),
    "rtl": ("RTL", "rtl", "T"),
    "land": ("land", "land", "L"),
    "disarm": ("disarm", "disarm", "D"),
}


class SafetyKeys:
    """Given the app's ports; the vehicle is the one selected in the fleet table."""

    def __init__(self, ports: Ports) -> None:
        self.ports = ports

    def _call(self, command: SafetyCommand) -> Callable[[str | None], Awaitable[None]]:
        b = self.ports.backend
        return {"hold": b.hold, "rtl": b.rtl, "land": b.land, "disarm": b.disarm}[command]

    def handlers(self) -> Handlers:
        keys: Handlers = {"force_disarm": self.force_disarm}
        for action in FLEET_KEYS:
            keys[action] = partial(self.one, action)
            keys[f"{action}_all"] = partial(self.everyone, action)
        return keys

    def one(self, action: str) -> None:
        label, command, _key = FLEET_KEYS[action]
        vehicle = self.ports.selected()
        if vehicle is None:
            self.ports.note(label, "select a vehicle in the fleet table first", "warning")
            return
        self.ports.act(f"{label} {vehicle}", self._call(command), vehicle)

    def everyone(self, action: str) -> None:
        """Every vehicle at once: said first (what each will do), done on the same key again."""
        label, command, key = FLEET_KEYS[action]
        state = self.ports.state()
        if state is None:
            return
        call = self._call(command)
        self.ports.confirm(fleet_question(state, command), key, lambda: self.ports.act(f"{label} all", call, None))

    def force_disarm(self) -> None:
        """The kill switch: ArduPilot's forced disarm (21196) stops the motors even in flight, so it asks first."""
        vehicle = self.ports.selected()
        if vehicle is None:
            self.ports.note("force-disarm", "select a vehicle in the fleet table first", "warning")
            return

        def chosen(key: str | None) -> None:
            if key == "D":
                self.ports.act(f"force-disarm {vehicle}", partial(self.ports.backend.disarm, force=True), vehicle)

        self.ports.ask(
            ChoiceScreen(
                f"Force-disarm {vehicle}? Its motors stop at once: a flying copter falls.",
                # cancel first: enter on the highlighted answer must not be the kill
                (
                    Choice(key="c", label="cancel"),
                    Choice(key="D", label=f"force-disarm {vehicle} (MAV_CMD_COMPONENT_ARM_DISARM, 21196)"),
                ),
            ),
            chosen,
        )

    def armed(self) -> list[str]:
        """The vehicles whose last heartbeat said armed."""
        state = self.ports.state()
        return [v.name for v in state.vehicles if v.armed] if state is not None else []

    async def quit(self) -> None:
        armed = self.armed()
        if not armed:
            await self._close_and_exit(safe=False)
            return

        def chosen(key: str | None) -> None:
            if key in ("s", "l"):
                self.ports.work(self._close_and_exit(safe=key == "s"), "quit")

        self.ports.ask(
            ChoiceScreen(
                f"{', '.join(armed)} {'is' if len(armed) == 1 else 'are'} armed. Quit?",
                (
                    Choice(key="s", label="make them safe and quit (flying copters RTL, the others hold and disarm)"),
                    Choice(key="l", label="quit, leaving them as they are"),
                ),
            ),
            chosen,
        )

    async def _close_and_exit(self, *, safe: bool) -> None:
        try:
            if safe:
                await self.ports.backend.leave()
            await self.ports.backend.close()
        except ElaiaError as e:  # the app still quits; say why the backend did not close cleanly
            self.ports.note("quit", f"backend close: {e}", "error")
        self.ports.exit()
