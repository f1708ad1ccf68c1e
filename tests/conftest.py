from __future__ import annotations

from pathlib import Path

import pytest

from missions import Mission, load_mission

REPO = Path(__file__).resolve().parent.parent
EXAMPLES = REPO / "missions" / "examples"


@pytest.fixture(scope="session")
def paper_mission() -> Mission:
    return load_mission(EXAMPLES / "paper.yaml")
