"""The console's safety keys: hold, RTL, land, disarm (one vehicle or all), the force-disarm that asks first,
and quitting, which asks first while vehicles are armed. A mixin of `ConsoleApp`."""

from __future__ import annotations

from collections.abc import Awaitable, Callable
from functools import partial

from gcs.console.choice_screen import Choice, ChoiceScreen
from missions.errors import ElaiaError


class SafetyActions:
    """Safety actions of `ConsoleApp` (it provides `backend`, `selected`, `state`, `_act`, `note`)."""

    def _vehicle_action(self, label: str, call: Callable[[str | None], Awaitable[None]], everyone: bool) -> None:
        if everyone:
            self._act(f"{label} all", call, None)
        elif self.selected is None:
            self.note(label, "select a vehicle in the fleet table first", "warning")
        else:
            self._act(f"{label} {self.selected}", call, self.selected)

    def action_hold(self) -> None:
        self._vehicle_action("hold", self.backend.hold, False)

    def action_hold_all(self) -> None:
        self._vehicle_action("hold", self.backend.hold, True)

    def action_rtl(self) -> None:
        self._vehicle_action("RTL", self.backend.rtl, False)

    def action_rtl_all(self) -> None:
        self._vehicle_action("RTL", self.backend.rtl, True)

    def action_land(self) -> None:
        self._vehicle_action("land", self.backend.land, False)

    def action_land_all(self) -> None:
        self._vehicle_action("land", self.backend.land, True)

    def action_disarm(self) -> None:
        self._vehicle_action("disarm", self.backend.disarm, False)

    def action_disarm_all(self) -> None:
        self._vehicle_action("disarm", self.backend.disarm, True)

    def action_force_disarm(self) -> None:
        """The kill switch: ArduPilot's forced disarm (21196) stops the motors even in flight, so it asks first."""
        vehicle = self.selected
        if vehicle is None:
            self.note("force-disarm", "select a vehicle in the fleet table first", "warning")
            return

        def chosen(key: str | None) -> None:
            if key == "D":
                self._act(f"force-disarm {vehicle}", partial(self.backend.disarm, force=True), vehicle)

        self.push_screen(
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
        return [v.name for v in self.state.vehicles if v.armed] if self.state is not None else []

    async def action_quit(self) -> None:
        armed = self.armed()
        if not armed:
            await self._close_and_exit(safe=False)
            return

        def chosen(key: str | None) -> None:
            if key in ("s", "l"):
                self.run_worker(self._close_and_exit(safe=key == "s"), name="quit", group="quit")

        self.push_screen(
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
                await self.backend.leave()
            await self.backend.close()
        except ElaiaError as e:  # the app still quits; say why the backend did not close cleanly
            self.log.error(f"backend close: {e}")
        self.exit()
