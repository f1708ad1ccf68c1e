"""Issue 13, finding 6: hostile mission files. Each gets exit 2 with file, line and reason (or exit 3),
never a traceback, a hang or a plan that cannot be flown; one test per finding."""

from __future__ import annotations

import os
import subprocess
import time
from pathlib import Path

import pytest

from missions import MissionFileError, load_mission, parse_mission
from missions.errors import PlanningError
from missions.limits import LIMITS, Limits
from missions.model import Recipe
from missions.planner import PlannerConfig, plan
from tests.harness import gcs
from tests.unit.test_mission_loader import GOOD
from vehicles.checks import CHECKS

SOLVER = PlannerConfig(time_limit=10, workers=1, seed=0)


def refused(text: str | bytes, tmp_path: Path, **kw) -> list[str]:
    """The loader's messages for a file holding `text` (as gcs loads it: bytes, with the vehicle checks)."""
    f = tmp_path / "m.yaml"
    f.write_bytes(text if isinstance(text, bytes) else text.encode())
    with pytest.raises(MissionFileError) as e:
        load_mission(f, checks=CHECKS, **kw)
    msgs = str(e.value).splitlines()
    assert all(m.startswith(str(f)) for m in msgs), msgs  # every line names the file
    return [m[len(str(f)) :] for m in msgs]


def gcs_plan(path: Path, *extra: str) -> subprocess.CompletedProcess:
    return gcs("plan", str(path), "--workers", "1", "--time-limit", "5", *extra, timeout=120)


# --- bytes that are not UTF-8 text --------------------------------------------------------------


def test_a_binary_file_is_not_utf8_text(tmp_path):
    (msg,) = refused(b"\x89PNG\r\n\x1a\n\x00\x00\x00\rIHDR" + bytes(range(256)), tmp_path)
    assert msg.startswith(":1: not UTF-8 text: byte 0x89 at offset 0")


def test_utf16_with_and_without_a_byte_order_mark(tmp_path):
    (msg,) = refused(GOOD.encode("utf-16"), tmp_path)
    assert msg == ":1: the file is UTF-16 text (it starts with a UTF-16 byte-order mark); save it as UTF-8"
    (msg,) = refused(GOOD.encode("utf-16-le"), tmp_path)
    assert msg.startswith(":1: control character U+0000 at column 2") and "UTF-16" in msg


def test_a_utf8_byte_order_mark_is_fine(tmp_path):
    f = tmp_path / "m.yaml"
    f.write_bytes(b"\xef\xbb\xbf" + GOOD.encode())
    assert load_mission(f).name == "m"


def test_a_control_character_is_named_with_its_line(tmp_path):
    (msg,) = refused(GOOD.replace("speed: 10", "speed: 1\x070"), tmp_path)
    assert msg.startswith(":12: control character U+0007 at column 13")


# --- structure ------------------------------------------------------------------------------------


def test_50000_nested_brackets_are_refused_at_the_limit(tmp_path):
    started = time.perf_counter()
    (msg,) = refused("[" * 50_000, tmp_path)
    # libyaml stops it itself (its own depth limit, 1,000) when it scans ahead; else the loader at 21
    assert msg in (
        f":1: nested more than {LIMITS.depth} levels deep (a mission file needs 7)",
        ":1: not valid YAML: exceeded maximum nesting depth",
    ), msg
    assert time.perf_counter() - started < 30  # generous: it stops at level 21, not 50,000 (no RecursionError)


def test_a_3000_deep_mapping_is_refused_with_its_line(tmp_path):
    text = "".join(f"{'  ' * i}k{i}:\n" for i in range(3000)) + "  " * 3000 + "x: 1\n"
    (msg,) = refused(text, tmp_path)
    assert msg.startswith(f":{LIMITS.depth + 1}: k0.k1.")
    assert msg.endswith(f"nested more than {LIMITS.depth} levels deep (a mission file needs 7)")


def test_a_custom_tag_is_refused_with_its_line(tmp_path):
    (msg,) = refused(GOOD.replace("speed: 10", "speed: !metres 10"), tmp_path)
    assert msg.startswith(":12: vehicles.a.speed: unknown YAML tag '!metres' on '10'")


