"""Register soft_gripper in the ament index of the Python environment that runs this script.

``pip install -e .`` (``make venv``) installs the package and its console
scripts but none of ``setup.py``'s ``data_files``, and it puts the scripts in
``bin/``. ``ros2 run`` and ``ros2 launch`` find a package through the ament
index of a prefix on ``AMENT_PREFIX_PATH``, its files under
``<prefix>/share/soft_gripper`` and its executables under
``<prefix>/lib/soft_gripper``. This script makes the environment's prefix
(``sys.prefix``, the venv) such a prefix::

    <prefix>/share/ament_index/resource_index/packages/soft_gripper   (the marker)
    <prefix>/share/soft_gripper/{package.xml,config,launch,urdf,rviz} -> the checkout
    <prefix>/lib/soft_gripper/<console script>                        -> <prefix>/bin/<script>

Links, not copies, as the editable install is: edits in the checkout are live.
A real file or directory already there (a non-editable ``pip install .``
installs ``share/``) is left as it is. Idempotent; ``make venv`` runs it and
touches the marker last, which is what Make keys the step on.

Usage: ``.venv/bin/python tools/register_ament.py``
"""
from __future__ import annotations

import os
import sys
from importlib.metadata import distribution
from pathlib import Path

PACKAGE = 'soft_gripper'
REPO = Path(__file__).resolve().parent.parent
#: what ``setup.py`` installs into ``share/soft_gripper`` (its data_files)
SHARED = ('package.xml', 'config', 'launch', 'urdf', 'rviz')


def _link(target: Path, link: Path) -> None:
    """``link`` -> ``target``, replacing a stale link; leave a real file or directory."""
    if link.is_symlink():
        if Path(os.readlink(link)) == target:
            return
        link.unlink()
    elif link.exists():
        return
    link.parent.mkdir(parents=True, exist_ok=True)
    link.symlink_to(target)


def console_scripts() -> list:
    """Names of the console scripts of the installed soft_gripper distribution."""
    eps = distribution(PACKAGE).entry_points
    return sorted(ep.name for ep in eps if ep.group == 'console_scripts')


def register(prefix: Path) -> Path:
    """Register the package under ``prefix``; return the index marker file."""
    for name in SHARED:
        if not (REPO / name).exists():
            raise SystemExit(f'register_ament: {REPO / name} is missing (run from a checkout)')
        _link(REPO / name, prefix / 'share' / PACKAGE / name)
    bindir = Path(sys.executable).parent
    for script in console_scripts():
        exe = bindir / script
        if not exe.is_file():
            raise SystemExit(f'register_ament: console script {exe} is missing: pip install '
                             f'the package into this environment first')
        _link(exe, prefix / 'lib' / PACKAGE / script)
    marker = prefix / 'share' / 'ament_index' / 'resource_index' / 'packages' / PACKAGE
    marker.parent.mkdir(parents=True, exist_ok=True)
    marker.write_text('')           # the index entry is an (empty) file named after the package
    return marker


def main() -> int:
    prefix = Path(sys.prefix)
    if prefix == Path(sys.base_prefix):
        print(f'register_ament: {sys.executable} is not a virtual environment; refusing to '
              f'write into {prefix}', file=sys.stderr)
        return 2
    marker = register(prefix)
    print(f'register_ament: {PACKAGE} in the ament index of {prefix} ({marker})')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
