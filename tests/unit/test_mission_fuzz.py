"""Fuzz: 1,200 broken mission files, generated from fixed seeds (mutations of the bundled examples and
structural garbage), fed to the loader as `gcs` loads them, and to the planner and the item builder
for the ones that load. Only the project's errors may come out, and each case is bounded in time.
"""

from __future__ import annotations

import random
import signal
import subprocess
import sys
import time
from collections import Counter
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest
import yaml

from gcs.fleetplan import prepare
from missions import MissionFileError, load_mission
from missions.errors import ElaiaError
from missions.planner import PlannerConfig, plan
from tests.conftest import EXAMPLES
from vehicles.checks import CHECKS

CASES = 1_200
PER_CASE_S = 20.0  # generous (a loaded 2-core machine): a hang, not a slow case, is what this catches
SOLVER = PlannerConfig(time_limit=0.5, workers=1, seed=0, explain=False)
EXAMPLE_TEXTS = [p.read_text(encoding="utf-8") for p in sorted(EXAMPLES.glob("*.yaml"))]
HUGE = [
    "1.0e+300",
    "-1.0e+300",
    "1.0e+20",
    "1.0e-300",
    ".inf",
    "-.inf",
    ".nan",
    "99999999999999999999999",
    "-0.0",
    "0",
    "-1",
    "1e300",
    "0x7fffffff",
    "1_000_000_000_000",
    "3.4e+39",
    "2147483648",
]
UNICODE = ["é", "ß", "日本", "\u202e", "\u0301", "🚁", "\ufeff", "\u00a0", "\u2028", "Ω", "\U0001f600" * 50]
GARBAGE = [
    "[",
    "]",
    "{",
    "}",
    ":",
    "-",
    "? ",
    "&a ",
    "*a",
    "!!",
    "!x ",
    "|",
    ">",
    "'",
    '"',
    "#",
    "%YAML 1.1",
    "---",
    "...",
    "<<: ",
    ",",
    "\t",
    "\n",
    "  ",
    "@",
    "`",
]


class CaseTimeout(Exception):
    pass


def _alarm(signum, frame):
    raise CaseTimeout


# --- mutations: each takes the generator and a text, returns bytes ------------------------------------


def truncate(rng: random.Random, text: str) -> bytes:
    data = text.encode()
    return data[: rng.randrange(len(data))]


def flip_bytes(rng: random.Random, text: str) -> bytes:
    data = bytearray(text.encode())
    for _ in range(rng.randint(1, 8)):
        data[rng.randrange(len(data))] = rng.randrange(256)
    return bytes(data)


def shuffle_lines(rng: random.Random, text: str) -> bytes:
    lines = text.splitlines()
    for _ in range(rng.randint(1, 4)):
        i, j = rng.randrange(len(lines)), rng.randrange(len(lines))
        op = rng.choice(("swap", "drop", "dup", "indent", "dedent"))
        if op == "swap":
            lines[i], lines[j] = lines[j], lines[i]
        elif op == "drop":
            del lines[i]
        elif op == "dup":
            lines.insert(j, lines[i])
        elif op == "indent":
            lines[i] = "  " + lines[i]
        else:
            lines[i] = lines[i].lstrip()
        if not lines:
            break
    return "\n".join(lines).encode()


def _paths(x, path=()) -> Iterator[tuple]:
    yield path
    if isinstance(x, dict):
        for k, v in x.items():
            yield from _paths(v, (*path, k))
    elif isinstance(x, list):
        for i, v in enumerate(x):
            yield from _paths(v, (*path, i))


def _nested(rng: random.Random) -> object:
    out: object = rng.choice([1, "x", None])
    for _ in range(rng.randint(1, 40)):
        out = [out] if rng.random() < 0.5 else {"k": out}
    return out


