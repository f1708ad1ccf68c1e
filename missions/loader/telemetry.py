"""The `telemetry:` section: each link's telemetry profile (`vehicles.link.profiles`), by link or for all."""

from __future__ import annotations

from typing import Any

from elaia.link_strings import canonical_link
from missions.loader.reader import Reader, show
from missions.loader.suggest import did_you_mean
from missions.model import Vehicle

# the names of vehicles.link.profiles.PROFILES (which the loader may not import; a test keeps them alike)
TELEMETRY_PROFILES = ("lan", "sik", "low")


def read_telemetry(rd: Reader, raw: Any, vehicles: dict[str, Vehicle]) -> dict[str, str]:
    """Link -> profile name: `telemetry: sik` for every link, or `telemetry: {LINK: sik, ...}` (absent: {})."""
    links = sorted({v.link for v in vehicles.values()})
    if raw is None:
        return {}
    if isinstance(raw, str):
        return {link: name for link in links if (name := _profile(rd, raw, "telemetry"))}
    out: dict[str, str] = {}
    for text, name in rd.mapping(
        raw, "telemetry", f"a profile ({', '.join(TELEMETRY_PROFILES)}) or LINK: profile"
    ).items():
        path = f"telemetry.{text}"
        link = canonical_link(text) if isinstance(text, str) else text
        if link not in links:
            rd.err(path, f"no vehicle is on link {show(text)} (the vehicles' links: {', '.join(links)})")
        elif profile := _profile(rd, name, path):
            out[link] = profile
    return out


def _profile(rd: Reader, name: Any, path: str) -> str | None:
    if name in TELEMETRY_PROFILES:
        return name
    rd.err(
        path,
        f"expected a telemetry profile ({', '.join(TELEMETRY_PROFILES)}), got {show(name)}"
        f"{did_you_mean(str(name), TELEMETRY_PROFILES)}",
    )
    return None
