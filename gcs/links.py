"""Opening the fleet's links, one place for the runner, the console and the uploader: one link per URL the
mission names, a .tlog per link when asked, one signing stream table shared by every link."""

from __future__ import annotations

import contextlib
from collections.abc import Callable, Mapping

from missions.model import Mission
from vehicles.firmware.base import STREAMS
from vehicles.link import Link, LinkError, ProtocolTimeouts, SigningKey, SigningState, open_link
from vehicles.link.profiles import budget, telemetry_profile
from vehicles.link.signing_times import kept_times


def tlog_path(tlog_dir: str | None, url: str) -> str | None:
    """The .tlog a link to `url` records into under `tlog_dir` (None: no tlog)."""
    if not tlog_dir:
        return None
    safe = url.replace("://", "_").replace(":", "_").replace("/", "_")
    return f"{tlog_dir.rstrip('/')}/{safe}.tlog"


def fleet_urls(mission: Mission) -> list[str]:
    """Every link URL the mission's vehicles are on, sorted (the order links are opened in)."""
    return sorted({v.link for v in mission.vehicles.values()})


def served(mission: Mission, url: str) -> set[int]:
    """The sysids a link to `url` speaks to: the mission's vehicles on it (any other sysid costs one warning)."""
    return {v.sysid for v in mission.vehicles.values() if v.link == url}


def profile_name(mission: Mission, url: str) -> str | None:
    """The telemetry profile the mission names for the link to `url` (None: the default, lan)."""
    return mission.telemetry.get(url)


def telemetry_warnings(mission: Mission, *, signed: bool = False) -> list[str]:
    """A warning per link whose fleet needs more telemetry than its profile's budget carries."""
    out = []
    for url in fleet_urls(mission):
        # every firmware asks the monitor's STREAMS on the lan profile (vehicles.firmware.base)
        found = budget(telemetry_profile(profile_name(mission, url)), len(served(mission, url)), STREAMS, signed=signed)
        if (text := found.warning(url)) is not None:
            out.append(text)
    return out


async def open_fleet_links(
    stack: contextlib.AsyncExitStack,
    mission: Mission,
    *,
    timeouts: ProtocolTimeouts | None = None,
    tlog_dir: str | None = None,
    signing_key: SigningKey | None = None,
    signing_times: str | None = None,
    given: Mapping[str, Link] | None = None,
    on_error: Callable[[str, Exception], None] | None = None,
    on_open: Callable[[str], None] | None = None,
    connect_wait: float | None = None,
) -> dict[str, Link]:
    """URL -> open link for every URL of `mission`, closed with `stack`; `given` links (already open, the
    caller closes them) are used as they are. A link that cannot open raises, or with `on_error` is reported
    there and left out (the console shows it and carries on). `connect_wait`: seconds a tcp link retries a
    vehicle not listening yet (booting), as `--wait` gives it. `signing_times`: the file the signing
    timestamps are restored from, saved to every SAVE_EVERY seconds and when `stack` closes."""
    signing = SigningState(signing_key) if signing_key is not None else None
    if signing is not None and signing_times:
        await stack.enter_async_context(kept_times(signing, signing_times))  # before any frame is checked
    links: dict[str, Link] = {}
    for url in fleet_urls(mission):
        if given and url in given:
            links[url] = given[url]
            continue
        try:
            links[url] = await stack.enter_async_context(
                open_link(
                    url,
                    timeouts=timeouts,
                    tlog=tlog_path(tlog_dir, url),
                    signing=signing,
                    connect_wait=connect_wait,
                    serve=served(mission, url),
                    profile=profile_name(mission, url),
                )
            )
        except (LinkError, OSError) as e:
            if on_error is None:
                raise
            on_error(url, e)
        else:
            if on_open is not None:
                on_open(url)
    return links
