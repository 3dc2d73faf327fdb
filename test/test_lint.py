"""Lint and format check of the hand-written code (ruff, configured in ruff.toml), as ROS
packages run ament_flake8 in their tests; generated code is the generators' and is left out."""

import pathlib
import subprocess
import sys

from deps import require

REPO = pathlib.Path(__file__).resolve().parents[1]


def _ruff(*args):
    require("ruff")
    exe = pathlib.Path(sys.executable).parent / "ruff"
    return subprocess.run(
        [str(exe), *args, str(REPO)], capture_output=True, text=True, timeout=120, cwd=REPO
    )


def test_ruff_check_finds_nothing():
    r = _ruff("check", "--no-cache")
    assert r.returncode == 0, r.stdout + r.stderr


def test_ruff_format_would_change_nothing():
    r = _ruff("format", "--check", "--no-cache")
    assert r.returncode == 0, (
        "files not formatted (run `.venv/bin/ruff format .`):\n" + r.stdout + r.stderr
    )
