"""SVG pictures of a plan for reports and reviews: the timeline (Gantt per vehicle) and the team plan tree.

Pure string building, no Textual and no I/O: the caller writes the files.
"""

from __future__ import annotations

from collections.abc import Iterable
from xml.sax.saxutils import escape, quoteattr

from gcs.views.gantt import gantt_rows, horizon, nice_step
from gcs.views.plan_tree import TreeNode, span
from missions.model import Mission
from missions.schedule import Schedule

FONT = 'font-family="DejaVu Sans Mono, Menlo, monospace" font-size="12"'
STYLE = """
  .task { fill: #4a7fb5; stroke: #1f3f60; }
  .task.late { fill: #c0392b; }
  .travel { fill: #d5dde5; stroke: #9aa8b5; }
  .node { fill: #eef2f6; stroke: #6b7c8c; }
  .node.active { fill: #ffe9a8; stroke: #b8860b; }
  .span { fill: #4a7fb5; }
  .axis, .edge { stroke: #9aa8b5; }
  .now { stroke: #d35400; stroke-width: 2; }
  text { fill: #1b2733; }
  text.on-bar { fill: #ffffff; }
  text.beside { paint-order: stroke; stroke: #ffffff; stroke-width: 3px; stroke-linejoin: round; }
"""


def _svg(width: float, height: float, body: Iterable[str], title: str) -> str:
    return (
        "\n".join(
            [
                f'<svg xmlns="http://www.w3.org/2000/svg" width="{width:.0f}" height="{height:.0f}" '
                f'viewBox="0 0 {width:.0f} {height:.0f}" {FONT}>',
                f"<title>{escape(title)}</title>",
                f"<style>{STYLE}</style>",
                f'<rect x="0" y="0" width="{width:.0f}" height="{height:.0f}" fill="#ffffff"/>',
                *body,
                "</svg>",
            ]
        )
        + "\n"
    )


def _axis(x0: float, y: float, plot: float, end: float, y_bottom: float) -> list[str]:
    out = [f'<line class="axis" x1="{x0:.1f}" y1="{y:.1f}" x2="{x0 + plot:.1f}" y2="{y:.1f}"/>']
    step = nice_step(end, 10)
    t = 0.0
    while t <= end + 1e-9:
        x = x0 + t / end * plot
        out.append(
            f'<line class="axis" x1="{x:.1f}" y1="{y:.1f}" x2="{x:.1f}" y2="{y_bottom:.1f}" stroke-dasharray="2,4"/>'
        )
        out.append(f'<text x="{x:.1f}" y="{y - 4:.1f}" text-anchor="middle">{t:g}</text>')
        t += step
    return out


CHAR_W = 7.3  # px per character of the 12 px monospace font
RIGHT = 20.0  # px of margin right of the plot


def _plot_width(rows, width: float, label_w: float, end: float) -> float:
    """The plot's width such that the label of every task too short to hold it, written after the bar,
    stays inside the picture (the last task's among them)."""
    plot = width - label_w - RIGHT
    for _ in range(8):  # narrowing the plot can push more labels out of their bars: until it settles
        fits = plot
        for row in rows:
            for lane in row.lanes:
                for bar in lane:
                    if bar.kind != "task":
                        continue
                    w = max(1.0, (bar.end - bar.start) / end * plot)
                    text_w = CHAR_W * len(bar.label)
                    if w > text_w + 6 or bar.end <= 0:
                        continue
                    # label_w + end_t / end * plot + 2 + text_w <= width - 8
                    fits = min(fits, (width - 10 - text_w - label_w) * end / bar.end)
        if fits >= plot - 0.5:
            return plot
        plot = max(width * 0.3, fits)
    return plot