REPLACEMENTS: list[Callable[[random.Random], object]] = [
    lambda r: r.choice(["", "x", "copter", "base", "udpin://127.0.0.1:99999", "FLYAWAY", "all", "any"]),
    lambda r: r.choice([0, -1, 1, 2**63, -(2**63), 10**30]),
    lambda r: r.choice([0.5, -0.2, 1e300, -1e300, 1e-300, float("inf"), float("nan"), 0.0001]),
    lambda r: r.choice([True, False, None]),
    lambda r: [],
    lambda r: {},
    lambda r: [r.random() * 1e6, "x", None],
    lambda r: {"unknown": 1, "all": ["nothing"]},
    _nested,
    lambda r: "".join(r.choice(UNICODE) for _ in range(r.randint(1, 5))),
    lambda r: "x" * r.choice([1, 300, 10_000]),
    lambda r: [0.2, 0.3],
]


def swap_types(rng: random.Random, text: str) -> bytes:
    data = yaml.safe_load(text)
    for _ in range(rng.randint(1, 3)):
        paths = [p for p in _paths(data) if p]
        path = rng.choice(paths)
        parent = data
        for k in path[:-1]:
            parent = parent[k]
        key = path[-1]
        new = rng.choice(REPLACEMENTS)(rng)
        if isinstance(parent, dict) and rng.random() < 0.2:
            parent[rng.choice(["sped", "kind", 7, "at", "recipes", "x" * 50])] = new  # a new or odd key
        else:
            parent[key] = new
    return yaml.safe_dump(data, allow_unicode=True).encode()


def huge_numbers(rng: random.Random, text: str) -> bytes:
    import re

    spots = [m.span() for m in re.finditer(r"(?<![\w.])-?\d+(?:\.\d+)?(?![\w.])", text)]
    for start, end in sorted(rng.sample(spots, min(len(spots), rng.randint(1, 4))), reverse=True):
        text = text[:start] + rng.choice(HUGE) + text[end:]
    return text.encode()


def unicode_noise(rng: random.Random, text: str) -> bytes:
    for _ in range(rng.randint(1, 5)):
        i = rng.randrange(len(text))
        text = text[:i] + rng.choice(UNICODE) + text[i:]
    encoding = rng.choice(["utf-8", "utf-8", "utf-8", "utf-16", "utf-16-le", "latin-1", "utf-32"])
    return text.encode(encoding, errors="replace")


def garbage(rng: random.Random, text: str) -> bytes:
    n = rng.randint(1, 200)
    return "".join(rng.choice(GARBAGE + [w + " " for w in text.split()[:50]]) for _ in range(n)).encode()