def test_a_python_tag_is_refused(tmp_path):
    (msg,) = refused(GOOD.replace("speed: 10", "speed: !!python/object/apply:os.system [echo]"), tmp_path)
    assert "unknown YAML tag 'tag:yaml.org,2002:python/object/apply:os.system'" in msg


def test_a_merge_key_is_refused(tmp_path):
    text = GOOD.replace("    speed: 10\n", "    <<: {speed: 10}\n")
    (msg,) = refused(text, tmp_path)
    assert msg == ":12: vehicles.a: merge keys ('<<:') are not supported in a mission file; write the keys out"


def test_an_anchor_bomb_is_refused_before_it_grows(tmp_path):
    lines = ["a0: &a0 [x, x, x, x, x, x, x, x, x, x]"]
    lines += [f"a{i}: &a{i} [{', '.join([f'*a{i - 1}'] * 10)}]" for i in range(1, 10)]  # 10^10 values
    started = time.perf_counter()
    (msg,) = refused("\n".join(lines) + "\n", tmp_path)
    assert msg.startswith(":4: a3: aliases (*name) add more than 10,000 values in all")
    assert time.perf_counter() - started < 30


def test_a_few_aliases_are_fine(tmp_path):
    text = GOOD.replace(
        "      - {name: r, needs: {cam: 1}, duration: [5, 10]}",
        "      - &look {name: r, needs: {cam: 1}, duration: [5, 10]}",
    )
    text = text.replace("      - {name: r, needs: {fly: 1}, duration: 5}", "      - *look")
    f = tmp_path / "m.yaml"
    f.write_text(text.replace("needs: {cam: 1}", "needs: {cam: 1, fly: 1}"))
    m = load_mission(f)
    assert m.tasks["back"].recipes == m.tasks["look"].recipes


def test_a_loop_of_aliases_and_a_second_document(tmp_path):
    (msg,) = refused("a: &x [1, *x]\n", tmp_path)
    assert msg == ":1: a: alias *x refers to a value that contains it (a loop)"
    (msg,) = refused(GOOD + "---\nmission: other\n", tmp_path)
    assert msg == ":25: a second YAML document ('---'); a mission file is one document"


def test_a_fifo_is_not_read_and_a_directory_is_named(tmp_path):
    fifo = tmp_path / "m.yaml"
    os.mkfifo(fifo)
    with pytest.raises(MissionFileError, match="cannot read file: not a regular file"):
        load_mission(fifo)  # opening it would block until a writer came
    with pytest.raises(MissionFileError, match="cannot read file: a directory"):
        load_mission(tmp_path)


# --- size limits, stated in the error ----------------------------------------------------------------


def test_a_file_past_the_size_limit_is_not_read_whole(tmp_path):
    f = tmp_path / "m.yaml"
    with f.open("wb") as out:
        out.truncate(LIMITS.file_bytes + 10)  # sparse: a huge file at no cost
    with pytest.raises(MissionFileError) as e:
        load_mission(f)
    assert str(e.value) == (
        f"{f}: the file is {LIMITS.file_bytes + 1:,} bytes; a mission file is at most "
        f"{LIMITS.file_bytes:,} bytes (16 MiB)"
    )


@pytest.mark.parametrize(
    "limits, expected",
    [
        (Limits(points=1), ":4: map.points: 2 points; a mission file has at most 1 (the loader's limit)"),
        (Limits(vehicles=0), ":6: vehicles: 1 vehicles; a mission file has at most 0 (the loader's limit)"),
        (Limits(tasks=1), ":14: tasks: 2 tasks; a mission file has at most 1 (the loader's limit)"),
        (Limits(nodes=10), ":4: more than 10 values in the file (the limit for a mission file)"),
    ],
)
def test_counts_past_their_limit_are_stated(tmp_path, limits, expected):
    assert refused(GOOD, tmp_path, limits=limits) == [expected]


# --- numbers: bounds with units -----------------------------------------------------------------------


