"""The drnav console script: subcommand discovery and one-line errors with exit code 2."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

import drnav_cli

REPO = Path(__file__).resolve().parents[1]


def _drnav(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "drnav_cli", *args], cwd=REPO, capture_output=True, text=True, timeout=120
    )


def test_unknown_command_is_one_line_exit_2() -> None:
    r = _drnav("no-such-command")
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "unknown command 'no-such-command'" in lines[0]


def test_no_arguments_prints_usage_and_exits_2() -> None:
    r = _drnav()
    assert r.returncode == 2
    assert "usage: drnav" in r.stderr


def test_help_lists_only_installed_commands() -> None:
    r = _drnav("--help")
    assert r.returncode == 0
    for name in drnav_cli.available():
        assert f"  {name}" in r.stdout
    missing = set(drnav_cli.SUBCOMMANDS) - set(drnav_cli.available())
    for name in missing:
        assert f"  {name} " not in r.stdout


def test_every_available_command_has_the_subcommand_interface() -> None:
    import importlib

    for name, (module, _) in drnav_cli.available().items():
        mod = importlib.import_module(module)
        assert callable(getattr(mod, "add_arguments", None)), name
        assert callable(getattr(mod, "run", None)), name


def test_bad_option_of_a_subcommand_is_one_line_exit_2() -> None:
    cmds = drnav_cli.available()
    if not cmds:
        pytest.skip("no subcommand installed yet")
    name = next(iter(cmds))
    r = _drnav(name, "--definitely-not-an-option")
    assert r.returncode == 2
    assert len(r.stderr.strip().splitlines()) == 1
    assert "unrecognized arguments" in r.stderr