def timeline_svg(
    mission: Mission, schedule: Schedule, *, now: float | None = None, late: Iterable[str] = (), width: int = 960
) -> str:
    """The plan as a Gantt chart: a row per vehicle (more lanes where tasks overlap), tasks and travel as bars.

    Every task is named: inside its bar where the name fits, else just after it, inside the picture; the
    names are drawn last, over a white halo, so that no bar hides them."""
    late_set = set(late)
    rows = gantt_rows(schedule, mission)
    label_w, lane_h, top = 70.0, 22.0, 40.0
    end = max(horizon(schedule), now or 0.0)
    plot = _plot_width(rows, width, label_w, end)
    lanes = sum(len(r.lanes) for r in rows)
    bottom = top + lanes * lane_h + 8 * len(rows)
    height = bottom + 40

    def x(t: float) -> float:
        return label_w + t / end * plot

    body = [
        f'<text x="8" y="18" font-weight="bold">{escape(schedule.mission)}: {escape(schedule.status)}, '
        f"makespan {schedule.makespan:g} s, objective {schedule.objective:g}</text>"
    ]
    body += _axis(label_w, top - 6, plot, end, bottom)
    names: list[str] = []  # drawn after every bar
    y = top
    for row in rows:
        body.append(f'<text x="8" y="{y + 15:.1f}" font-weight="bold">{escape(row.vehicle)}</text>')
        for lane in row.lanes:
            for bar in lane:
                x0, w = x(bar.start), max(1.0, x(bar.end) - x(bar.start))
                tip = f"{bar.label}: {bar.detail}, {bar.start:g}–{bar.end:g} s"
                if bar.kind == "travel":
                    body.append(
                        f'<rect class="travel" x="{x0:.1f}" y="{y + 7:.1f}" width="{w:.1f}" height="8" '
                        f"data-vehicle={quoteattr(row.vehicle)}><title>{escape(tip)}</title></rect>"
                    )
                    continue
                cls = "task late" if bar.task in late_set else "task"
                body.append(
                    f'<rect class="{cls}" x="{x0:.1f}" y="{y + 2:.1f}" width="{w:.1f}" height="{lane_h - 4:.0f}" '
                    f"data-task={quoteattr(bar.task or '')} data-vehicle={quoteattr(row.vehicle)}>"
                    f"<title>{escape(tip)}</title></rect>"
                )
                task = quoteattr(bar.task or "")
                if w > CHAR_W * len(bar.label) + 6:
                    names.append(
                        f'<text class="on-bar" x="{x0 + 3:.1f}" y="{y + 15:.1f}" data-label={task}>'
                        f"{escape(bar.label)}</text>"
                    )
                else:
                    names.append(
                        f'<text class="beside" x="{x0 + w + 2:.1f}" y="{y + 15:.1f}" data-label={task}>'
                        f"{escape(bar.label)}</text>"
                    )
            y += lane_h
        y += 8
    body += names
    if now is not None:
        body.append(f'<line class="now" x1="{x(now):.1f}" y1="{top - 6:.1f}" x2="{x(now):.1f}" y2="{bottom:.1f}"/>')
    legend = "blue: task · grey: travel · red: late" + (f" · orange line: now ({now:g} s)" if now is not None else "")
    body.append(f'<text x="{label_w:.0f}" y="{bottom + 24:.1f}">{escape(legend)}</text>')
    return _svg(width, height, body, f"plan timeline of {schedule.mission}")


def hierarchy_svg(root: TreeNode, *, title: str = "team plan", width: int = 960) -> str:
    """The team-plan tree as an outline (subteam, what, span) beside a time bar per node."""
    nodes = list(_depth_first(root))
    row_h, top, indent = 20.0, 36.0, 16.0
    deepest = max(d for d, _ in nodes)
    text_w = min(width * 0.6, 60 + indent * deepest + 7.2 * max(len(n.label) for _, n in nodes))
    plot_x, plot = text_w + 10, width - text_w - 20
    end = max(1.0, max(n.end for _, n in nodes))
    height = top + row_h * len(nodes) + 20
    body = [f'<text x="8" y="18" font-weight="bold">{escape(title)}</text>']
    body += _axis(plot_x, top - 6, plot, end, height - 20)
    where: dict[int, tuple[float, float]] = {}
    for i, (depth, n) in enumerate(nodes):
        y = top + i * row_h
        x0 = 8 + depth * indent
        where[id(n)] = (x0, y)
        cls = "node active" if n.active else "node"
        body.append(
            f'<rect class="{cls}" x="{x0:.1f}" y="{y + 2:.1f}" width="{text_w - x0:.1f}" height="{row_h - 4:.0f}" '
            f"data-node={quoteattr(n.id)}><title>{escape(n.detail or n.label)}</title></rect>"
        )
        body.append(f'<text x="{x0 + 4:.1f}" y="{y + 14:.1f}">{escape(n.label)}</text>')
        bx = plot_x + n.start / end * plot
        bw = max(1.5, (n.end - n.start) / end * plot)
        body.append(
            f'<rect class="span" x="{bx:.1f}" y="{y + 6:.1f}" width="{bw:.1f}" height="{row_h - 12:.0f}">'
            f"<title>{escape(span(n.start, n.end))}</title></rect>"
        )
    for _depth, n in nodes:
        px, py = where[id(n)]
        for c in n.children:
            cx, cy = where[id(c)]
            body.append(
                f'<path class="edge" fill="none" d="M{px + 6:.1f},{py + row_h - 2:.1f} '
                f'V{cy + row_h / 2:.1f} H{cx:.1f}"/>'
            )
    return _svg(width, height, body, title)


def _depth_first(n: TreeNode, depth: int = 0):
    yield depth, n
    for c in n.children:
        yield from _depth_first(c, depth + 1)