@pytest.mark.parametrize(
    "old, new, expected",
    [
        (
            "duration: [5, 10]",
            "duration: [5, 1.0e+300]",
            ":18: tasks.look.recipes[0].duration[1]: must be at most 604,800 s, got 1e+300",
        ),
        (
            "duration: [5, 10]",
            "duration: [5, 1.0e+20]",
            ":18: tasks.look.recipes[0].duration[1]: must be at most 604,800 s, got 1e+20",
        ),
        ("speed: 10", "speed: 1.0e-300", ":12: vehicles.a.speed: must be at least 0.1 m/s, got 1e-300"),
        ("speed: 10", "speed: 1.0e+20", ":12: vehicles.a.speed: must be at most 100 m/s, got 1e+20"),
        (
            "speed: 10",
            "speed: 10\n    altitude: 1.0e+30",
            ":13: vehicles.a.altitude: must be at most 10,000 m above home, got 1e+30",
        ),
        (
            "services: {fly: 1, cam: 1}",
            "services: {fly: 1, cam: 100000000000000000000}",
            ":13: vehicles.a.services.cam: must be at most 1,000, got 1e+20",
        ),
        (
            "duration: [5, 10]",
            "duration: [5, 10], cost: 1.0e+300",
            ":18: tasks.look.recipes[0].cost: must be at most 1,000,000, got 1e+300",
        ),
        (
            "origin: {lat: 43.5, lon: 1.4}",
            "origin: {lat: 43.5, lon: 1.4, alt: 1.0e+30}",
            ":2: origin.alt: must be at most 10,000 m, got 1e+30",
        ),
        (
            "origin: {lat: 43.5, lon: 1.4}",
            "origin: {lat: 223, lon: 1.4}",
            ":2: origin.lat: latitude must be within [-90, 90] degrees, got 223",
        ),
    ],
)
def test_absurd_numbers_are_refused_with_bound_and_unit(tmp_path, old, new, expected):
    assert refused(GOOD.replace(old, new), tmp_path) == [expected]


def test_yaml_1_1_exponent_without_a_dot_is_explained(tmp_path):
    (msg,) = refused(GOOD.replace("duration: [5, 10]", "duration: [5, 1e300]"), tmp_path)
    assert msg == (
        ":18: tasks.look.recipes[0].duration[1]: expected a number, got text '1e300' (YAML reads it as "
        "text: write it with a dot and a signed exponent, e.g. 1.0e+5, or in full)"
    )


def test_a_point_20000_km_away_and_one_past_the_pole(tmp_path):
    (msg,) = refused(GOOD.replace("ridge: [100, 0]", "ridge: [100, 20000000]"), tmp_path)
    assert msg == ":4: map.points.ridge[1]: must be at most 100,000 m (north of origin), got 2e+07"
    (msg,) = refused(GOOD.replace("lat: 43.5", "lat: 89.9").replace("ridge: [100, 0]", "ridge: [100, 50000]"), tmp_path)
    assert msg.startswith(":4: map.points.ridge: [100, 50000] m from origin (89.9, 1.4) is at latitude 90.34")


def test_the_planner_refuses_a_horizon_it_cannot_count(paper_mission):
    # a Mission built in code, past the loader's bounds: a PlanningError, not OR-Tools' TypeError
    from dataclasses import replace

    t = paper_mission.tasks["stereo"]
    huge = replace(t, recipes=(Recipe(name="r", needs=t.recipes[0].needs, duration=(1.0, 1e300)),))
    mission = replace(paper_mission, tasks={**paper_mission.tasks, "stereo": huge})
    with pytest.raises(PlanningError) as e:
        plan(mission, SOLVER)
    assert e.value.status == "invalid" and "the planner counts at most" in str(e.value)


def test_a_fifth_of_a_second_is_planned_as_written(tmp_path):
    m = parse_mission(GOOD.replace("duration: [5, 10]", "duration: [0.2, 0.3]"))
    s = plan(m, SOLVER)
    (look,) = [t for t in s.tasks if t.task == "look"]
    assert 0.2 - 1e-9 <= look.end - look.start <= 0.3 + 1e-9, look  # was planned as 0 s


# --- links, modes and commands -------------------------------------------------------------------------


