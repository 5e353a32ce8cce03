"""The command line as a user meets it: --help everywhere, clear errors, stable --json."""

from __future__ import annotations

import subprocess
import sys

import pytest

from tests.conftest import REPO

HELP_COMMANDS = [
    [], ["router"], ["up"], ["doctor"], ["bench"], ["bench", "bus"], ["bench", "sim"], ["sim"],
    ["sim", "reset"], ["sim", "state"], ["sim", "do"], ["eval"], ["train"], ["model"],
    ["bench", "model"], ["bench", "profiles"], ["bench", "e2e"], ["bench", "reliability"],
    ["bench", "understanding"], ["bench", "chaos"], ["train-understanding"], ["user"], ["certs"],
]  # fmt: skip


def _tabletalk(*args: str, timeout: float = 120.0) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "tabletalk", *args],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=timeout,
    )


@pytest.mark.parametrize("command", HELP_COMMANDS, ids=lambda c: " ".join(c) or "tabletalk")
def test_every_command_has_help(command):
    result = _tabletalk(*command, "--help")
    assert result.returncode == 0
    assert "usage: tabletalk" in result.stdout


def test_bad_router_endpoint_is_a_clear_error():
    result = _tabletalk("--router", "localhost:7447", "doctor")
    assert result.returncode != 0
    assert "bad Zenoh endpoint 'localhost:7447'" in result.stderr
    assert "Traceback" not in result.stderr


def test_unknown_command_is_refused():
    result = _tabletalk("fly")
    assert result.returncode == 2 and "invalid choice: 'fly'" in result.stderr


# The benches' --json (keys as the README documents them, figures sane): bench/tests/test_json.py


def test_a_bad_user_name_is_refused_before_the_tui_starts():
    result = _tabletalk("tui", "--user", "a b", timeout=30)
    assert result.returncode == 2 and "bad user 'a b'" in result.stderr, result.stderr


def test_ask_with_a_timeout_of_0_is_refused_before_anything_is_sent():
    result = _tabletalk("ask", "--user", "a", "--timeout", "0", "hi", timeout=30)
    assert result.returncode == 2 and "must be more than 0 seconds" in result.stderr


@pytest.mark.parametrize(
    ("command", "said"),
    [
        (["profile", "show", "--user", "sam", "--db", "{junk}"], "is not a profile database"),
        (["profile", "export", "--user", "sam", "--db", "{junk}"], "is not a profile database"),
        (["record", "--rerun", "{folder}"], "is a folder: give the .rrd file"),
        (["up", "--headless", "--rerun", "{folder}"], "is a folder: give the .rrd file"),
    ],
    ids=["show a non-database", "export a non-database", "record into a folder", "up --rerun"],
)
def test_a_wrong_kind_of_file_is_named_not_a_traceback(tmp_path, command, said):
    """Paths the probe found printing raw tracebacks: a file that is not SQLite given as
    --db (it is left as it was), and a folder given as the recording."""
    junk = tmp_path / "notes.txt"
    junk.write_bytes(b"\x00\xff not sqlite")
    paths = {"{junk}": str(junk), "{folder}": str(tmp_path)}
    result = _tabletalk(*(paths.get(arg, arg) for arg in command), timeout=60)
    assert result.returncode == 1 and said in result.stderr, result.stderr
    assert "Traceback" not in result.stderr
    assert junk.read_bytes() == b"\x00\xff not sqlite"
