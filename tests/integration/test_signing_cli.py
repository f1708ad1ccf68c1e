"""Signing from the command line, over real UDP on 127.0.0.1: `sitl-stub` takes its key from a file (never
the command line, which `ps` shows), `gcs upload` names a wrong key as such, and signs with
$ELAIA_SIGNING_KEY; `gcs run`, `console` and `demo` take `--signing-key` too."""

from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

from gcs.cli import build_parser
from gcs.signing import signing_key_from
from sitl_stub.fleet import load_signing_key as stub_key
from vehicles.link import SigningKey

pytestmark = pytest.mark.slow
REPO = Path(__file__).resolve().parents[2]
PASSPHRASE = "elaia cli signing test"


def _heard(proc: subprocess.Popen, text: str, timeout: float = 60.0) -> str:
    """The stub's stdout until a line containing `text` (it prints one per vehicle, then 'running')."""
    out, deadline = "", time.monotonic() + timeout
    while text not in out:
        assert time.monotonic() < deadline and proc.poll() is None, out
        out += proc.stdout.readline()
    return out


def test_the_stub_keeps_its_key_off_the_command_line_and_gcs_upload_names_a_wrong_key(paper_on_port, tmp_path):
    path, _ = paper_on_port
    key_file = tmp_path / "fleet.key"
    key_file.write_text(PASSPHRASE + "\n")
    wrong = tmp_path / "wrong.key"
    wrong.write_text("b7" * 32)
    env = {k: v for k, v in os.environ.items() if k != "ELAIA_SIGNING_KEY"}
    env["PYTHONPATH"] = str(REPO)
    stub = subprocess.Popen(
        [sys.executable, "-m", "sitl_stub", str(path), "--speedup", "10", "--signing-key", str(key_file)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=env,
    )
    try:
        _heard(stub, "running at speedup")
        cmdline = Path(f"/proc/{stub.pid}/cmdline").read_bytes().decode()
        secret = SigningKey.parse(PASSPHRASE).secret.hex()
        assert str(key_file) in cmdline and PASSPHRASE not in cmdline and secret not in cmdline
        cli = [sys.executable, "-m", "gcs.cli", "upload", str(path), "--workers", "1", "--wait", "5"]
        r = subprocess.run([*cli, "--signing-key", str(wrong)], capture_output=True, text=True, env=env, timeout=120)
        assert r.returncode == 1 and "Traceback" not in r.stderr, r.stdout + r.stderr
        assert r.stdout.count("signature rejected: ") == 4, r.stdout  # each vehicle, by name
        assert "no heartbeat" not in r.stdout
        r = subprocess.run(cli, capture_output=True, text=True, env=env, timeout=120)  # no key at all
        assert r.returncode == 1 and r.stdout.count("unsigned frames to a signed vehicle") == 4, r.stdout
        r = subprocess.run(
            cli, capture_output=True, text=True, env={**env, "ELAIA_SIGNING_KEY": PASSPHRASE}, timeout=120
        )
        assert r.returncode == 0, r.stdout + r.stderr
        lines = [ln.split() for ln in r.stdout.splitlines()[2:6]]
        assert [(ln[0], ln[-1]) for ln in lines] == [("a", "yes"), ("b", "yes"), ("c", "yes"), ("d", "yes")]
    finally:
        stub.terminate()
        stub.communicate(timeout=20)


def test_a_key_given_on_the_stub_command_line_is_refused_without_being_echoed():
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    secret = "c4" * 32
    r = subprocess.run(
        [
            sys.executable,
            "-m",
            "sitl_stub",
            "--vehicle",
            "copter:1",
            "--link",
            "udpin://127.0.0.1:9",
            "--signing-key",
            secret,
        ],
        capture_output=True,
        text=True,
        env=env,
        timeout=30,
    )
    assert r.returncode == 2 and "a file holding the key" in r.stderr and "ps" in r.stderr
    assert secret not in r.stdout + r.stderr


def test_stub_and_gcs_read_the_same_key_from_a_file_or_the_environment(tmp_path):
    assert stub_key(environ={}) is None
    assert stub_key(environ={"ELAIA_SIGNING_KEY": PASSPHRASE}) == SigningKey.parse(PASSPHRASE).secret
    hex_file, raw_file, phrase_file = tmp_path / "k.hex", tmp_path / "k.bin", tmp_path / "k.txt"
    raw = bytes(range(32))
    hex_file.write_text(raw.hex())
    raw_file.write_bytes(raw)
    phrase_file.write_text(PASSPHRASE)
    for f in (hex_file, raw_file, phrase_file):
        ns = build_parser("upload").parse_args(["upload", "x.yaml", "--signing-key", str(f)])
        assert signing_key_from(ns).secret == stub_key(f)  # one file, one key, on both sides


@pytest.mark.parametrize("command", ["run", "console", "demo", "upload"])
def test_every_command_that_opens_links_takes_a_signing_key(command, monkeypatch, tmp_path):
    args = [command] if command == "demo" else [command, "m.yaml"]
    key_file = tmp_path / "k"
    key_file.write_text(PASSPHRASE)
    ns = build_parser(command).parse_args([*args, "--signing-key", str(key_file)])
    assert signing_key_from(ns) == SigningKey.parse(PASSPHRASE)
    monkeypatch.setenv("ELAIA_SIGNING_KEY", "from the environment")
    ns = build_parser(command).parse_args(args)
    assert signing_key_from(ns) == SigningKey.parse("from the environment")
