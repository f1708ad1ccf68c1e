"""The plan timeline: a character Gantt chart per vehicle of tasks and travel, with the now-line; under it each
survey task over the span of its pieces (T#k)."""

from __future__ import annotations

from typing import Any

from rich.text import Text
from textual.reactive import reactive
from textual.widget import Widget

from gcs.console.model import ConsoleState
from gcs.console.survey_layers import survey_spans
from gcs.views.gantt import Bar, gantt_rows, horizon, nice_step, pack_lanes

LABEL = 6  # columns for the vehicle name
SURVEY_ROW = "survey"  # the label of the rows of survey tasks, under the vehicles'


def draw_timeline(state: ConsoleState, width: int) -> Text:
    """The chart as text `width` columns wide; tasks read as [name], travel as ·, late as !name!."""
    out = Text(no_wrap=True, overflow="crop")
    schedule = state.schedule
    if schedule is None:
        out.append("no plan yet: press p to plan", style="dim")
        return out
    cols = max(10, width - LABEL)
    end = max(horizon(schedule), state.now or 0.0)

    def col(t: float) -> int:
        return min(cols - 1, max(0, round(t / end * (cols - 1))))

    now_col = col(state.now) if state.now is not None else None
    out.append_text(_axis(end, cols, col))
    rows = [(row.vehicle, row.lanes) for row in gantt_rows(schedule, state.mission)]
    spans = survey_spans(state)
    if spans:  # each survey task over its pieces, which the vehicles' rows show one by one
        bars = [
            Bar(
                kind="task",
                label=f"{s.task} ({_pieces(s)}: {', '.join(s.vehicles)})",
                start=s.start,
                end=s.end,
                task=s.task,
            )
            for s in spans
        ]
        rows.append((SURVEY_ROW, pack_lanes(bars)))
    late = state.late_tasks | {s.task for s in spans if s.late}
    done = state.done_tasks | {s.task for s in spans if s.done}
    for name, lanes in rows:
        for i, lane in enumerate(lanes):
            out.append("\n" + (name if i == 0 else "").ljust(LABEL)[:LABEL], style="bold" if i == 0 else "")
            out.append_text(_lane(lane, cols, col, now_col, late, done))
    legend = "[task]  ··· travel  !late!" + (f"  {SURVEY_ROW}: a survey over its pieces T#k" if spans else "")
    if state.now is not None:
        legend += f"  │ now {state.now:.0f} s"
    out.append("\n" + " " * LABEL + legend, style="dim")
    return out


def _lane(lane, cols: int, col, now_col: int | None, late: frozenset[str], done: frozenset[str]) -> Text:
    """One lane of bars as `cols` cells: tasks as [name], travel as ·, the now-line across."""
    chars = [" "] * cols
    styles: list[str] = [""] * cols
    for bar in lane:
        a, b = col(bar.start), max(col(bar.start) + 1, col(bar.end))
        if bar.kind == "travel":
            for c in range(a, min(b, cols)):
                if chars[c] == " ":
                    chars[c], styles[c] = "·", "dim"
            continue
        is_late = bar.task in late
        text = _fit(bar.label, b - a, "!" if is_late else None)
        style = "bold white on red" if is_late else ("reverse dim" if bar.task in done else "reverse")
        for k, ch in enumerate(text):
            if a + k < cols:
                chars[a + k], styles[a + k] = ch, style
    if now_col is not None:
        styles[now_col] = "bold yellow"
        if chars[now_col] in (" ", "·"):
            chars[now_col] = "│"
    out = Text()
    for ch, st in zip(chars, styles, strict=True):
        out.append(ch, style=st or None)
    return out


def _axis(end: float, cols: int, col) -> Text:
    step = nice_step(end, max(1, cols // 10))
    line = [" "] * cols
    t = 0.0
    while t <= end + 1e-9:
        label = f"{t:g}"
        c = col(t)
        if c + len(label) <= cols and all(ch == " " for ch in line[max(0, c - 1) : c + len(label)]):
            line[c : c + len(label)] = label
        t += step
    return Text("s".ljust(LABEL) + "".join(line), style="dim")


def _pieces(span) -> str:
    return "1 piece" if len(span.pieces) == 1 else f"{len(span.pieces)} pieces"


def _fit(name: str, n: int, mark: str | None) -> str:
    """`name` inside a bar `n` cells wide: [name===], truncated when short; `mark` wraps late tasks."""
    left, right = (mark, mark) if mark else ("[", "]")
    if n <= 0:
        return ""
    if n == 1:
        return mark or name[:1]
    inner = n - 2
    body = name[:inner].ljust(inner, "=")
    return left + body + right


class Timeline(Widget):
    """Gantt chart of the current plan; the now-line follows `ConsoleState.now`, not the wall clock."""

    DEFAULT_CSS = "Timeline { height: auto; }"

    state: reactive[ConsoleState | None] = reactive(None)

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self._lines = 0  # the height last drawn: a new layout (costly, on the one loop) only when it changes

    def watch_state(self, state: ConsoleState | None) -> None:
        lines = len(self.render().plain.splitlines())
        if lines != self._lines:
            self._lines = lines
            self.refresh(layout=True)

    def render(self) -> Text:
        if self.state is None:
            return Text("")
        return draw_timeline(self.state, self.size.width or 80)
