from __future__ import annotations

import socket
from pathlib import Path

import pytest

from tests.conftest import EXAMPLES


def free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def mission_on_free_port(tmp_path: Path, name: str = "paper.yaml", extra: str = "") -> tuple[Path, int]:
    """A copy of a bundled mission whose vehicles share a free GCS port on 127.0.0.1."""
    port = free_udp_port()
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
