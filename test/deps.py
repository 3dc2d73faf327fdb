"""Test dependencies: skipped where missing on a developer's machine, a failure under CI.

``pytest.importorskip`` at module level silently skips a whole module when its import
fails -- on a CI machine missing a test dependency the run would pass with the module's
tests never run.  :func:`require` skips only outside CI; under ``CI`` (any non-empty value
but ``false``/``0``) the import error is raised, so collection fails and the run fails.
"""
from __future__ import annotations

import importlib
import os

import pytest

#: which ``setup.py`` extra installs each optional test dependency
EXTRAS = {"rclpy": "ros", "rosbags": "bags", "hypothesis": "test", "matplotlib": "plot",
          "mcap": "bags", "distributed": "cluster", "psutil": "cluster"}


def under_ci() -> bool:
    return os.environ.get("CI", "").strip().lower() not in ("", "0", "false")


def require(module: str):
    """Import ``module``; skip the caller's module if it is missing, unless under CI."""
    extra = EXTRAS.get(module.split(".")[0], "test")
    try:
        return importlib.import_module(module)
    except ImportError as e:
        if under_ci():
            raise ImportError(f"{module} is a test dependency (pip install -e '.[{extra}]', "
                              f"or make venv) and CI is set: a missing dependency fails the "
                              f"run instead of skipping its tests ({e})") from e
        pytest.skip(f"{module} not importable: pip install -e '.[{extra}]' (or make venv)",
                    allow_module_level=True)
