"""The one rule for test dependencies: skipped where missing on a developer's machine, a
failure under CI.

``pytest.importorskip`` (or a ``skipif`` on a missing module) silently skips when the
import fails -- on a CI machine missing a test dependency the run would pass with those
tests never run.  Every test that needs something optional asks here instead:

* :func:`require` imports a module for a test module (at module level) or a test;
* :func:`missing` is the verdict on anything else that is absent (a build step's
  output, an ament index entry): a skip with the fix outside CI, a failure under CI.

:func:`under_ci` is the only reading of the ``CI`` variable in the tests (any non-empty
value but ``false``/``0``, as CI services set ``CI=true`` and some ``CI=1``).
"""

from __future__ import annotations

import importlib
import os

import pytest

#: which ``setup.py`` extra installs each optional test dependency ('' = the base install)
EXTRAS = {
    "rclpy": "ros",
    "ament_index_python": "ros",
    "rosbags": "bags",
    "mcap": "bags",
    "hypothesis": "test",
    "yourdfpy": "test",
    "matplotlib": "plot",
    "can": "can",
    "canopen": "can",
    "numba": "",
    "distributed": "cluster",
    "psutil": "cluster",
}


def under_ci() -> bool:
    """Whether the run is under CI (``CI`` set to anything but empty, ``0`` or ``false``)."""
    return os.environ.get("CI", "").strip().lower() not in ("", "0", "false")


def install_hint(module: str) -> str:
    """The command that installs ``module``'s package (its ``setup.py`` extra)."""
    extra = EXTRAS.get(module.split(".")[0], "test")
    return (
        f"pip install -e '.[{extra}]' (or make venv)"
        if extra
        else "pip install -e . (or make venv)"
    )


def missing(what: str, fix: str) -> None:
    """``what`` a test needs is absent: skip the caller (test, fixture or module) outside
    CI; under CI fail, naming ``what`` and ``fix``.  Never returns."""
    if under_ci():
        pytest.fail(
            f"{what}, and CI is set: a missing dependency fails the run instead "
            f"of skipping its tests; {fix}",
            pytrace=False,
        )
    pytest.skip(f"{what}: {fix}", allow_module_level=True)


def require(module: str):
    """Import and return ``module``; if it cannot be imported, :func:`missing`."""
    try:
        return importlib.import_module(module)
    except ImportError as e:
        missing(f"{module} is a test dependency and is not importable ({e})", install_hint(module))
