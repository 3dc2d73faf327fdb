"""Register soft_gripper in the ament index of the Python environment that runs this script.

``pip install -e .`` (``make venv``) installs the package and its console
scripts but none of ``setup.py``'s ``data_files``, and it puts the scripts in
``bin/``. ``ros2 run`` and ``ros2 launch`` find a package through the ament
index of a prefix on ``AMENT_PREFIX_PATH``, its files under
``<prefix>/share/soft_gripper`` and its executables under
``<prefix>/lib/soft_gripper``. This script makes the environment's prefix
(``sys.prefix``, the venv) such a prefix::

    <prefix>/share/ament_index/resource_index/packages/soft_gripper   (the marker)
    <prefix>/share/soft_gripper/<dir>/<file> -> the checkout's file    (setup.py's data_files)
    <prefix>/lib/soft_gripper/<console script>                        -> <prefix>/bin/<script>

The folders under ``share/soft_gripper`` are real directories and each file
is a link: ``ros2 launch soft_gripper <file>`` searches the share directory
with ``os.walk``, which does not descend into a symlinked folder
(``ros2launch.api.get_share_file_path_from_package``). The file list is
``setup.py``'s ``data_files`` (read, not duplicated), so this route installs
what ``colcon build`` installs. Links, not copies, as the editable install
is: edits of a file in the checkout are live; a file added to the checkout
needs a re-run. A folder link left by an older version of this script is
replaced by a folder; a link into the checkout whose file is gone is
removed; a real file already there (a non-editable ``pip install .``
installs ``share/``) is left as it is. Idempotent; ``make venv`` runs it and
touches the marker last, which is what Make keys the step on.

Usage: ``.venv/bin/python tools/register_ament.py``
"""

from __future__ import annotations

import ast
import os
import sys
from glob import glob
from importlib.metadata import distribution
from pathlib import Path

PACKAGE = 'soft_gripper'
REPO = Path(__file__).resolve().parent.parent


def _link(target: Path, link: Path) -> None:
    """``link`` -> ``target``, replacing a stale link; leave a real file."""
    if link.is_symlink():
        if Path(os.readlink(link)) == target:
            return
        link.unlink()
    elif link.exists():
        return
    link.parent.mkdir(parents=True, exist_ok=True)
    link.symlink_to(target)


def data_files(repo: Path = REPO) -> list:
    """``[(destination under the prefix, checkout file)]`` of ``setup.py``'s ``data_files``.

    The list is evaluated from ``setup.py``'s source with its two names
    (``package_name``, ``_files`` = sorted glob in ``repo``); the ament index
    entry (``resource/``) is left out: :func:`register` writes the marker.
    """
    tree = ast.parse((repo / 'setup.py').read_text())
    (node,) = [
        kw.value for kw in ast.walk(tree) if isinstance(kw, ast.keyword) and kw.arg == 'data_files'
    ]
    names = {
        'package_name': PACKAGE,
        '_files': lambda pattern: sorted(
            os.path.relpath(p, repo) for p in glob(str(repo / pattern))
        ),
    }
    entries = eval(
        compile(ast.Expression(node), 'setup.py', 'eval'),  # noqa: S307 (own file)
        {'__builtins__': {}},
        names,
    )
    out = []
    for dest, files in entries:
        if not dest.startswith(f'share/{PACKAGE}'):
            continue
        out += [(Path(dest) / Path(f).name, repo / f) for f in files]
    return out


def console_scripts() -> list:
    """Names of the console scripts of the installed soft_gripper distribution."""
    eps = distribution(PACKAGE).entry_points
    return sorted(ep.name for ep in eps if ep.group == 'console_scripts')


def _share_folders(share: Path, wanted: set) -> None:
    """Make ``share``'s sub-folders real directories; drop links into the checkout that
    are not wanted any more (a file removed from the checkout)."""
    for folder in sorted({d.parent for d in wanted} | {share}, key=lambda p: len(p.parts)):
        if folder.is_symlink():  # the folder link of an older register_ament
            folder.unlink()
        folder.mkdir(parents=True, exist_ok=True)
    for root, _, files in os.walk(share):
        for name in files:
            path = Path(root) / name
            if (
                path.is_symlink()
                and path not in wanted
                and Path(os.readlink(path)).is_relative_to(REPO)
            ):
                path.unlink()


def register(prefix: Path, bindir: Path | None = None) -> Path:
    """Register the package under ``prefix``; return the index marker file.

    ``bindir`` holds the console scripts (default: this interpreter's ``bin``).
    """
    share = prefix / 'share' / PACKAGE
    files = data_files()
    if not any(dest.name == 'package.xml' for dest, _ in files):
        raise SystemExit(
            f'register_ament: {REPO / "setup.py"} installs no package.xml (run from a checkout)'
        )
    _share_folders(share, {prefix / dest for dest, _ in files})
    for dest, src in files:
        _link(src, prefix / dest)
    bindir = bindir or Path(sys.executable).parent
    for script in console_scripts():
        exe = bindir / script
        if not exe.is_file():
            raise SystemExit(
                f'register_ament: console script {exe} is missing: pip install '
                f'the package into this environment first'
            )
        _link(exe, prefix / 'lib' / PACKAGE / script)
    marker = prefix / 'share' / 'ament_index' / 'resource_index' / 'packages' / PACKAGE
    marker.parent.mkdir(parents=True, exist_ok=True)
    marker.write_text('')  # the index entry is an (empty) file named after the package
    return marker


def main() -> int:
    prefix = Path(sys.prefix)
    if prefix == Path(sys.base_prefix):
        print(
            f'register_ament: {sys.executable} is not a virtual environment; refusing to '
            f'write into {prefix}',
            file=sys.stderr,
        )
        return 2
    marker = register(prefix)
    print(f'register_ament: {PACKAGE} in the ament index of {prefix} ({marker})')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
