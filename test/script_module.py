"""Import one of the repository's scripts (``bench/*.py``, ``tools/*.py``) as a module."""

from __future__ import annotations

import importlib.util
import os
import sys
from types import ModuleType

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def load_script(relpath: str) -> ModuleType:
    """The script at ``relpath`` (from the repository root), freshly executed as a module.

    It is registered in ``sys.modules`` under its file name, as dataclasses and pickling
    look a class's module up there.
    """
    name = os.path.splitext(os.path.basename(relpath))[0]
    spec = importlib.util.spec_from_file_location(name, os.path.join(ROOT, relpath))
    mod = importlib.util.module_from_spec(spec)
    sys.modules[name] = mod
    spec.loader.exec_module(mod)
    return mod
