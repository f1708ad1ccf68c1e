"""Upload progress: a bar per vehicle, shown from the first progress of an upload until the next upload."""

from __future__ import annotations

from textual.app import ComposeResult
from textual.containers import Horizontal, Vertical
from textual.widgets import Label, ProgressBar


class UploadPanel(Vertical):
    """`progress(vehicle, done, total)` adds or advances that vehicle's bar."""

    DEFAULT_CSS = """
    UploadPanel { height: auto; max-height: 6; display: none; }
    UploadPanel.-active { display: block; }
    UploadPanel Horizontal { height: 1; }
    UploadPanel Label { width: 24; }
    UploadPanel ProgressBar { width: 1fr; }
    """

    def __init__(self, **kw) -> None:
        super().__init__(**kw)
        self._bars: dict[str, ProgressBar] = {}  # vehicle names need not be valid widget ids
        self._labels: dict[str, Label] = {}

    def compose(self) -> ComposeResult:
        yield from ()

    def reset(self) -> None:
        self._bars.clear()
        self._labels.clear()
        self.remove_children()
        self.remove_class("-active")

    def progress(self, vehicle: str, done: int, total: int, failed: str | None = None) -> None:
        bar = self._bars.get(vehicle)
        if bar is None:
            bar = self._bars[vehicle] = ProgressBar(total=max(total, 1), show_eta=False)
            self._labels[vehicle] = Label(f"upload {vehicle}")
            self.mount(Horizontal(self._labels[vehicle], bar))
            self.add_class("-active")
        bar.update(total=max(total, 1), progress=done)
        self._labels[vehicle].update(f"✗ {vehicle}: {failed}" if failed else f"upload {vehicle}")
