from __future__ import annotations

from pathlib import Path

import pytest

from tests.conftest import EXAMPLES
from tests.harness import free_port


def mission_on_free_port(tmp_path: Path, name: str = "paper.yaml", extra: str = "") -> tuple[Path, int]:
    """A copy of a bundled mission whose vehicles share a free GCS port on 127.0.0.1."""
    port = free_port()
    text = (EXAMPLES / name).read_text().replace("127.0.0.1:14550", f"127.0.0.1:{port}")
    text = text.replace("127.0.0.1:14560", f"127.0.0.1:{port}")
    if extra:
        text = text.replace("\ngoals:", f"\n{extra}\ngoals:", 1)
    path = tmp_path / name
    path.write_text(text)
    return path, port


@pytest.fixture
def paper_on_port(tmp_path):
    return mission_on_free_port(tmp_path)


async def read_params(link, sysid: int, names: tuple[str, ...], timeout: float = 10.0) -> dict[str, tuple[float, int]]:
    """(value, MAV_PARAM_TYPE) of each named parameter, asked with PARAM_REQUEST_READ over an open link."""
    import asyncio
    import contextlib

    from pymavlink.dialects.v20 import ardupilotmega as mavlink

    seen: dict[str, tuple[float, int]] = {}

    async def answers() -> None:
        async with contextlib.aclosing(link.events()) as stream:
            for name in names:
                link.send(mavlink.MAVLink_param_request_read_message(sysid, 1, name.encode(), -1), sysid)
            async for ev in stream:
                msg = getattr(ev, "msg", None)
                if msg is not None and msg.get_type() == "PARAM_VALUE" and msg.param_id in names:
                    seen[msg.param_id] = (msg.param_value, msg.param_type)
                    if len(seen) == len(names):
                        return

    await asyncio.wait_for(answers(), timeout)
    return seen
