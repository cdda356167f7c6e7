"""``drnav agent`` refuses bad perception-backend settings with one line and exit code 2."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]


def _agent(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "drnav_cli", "agent", "--sim", "--robot", "r0", "--log-level", "ERROR", *args],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=120,
    )


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--initiator-opt", "novalue"], "--initiator-opt expects K=V, got 'novalue'"),
        (["--validator-opt", "=1"], "--validator-opt expects K=V"),
        (["--initiator-opt", "bogus=1"], "perception backend: SimInitiatorConfig: unknown option(s) bogus"),
        (["--validator-opt", "tpr_max=high"], "perception backend: config tpr_max='high': expected float"),
        (["--initiator", "grounding-dino"], "perception backend: grounding-dino: model_path is required"),
    ],
)
def test_bad_backend_settings_exit_2_with_one_line(args: list[str], message: str) -> None:
    r = _agent(*args)
    assert r.returncode == 2, r.stderr
    errors = [line for line in r.stderr.splitlines() if line.startswith("drnav agent: error:")]
    assert len(errors) == 1 and message in errors[0], r.stderr
