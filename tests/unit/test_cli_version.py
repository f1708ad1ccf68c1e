"""`gcs --version`: the version and what a bug report needs, on one line, without loading every subcommand."""

from __future__ import annotations

import re
import subprocess
import sys

import pytest

from gcs.cli import main

LINE = re.compile(r"^gcs \d+\.\d+\.\d+\S* \(elaia-gcs; Python 3\.\d+\.\d+, pymavlink \S+, OR-Tools \S+, Textual \S+\)$")


@pytest.mark.parametrize("flag", ["--version", "-V"])
def test_version_is_one_line_with_the_dependencies(flag, capsys):
    with pytest.raises(SystemExit) as done:
        main([flag])
    assert done.value.code == 0
    out = capsys.readouterr().out
    assert LINE.match(out.strip()), out
    assert out.count("\n") == 1


def test_version_loads_no_subcommand_and_no_textual():
    code = (
        "import sys\nfrom gcs.cli import main\ntry:\n    main(['--version'])\nexcept SystemExit as e:\n"
        "    assert e.code == 0\nprint(sorted(m for m in sys.modules if m.startswith('gcs.commands.')),"
        " 'textual' in sys.modules)"
    )
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    version, loaded = r.stdout.strip().splitlines()
    assert LINE.match(version) and loaded == "[] False"


def test_help_lists_the_flag(capsys):
    with pytest.raises(SystemExit):
        main(["--help"])
    assert "--version" in capsys.readouterr().out
