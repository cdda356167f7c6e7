"""A non-editable build ships every package, the console script and the data files the code reads at run time."""

from __future__ import annotations

import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
PACKAGES = ("agent", "server", "transport", "web")


@pytest.mark.slow
def test_wheel_contains_packages_data_and_entry_point(tmp_path: Path) -> None:
    r = subprocess.run(
        [
            sys.executable,
            "-m",
            "pip",
            "wheel",
            "--quiet",
            "--no-deps",
            "--no-build-isolation",
            "-w",
            str(tmp_path),
            ".",
        ],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=240,
    )
    assert r.returncode == 0, r.stderr
    (wheel,) = tmp_path.glob("drnav-*.whl")
    names = set(zipfile.ZipFile(wheel).namelist())
    assert "drnav_cli.py" in names
    tracked = subprocess.run(
        ["git", "ls-files", *PACKAGES], cwd=REPO, capture_output=True, text=True, check=True, timeout=30
    ).stdout.split()
    assert tracked, "git ls-files found nothing: not a checkout?"
    missing = [f for f in tracked if f not in names]
    assert not missing, f"files the wheel does not ship: {missing[:10]}"
    entry_points = next(n for n in names if n.endswith(".dist-info/entry_points.txt"))
    text = zipfile.ZipFile(wheel).read(entry_points).decode()
    assert "drnav = drnav_cli:main" in text