def deep(rng: random.Random, text: str) -> bytes:
    n = rng.choice([25, 100, 3_000, 50_000])
    shape = rng.choice(("flow-list", "flow-map", "block-map", "block-list", "mixed"))
    if shape == "flow-list":
        return ("[" * n + "]" * rng.choice([0, n])).encode()
    if shape == "flow-map":
        return ("{a: " * n + "1" + "}" * n).encode()
    if shape == "block-map":
        return "".join(f"{' ' * i}k:\n" for i in range(min(n, 3_000))).encode()
    if shape == "block-list":
        return "".join(f"{' ' * i}-\n" for i in range(min(n, 3_000))).encode()
    return text.replace("\ntasks:", "\ndeep: " + "[{a: " * (n // 10) + "\ntasks:", 1).encode()


def tags_and_aliases(rng: random.Random, text: str) -> bytes:
    choice = rng.randrange(5)
    if choice == 0:
        return text.replace(
            "speed: ",
            rng.choice(["speed: !metres ", "speed: !!str ", "speed: !!binary ", "speed: !!python/name:os.system "]),
            1,
        ).encode()
    if choice == 1:
        return text.replace("\ntasks:", "\nx: &a {k: 1}\ny:\n  <<: *a\ntasks:", 1).encode()
    if choice == 2:
        bomb = ["a0: &a0 [x, x, x, x, x, x, x, x, x]"] + [
            f"a{i}: &a{i} [{', '.join([f'*a{i - 1}'] * 9)}]" for i in range(1, 9)
        ]
        return ("\n".join(bomb) + "\n" + text).encode()
    if choice == 3:
        return text.replace("\ntasks:", "\nz: *missing\ntasks:", 1).encode()
    return (text + "\n---\n" + text).encode()


def offsets(rng: random.Random, text: str) -> bytes:
    """Points far away, latitude past a pole, bad ports: the plausible-looking mistakes."""
    subs = [
        ("lat: 43.5650", f"lat: {rng.choice([89.99, 223, -91, 90])}"),
        ("[600, 300]", f"[{rng.choice(['2.0e+7', '1.0e+5', '-99999'])}, 300]"),
        ("127.0.0.1:14550", rng.choice(["127.0.0.1:abc", "127.0.0.1:70000", "127.0.0.1", "127.0.0.1:"])),
        ("BRAKE", rng.choice(["FLYAWAY", "SELFDESTRUCT", "AUTO", "brake"])),
        ("duration: [5, 10]", "duration: [0.2, 0.3]"),
    ]
    for old, new in rng.sample(subs, rng.randint(1, 3)):
        text = text.replace(old, new)
    return text.encode()


MUTATIONS = [
    truncate,
    flip_bytes,
    shuffle_lines,
    swap_types,
    huge_numbers,
    unicode_noise,
    garbage,
    deep,
    tags_and_aliases,
    offsets,
]


def cases(n: int, seed: int = 13) -> Iterator[tuple[str, bytes]]:
    rng = random.Random(seed)
    for i in range(n):
        mutate = MUTATIONS[i % len(MUTATIONS)]
        text = rng.choice(EXAMPLE_TEXTS)
        yield f"{i}:{mutate.__name__}", mutate(rng, text)


def run_case(path: Path) -> str:
    """What happened to one file: 'refused', 'infeasible', 'planned' (only project errors are caught)."""
    try:
        mission = load_mission(path, checks=CHECKS)
    except MissionFileError as e:
        assert e.problems and all(p.message for p in e.problems)
        text = str(e)
        assert text.startswith(str(path)) and len(text) < 200_000, text[:500]
        return "refused"
    try:
        schedule = plan(mission, SOLVER)
        prepare(mission, schedule)  # the items of every vehicle, as the dry run and the upload build them
    except ElaiaError as e:
        return type(e).__name__
    return "planned"


def test_a_thousand_broken_files_give_only_project_errors(tmp_path):
    assert CASES >= 1_000
    seen: Counter[str] = Counter()
    old = signal.signal(signal.SIGALRM, _alarm)
    f = tmp_path / "m.yaml"
    slowest = (0.0, "")
    try:
        for name, data in cases(CASES):
            f.write_bytes(data)
            started = time.perf_counter()
            signal.setitimer(signal.ITIMER_REAL, PER_CASE_S)
            try:
                outcome = run_case(f)
            except CaseTimeout:
                pytest.fail(f"case {name} took more than {PER_CASE_S} s: {data[:300]!r}")
            except Exception as e:  # the point of the test: name the case that leaked it
                raise AssertionError(f"case {name} raised {type(e).__name__}: {e}; file: {data[:300]!r}") from e
            finally:
                signal.setitimer(signal.ITIMER_REAL, 0)
            took = time.perf_counter() - started
            slowest = max(slowest, (took, name))
            seen[outcome] += 1
    finally:
        signal.signal(signal.SIGALRM, old)
    print(f"outcomes: {dict(seen)}; slowest case {slowest[1]} {slowest[0]:.2f} s")
    assert seen["refused"] > CASES // 2  # most are broken,
    assert seen["planned"] > 20  # and some mutations stay valid: the planner and item builder see them too


def test_the_generated_cases_are_the_same_every_time():
    assert [d for _, d in cases(50)] == [d for _, d in cases(50)]


def test_gcs_plan_gives_exit_2_or_3_and_no_traceback_on_a_sample(tmp_path):
    # the CLI end of the same cases: a subprocess each, so a sample
    picked = [c for i, c in enumerate(cases(CASES)) if i % 60 == 0]
    for name, data in picked:
        f = tmp_path / "m.yaml"
        f.write_bytes(data)
        r = subprocess.run(
            [sys.executable, "-m", "gcs.cli", "plan", str(f), "--workers", "1", "--time-limit", "1", "--quiet"],
            capture_output=True,
            text=True,
            timeout=120,
        )
        assert "Traceback" not in r.stderr, (name, r.stderr)
        assert r.returncode in (0, 2, 3) or "no plan found" in r.stderr, (name, r.returncode, r.stderr)
        if r.returncode == 2:
            assert str(f) in r.stderr, (name, r.stderr)
