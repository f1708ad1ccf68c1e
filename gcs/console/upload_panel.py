"""Upload progress: a bar per vehicle, shown while an upload runs and for a moment after every one is done;
a failed upload stays in view until the next one. The next upload shows the panel again."""

from __future__ import annotations

from textual.app import ComposeResult
from textual.containers import Horizontal, Vertical
from textual.widgets import Label, ProgressBar

LINGER_S = 2.0  # wall seconds the finished bars stay in view


class UploadPanel(Vertical):
    """`progress(vehicle, done, total)` adds or advances that vehicle's bar; a call that changes nothing is
    ignored, so that the app may hand it every upload in each state."""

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
        self._shown: dict[str, tuple[int, int, str | None]] = {}

    def compose(self) -> ComposeResult:
        yield from ()

    def reset(self) -> None:
        self._bars.clear()
        self._labels.clear()
        self._shown.clear()
        self.remove_children()
        self.remove_class("-active")

    @property
    def finished(self) -> bool:
        """Every upload shown has all its items acknowledged (none failed)."""
        return bool(self._shown) and all(
            done >= total and failed is None for done, total, failed in self._shown.values()
        )

    def progress(self, vehicle: str, done: int, total: int, failed: str | None = None) -> None:
        value = (done, total, failed)
        if self._shown.get(vehicle) == value:
            return
        if self._shown and not self.has_class("-active"):  # the last upload was done and hidden: a new one
            self.reset()
        self._shown[vehicle] = value
        bar = self._bars.get(vehicle)
        if bar is None:
            bar = self._bars[vehicle] = ProgressBar(total=max(total, 1), show_eta=False)
            self._labels[vehicle] = Label(f"upload {vehicle}")
            self.mount(Horizontal(self._labels[vehicle], bar))
        self.add_class("-active")
        bar.update(total=max(total, 1), progress=done)
        self._labels[vehicle].update(f"✗ {vehicle}: {failed}" if failed else f"upload {vehicle}")
        if self.finished:
            self.set_timer(LINGER_S, self._hide_if_finished)

    def _hide_if_finished(self) -> None:
        if self.finished:
            self.remove_class("-active")
