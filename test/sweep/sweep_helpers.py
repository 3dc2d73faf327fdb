"""Specs and scenes of the sweep tests, written into a test's temporary directory."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parents[2]

#: Table II's physics with one short motion: a run costs ~1/20 of Table II's
SHORT_SCENE = {"name": "short_hold", "schedule": {"hold_s": 0.3, "motions_deg": [[6, 6], [8, 4]]}}


def write(tmp: Path, name: str, data) -> Path:
    p = Path(tmp) / name
    p.write_text(
        yaml.safe_dump(data, sort_keys=False) if name.endswith(".yaml") else json.dumps(data)
    )
    return p


def cli(*args, timeout=600, **kw):
    """``soft-gripper`` in a subprocess, importing this tree."""
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    return subprocess.run(
        [sys.executable, "-m", "soft_gripper.cli", *map(str, args)],
        capture_output=True,
        text=True,
        timeout=timeout,
        env=env,
        **kw,
    )


def popen(*args):
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    return subprocess.Popen(
        [sys.executable, "-m", "soft_gripper.cli", *map(str, args)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=env,
    )


def table_lines(out_dir) -> list:
    return (Path(out_dir) / "results.csv").read_text().splitlines()


def _gains():
    """The PID gains' key names, read from the dataclass (a rename lands there)."""
    import dataclasses

    from soft_gripper.core.params import PidGains

    return [f.name for f in dataclasses.fields(PidGains) if f.metadata.get("unit")]


#: the first two gains' scene keys (``pid.kp``, ``pid.kd`` today)
KP, KD = (f"pid.{n}" for n in _gains()[:2])