@pytest.mark.parametrize(
    "url, expected",
    [
        ("udpin://127.0.0.1:abc", "the port must be a number within 1..65535, got 'abc' in 'udpin://127.0.0.1:abc'"),
        ("udpin://127.0.0.1:70000", "the port must be within 1..65535, got 70000 in 'udpin://127.0.0.1:70000'"),
        ("udpin://127.0.0.1:0", "the port must be within 1..65535, got 0 in 'udpin://127.0.0.1:0'"),
        ("udpin://127.0.0.1", "expected udpin:HOST:PORT or udpin://HOST:PORT, got 'udpin://127.0.0.1'"),
        ("udpin://:14550", "expected udpin:HOST:PORT or udpin://HOST:PORT, got 'udpin://:14550'"),
        ("udpin:127.0.0.1", "expected udpin:HOST:PORT or udpin://HOST:PORT, got 'udpin:127.0.0.1'"),
        ("tcp:127.0.0.1:abc", "the port must be a number within 1..65535, got 'abc' in 'tcp:127.0.0.1:abc'"),
        (
            "udp://127.0.0.1:14550",
            "'udp://127.0.0.1:14550': say udpin: (this GCS listens) or udpout: (it sends to HOST:PORT)",
        ),
        ("udp:127.0.0.1:14550", "'udp:127.0.0.1:14550': say udpin: (this GCS listens) or udpout:"),
        ("radio", "expected a link (udpin:HOST:PORT, udpout:HOST:PORT, tcp:HOST:PORT, tcpin:HOST:PORT, DEVICE,BAUD"),
        (
            "serial:///dev/ttyUSB0",
            "expected DEVICE,BAUD or serial://DEVICE:BAUD, e.g. /dev/ttyUSB0,57600, got 'serial:///dev/ttyUSB0'",
        ),
    ],
)
def test_malformed_link_urls(tmp_path, url, expected):
    (got,) = refused(GOOD.replace("udpin://127.0.0.1:14550", url), tmp_path)
    assert got.startswith(f":10: vehicles.a.link: {expected}")


def test_good_link_urls_load():
    for url in ("udpout://10.0.0.2:14550", "tcp://[::1]:5760", "serial:///dev/ttyUSB0:57600", "tcpin://0.0.0.0:5760"):
        assert parse_mission(GOOD.replace("udpin://127.0.0.1:14550", url)).vehicles["a"].link == url


@pytest.mark.parametrize(
    ("written", "url"),
    [
        ("udpin:0.0.0.0:14550", "udpin://0.0.0.0:14550"),
        ("udpout:10.0.0.2:14550", "udpout://10.0.0.2:14550"),
        ("tcp:127.0.0.1:5760", "tcp://127.0.0.1:5760"),
        ("tcpin:0.0.0.0:5760", "tcpin://0.0.0.0:5760"),
        ("/dev/ttyUSB0,57600", "serial:///dev/ttyUSB0:57600"),
        ("/dev/ttyACM0", "serial:///dev/ttyACM0:115200"),
        ("serial:/dev/ttyUSB0:57600", "serial:///dev/ttyUSB0:57600"),
        ("serial:/dev/ttyUSB0,921600", "serial:///dev/ttyUSB0:921600"),
    ],
)
def test_pymavlink_link_strings_load_as_their_url(written, url):
    """MAVProxy's and pymavlink's forms are the same links as the URL forms (one link when both are written)."""
    text = GOOD.replace("udpin://127.0.0.1:14550", written)
    assert parse_mission(text).vehicles["a"].link == url


def test_a_bad_mode_is_named_with_the_other_mistakes(tmp_path):
    msgs = refused(GOOD.replace("speed: 10", "speed: 0") + "reactions: {copter: FLYAWAY}\n", tmp_path)
    assert msgs == [
        ":12: vehicles.a.speed: must be greater than 0 m/s, got 0",
        ":25: reactions.copter: ArduPilot copter has no mode FLYAWAY; expected one of BRAKE, LAND, LOITER, "
        "POSHOLD, RTL, SMART_RTL",
    ]


def test_unknown_reaction_modes(tmp_path):
    msgs = refused(GOOD + "reactions: {copter: FLYAWAY, rover: SELFDESTRUCT}\n", tmp_path)
    assert msgs == [
        ":25: reactions.copter: ArduPilot copter has no mode FLYAWAY; expected one of BRAKE, LAND, LOITER, POSHOLD, "
        "RTL, SMART_RTL",
        ":25: reactions.rover: ArduPilot rover has no mode SELFDESTRUCT; expected one of HOLD, LOITER, RTL, SMART_RTL",
    ]
    (msg,) = refused(GOOD + "reactions: {copter: acro}\n", tmp_path)
    assert "ACRO is an ArduPilot copter mode, but not one that stops or brings the vehicle back" in msg
    f = tmp_path / "ok.yaml"
    f.write_text(GOOD + "reactions: {copter: loiter, rover: rtl}\n")
    assert load_mission(f, checks=CHECKS).reactions == {"copter": "LOITER", "rover": "RTL"}


