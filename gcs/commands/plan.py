"""Solve a mission and print its schedule (a table, or the plan JSON with --json)."""

from __future__ import annotations

import argparse

from gcs.arguments import add_solver_arguments


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("file", help="mission.yaml")
    p.add_argument("--json", action="store_true", help="print the plan JSON (the contract of docs/design.md)")
    p.add_argument(
        "--out",
        metavar="PLAN.json",
        help="also write the plan JSON to this file, for --plan of upload, run, console and demo",
    )
    add_solver_arguments(p)


def run(args: argparse.Namespace) -> int:
    from gcs.planning import save_plan, solve_file

    _, schedule = solve_file(args)
    text = schedule.to_json(indent=2)
    if args.out:
        save_plan(args.out, text)
    if args.json:
        print(text)
    else:
        print(format_schedule(schedule))
    return 0


def format_schedule(s) -> str:
    """The schedule as an operator reads it: one row per task, then travel and dropped tasks."""
    rows = [("task", "recipe", "vehicles (services)", "at", "start", "end")]
    for t in s.tasks:
        who = "; ".join(
            f"{v} ({', '.join(f'{k}×{n}' if n > 1 else k for k, n in u.items())})" for v, u in sorted(t.agents.items())
        )
        rows.append((t.task, t.recipe, who, t.at or "-", f"{t.start:g}", f"{t.end:g}"))
    widths = [max(len(r[i]) for r in rows) for i in range(len(rows[0]))]
    lines = [
        f"mission {s.mission}: {s.status}, objective {s.objective:g}, makespan {s.makespan:g} s, "
        f"solved in {s.solve_seconds:.2f} s",
        "",
    ]
    for j, r in enumerate(rows):
        lines.append(
            "  ".join(
                c.ljust(w) if i < 4 else c.rjust(w) for i, (c, w) in enumerate(zip(r, widths, strict=True))
            ).rstrip()
        )
        if j == 0:
            lines.append("  ".join("-" * w for w in widths))
    if s.travel:
        lines += ["", "travel:"]
        for leg in s.travel:
            lines.append(f"  {leg.agent}: {' -> '.join(leg.path)}  {leg.start:g}-{leg.end:g} s")
    if s.goals:
        lines += ["", "goals:"]
        lines += [f"  {g.goal} ({g.op}): {'met by ' + ', '.join(g.tasks) if g.met else 'NOT met'}" for g in s.goals]
    if s.dropped:
        lines += ["", "dropped (not required, reward lost): " + ", ".join(s.dropped)]
    if s.stats.get("reproducible") is False:
        lines += [
            "",
            "not reproducible: the optimum was not proven within the time limit, so another run may "
            "give another plan; save this one (--out) and fly it with --plan",
        ]
    return "\n".join(lines)
