"""The operator's keys for one vehicle off its mission and for a claimed sysid: `g` asks for a target and
guides the selected vehicle there (gcs.execution.guided: the plan holds it, a repair is proposed); `c`
lists the addresses claiming a vehicle before its first upload and accepts the one the operator picks (the
runner's `accept_peer`, as `gcs run`'s `accept NAME [HOST:PORT]`)."""

from __future__ import annotations

from gcs.console.choice_screen import Choice, ChoiceScreen
from gcs.console.ports import Handlers, Ports
from gcs.console.target_screen import TargetScreen
from gcs.execution.guided import GotoError, GotoTarget, parse_alt, parse_point
from missions.model import Mission

TARGET_HELP = "POINT|LAT,LON|EAST,NORTHm [ALT]  or  alt ALT   (ALT: metres above home)"


def parse_target(mission: Mission, text: str) -> GotoTarget:
    """`POINT [ALT]` or `alt ALT`, as `gcs run`'s goto / alt; GotoError for anything else."""
    words = text.split()
    if len(words) == 2 and words[0].lower() == "alt":
        return GotoTarget(alt=parse_alt(words[1]))
    if len(words) not in (1, 2):
        raise GotoError(f"not a target: {text!r} ({TARGET_HELP})")
    lat, lon = parse_point(mission, words[0])
    return GotoTarget(lat=lat, lon=lon, alt=parse_alt(words[1]) if len(words) == 2 else None)


class GuideKeys:
    """Given the app's ports."""

    def __init__(self, ports: Ports) -> None:
        self.ports = ports

    def handlers(self) -> Handlers:
        return {"goto": self.goto, "claims": self.claims}

    def goto(self) -> None:
        ports, name, state = self.ports, self.ports.selected(), self.ports.state()
        if name is None or state is None:
            ports.note("go to", "no vehicle selected", "warning")
            return
        points = ", ".join(sorted(state.mission.map.points))

        def chosen(text: str | None) -> None:
            if text is None:
                return
            try:
                target = parse_target(state.mission, text)
            except GotoError as e:
                ports.note("go to", str(e), "warning")
                return
            ports.act(f"go to {name}", ports.backend.goto, name, target)

        ports.ask(TargetScreen(f"Guide {name} to (map points: {points}):", TARGET_HELP), chosen)

    def claims(self) -> None:
        ports = self.ports
        found = ports.backend.claimants()
        if not found:
            ports.note("accept", "no address claims a vehicle of the fleet", "info")
            return
        choices: list[Choice] = [Choice(key="c", label="cancel (nothing is uploaded to it meanwhile)")]
        answers: dict[str, tuple[str, str]] = {}
        for vehicle, bound, claimant in found:
            for address, which in ((bound, "heard first"), (claimant, "the other claimant")):
                key = str(len(answers) + 1)
                answers[key] = (vehicle, address)
                choices.append(Choice(key=key, label=f"{vehicle} is at {address} ({which})"))
        names = ", ".join(sorted({v for v, _, _ in found}))

        def chosen(key: str | None) -> None:
            if key in answers:
                vehicle, address = answers[key]
                ports.act(f"accept {vehicle}", ports.backend.accept_peer, vehicle, address)

        ports.ask(ChoiceScreen(f"Two addresses claim {names}: which one is it?", tuple(choices)), chosen)