def test_an_unknown_mavlink_command_fails_gcs_plan_with_its_line(tmp_path):
    f = tmp_path / "m.yaml"
    f.write_text(GOOD + "commands:\n  cam: {command: DO_TAKE_A_PICTURE, params: [1]}\n")
    r = gcs_plan(f)
    assert r.returncode == 2, r.stderr
    assert f"{f}:26: commands.cam.command: unknown MAVLink command 'DO_TAKE_A_PICTURE'" in r.stderr
    assert "Traceback" not in r.stderr
    # a real command, but not one the items builder lets a copter execute (it failed the dry run, exit 1)
    (msg,) = refused(GOOD + "commands:\n  cam: {command: DO_GRIPPER}\n", tmp_path)
    assert msg.startswith(
        ":26: commands.cam.command: MAV_CMD_DO_GRIPPER is not among the commands a copter executes in a mission"
    )


def test_a_known_command_the_kind_executes_loads(tmp_path):
    f = tmp_path / "m.yaml"
    f.write_text(GOOD + "commands:\n  cam: {command: DO_SET_SERVO, params: [9, 1900]}\n")
    assert load_mission(f, checks=CHECKS).commands["cam"].command == "DO_SET_SERVO"


def test_the_cli_says_file_line_and_reason_with_exit_2(tmp_path):
    f = tmp_path / "m.yaml"
    f.write_bytes(b"".join(b"  " * i + b"- \n" for i in range(3000)))  # a list in a list ..., 3,000 deep
    r = gcs_plan(f)
    assert r.returncode == 2 and "Traceback" not in r.stderr
    assert (
        r.stderr
        == f"gcs: invalid mission file:\n{f}:{LIMITS.depth + 1}: {'[0]' * (LIMITS.depth - 1)}: nested more than {LIMITS.depth} levels deep (a mission file needs 7)\n"
    )


# --- the bounded reader reads what yaml.safe_load reads ------------------------------------------------


def _load_or_none(text: str, loader):
    import yaml

    try:
        return yaml.load(text, Loader=loader)
    except (yaml.YAMLError, ValueError, RecursionError):
        return None


@pytest.mark.parametrize("loader_name", ["CSafeLoader", "SafeLoader"])
def test_the_bounded_reader_gives_safe_loads_values(monkeypatch, loader_name):
    # the same values as yaml.load with the same parser: libyaml's (what gcs uses when PyYAML has it) or
    # PyYAML's own; the two parsers differ on some garbage (libyaml takes a tab in a plain scalar)
    import yaml

    from missions import safe_yaml
    from tests.conftest import EXAMPLES
    from tests.unit.test_mission_fuzz import cases

    loader = getattr(yaml, loader_name, None)
    if loader is None:
        pytest.skip(f"PyYAML without {loader_name}")
    monkeypatch.setattr(safe_yaml, "_LOADER", loader)
    texts = [p.read_text() for p in sorted(EXAMPLES.glob("*.yaml"))]
    texts += [
        "a: [010, 0x1f, 1_000, 1:30, +5, -0, 0.5e+3, .5, 1e3, .inf, ~, yes, No, '12', !!str 7, !!float 3, "
        "2024-01-02, [1, 2]]\nb: &x {c: 1}\nd: *x\n"
    ]
    for name, data in cases(300):
        if name.endswith(":deep"):
            continue  # PyYAML's own composer recurses: RecursionError after seconds, nothing to compare
        try:
            texts.append(data.decode("utf-8"))
        except UnicodeDecodeError:
            continue
    compared = 0
    for text in texts:
        expected = _load_or_none(text, loader)
        try:
            got, _ = safe_yaml.read(text)
        except safe_yaml.YamlProblem:
            continue  # refused on purpose (depth, tags, merge keys, aliases past the bound, ...)
        if expected is None and got is None:
            continue
        assert got == expected or (got != got and expected != expected), text[:200]  # nan != nan
        compared += 1
    assert compared > 100
