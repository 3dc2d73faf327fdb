"""The pip route registers soft_gripper in the ament index of its venv (``make venv``).

What ``ros2 run soft_gripper <node>`` and ``ros2 launch soft_gripper <file>``
look up, checked on the environment that runs the tests (``sys.prefix``: the
venv that ``make venv`` built and ``make test`` uses), with the venv as the
only ``AMENT_PREFIX_PATH`` entry and ament_index_python (the library ros2cli
uses) doing the look-up:

* the index entry ``share/ament_index/resource_index/packages/soft_gripper``;
* ``share/soft_gripper``: package.xml, config, launch, urdf, rviz, with this
  checkout's content (a venv made by hand, or one left from another checkout
  or from before the step existed, fails here with what to run);
* ``lib/soft_gripper/<exe>`` for every console script of setup.py,
  executable, and one of them run through that path.

Outside CI a Python environment that is not a venv, or one without the step
(or registered by an older version of it, with folder links), is skipped
with the reason; under CI (``make test`` after a fresh ``make venv``) it fails.

``ros2 launch soft_gripper <file>`` finds the file the way
``ros2launch.api.get_share_file_path_from_package`` (Jazzy) does: the share
directory from ament_index_python, then ``os.walk`` of it -- which does not
follow a symlinked folder. :func:`launch_lookup` repeats that look-up (launch
is not on PyPI); the registration is also checked on a scratch prefix, from
nothing and over the folder links of the older layout.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest
from deps import missing, require
from launch_structure import REPO, console_scripts

sys.path.insert(0, str(REPO / 'tools'))
import register_ament  # noqa: E402  (a tool script, not a package module)

PREFIX = Path(sys.prefix)
MARKER = PREFIX / 'share' / 'ament_index' / 'resource_index' / 'packages' / 'soft_gripper'
SHARED = (
    'package.xml',
    'config/gripper.yaml',
    'config/controller.yaml',
    'config/scenes/table2.yaml',
    'launch/sim.launch.py',
    'launch/sequence.launch.py',
    'launch/hardware.launch.py',
    'urdf/soft_gripper.urdf',
    'urdf/meshes/fingertip_hemisphere.stl',
    'rviz/soft_gripper.rviz',
)
FIX = 'run `make venv` (or .venv/bin/python tools/register_ament.py)'


@pytest.fixture(scope='module')
def registered():
    if PREFIX == Path(sys.base_prefix):
        missing(
            f'{sys.executable} is not a virtual environment: nothing to check',
            'run the tests from the venv (make venv)',
        )
    if not MARKER.is_file():
        missing(f'{PREFIX} has no ament index entry for soft_gripper ({MARKER})', FIX)
    linked = [
        p for p in (PREFIX / 'share' / 'soft_gripper').iterdir() if p.is_symlink() and p.is_dir()
    ]
    if linked:
        missing(
            f'{PREFIX} was registered with folder links {[p.name for p in linked]} '
            f'(ros2 launch cannot search them)',
            FIX,
        )
    return PREFIX


def launch_lookup(package: str, file_name: str) -> list:
    """The files ``ros2 launch <package> <file_name>`` would choose from.

    ``ros2launch.api.get_share_file_path_from_package`` (launch_ros, Jazzy):
    ``os.walk(get_package_share_directory(package))`` -- default
    ``followlinks=False`` -- and every file named ``file_name``; none is
    "not found", more than one is ``MultipleLaunchFilesError``.
    """
    from ament_index_python.packages import get_package_share_directory

    return [
        os.path.join(root, name)
        for root, _dirs, files in os.walk(get_package_share_directory(package))
        for name in files
        if name == file_name
    ]


LAUNCH_FILES = sorted(p.name for p in (REPO / 'launch').glob('*.launch.py'))


@pytest.fixture
def only_the_venv(monkeypatch, registered):
    monkeypatch.setenv('AMENT_PREFIX_PATH', str(registered))


def test_ament_index_finds_the_package_in_the_venv(only_the_venv):
    require('ament_index_python')
    from ament_index_python.packages import (
        get_package_prefix,
        get_package_share_directory,
        get_packages_with_prefixes,
    )

    assert get_packages_with_prefixes()['soft_gripper'] == str(PREFIX)
    assert Path(get_package_prefix('soft_gripper')) == PREFIX
    share = Path(get_package_share_directory('soft_gripper'))
    for rel in SHARED:
        f = share / rel
        assert f.is_file(), f'{f} missing: {FIX}'
        assert f.read_bytes() == (REPO / rel).read_bytes(), (
            f'{f} is not this checkout\'s {rel} (a stale venv?): {FIX}'
        )


def test_every_console_script_is_where_ros2_run_looks(registered):
    libdir = registered / 'lib' / 'soft_gripper'
    for exe in console_scripts():
        path = libdir / exe
        assert path.is_file() and os.access(path, os.X_OK), f'{path} missing: {FIX}'
    # and it runs from there (the CLI: no ROS graph needed)
    out = subprocess.run(
        [str(libdir / 'soft-gripper'), 'urdf', 'table2'],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert out.returncode == 0, out.stderr
    assert out.stdout == (REPO / 'urdf' / 'soft_gripper.urdf').read_text()


def test_ros2_launch_finds_every_launch_file_in_the_venv(only_the_venv):
    require('ament_index_python')
    for name in LAUNCH_FILES:
        found = launch_lookup('soft_gripper', name)
        assert len(found) == 1, f'ros2 launch soft_gripper {name}: found {found}: {FIX}'
        assert Path(found[0]).read_bytes() == (REPO / 'launch' / name).read_bytes()


@pytest.mark.parametrize('old_layout', [False, True], ids=['fresh', 'over_folder_links'])
def test_registration_makes_a_share_directory_that_ros2_launch_can_search(
    tmp_path, monkeypatch, old_layout
):
    """On a scratch prefix: every data file of setup.py at its place, as a file link
    in a real folder, and every launch file found once by launch's look-up."""
    require('ament_index_python')
    share = tmp_path / 'share' / 'soft_gripper'
    if old_layout:  # what the folder-link version of register_ament left
        share.mkdir(parents=True)
        for name in ('config', 'launch', 'urdf', 'rviz'):
            (share / name).symlink_to(REPO / name)
    bindir = tmp_path / 'bin'
    bindir.mkdir()
    for script in register_ament.console_scripts():
        (bindir / script).write_text('#!/bin/sh\n')
        (bindir / script).chmod(0o755)
    register_ament.register(tmp_path, bindir)
    monkeypatch.setenv('AMENT_PREFIX_PATH', str(tmp_path))
    for name in LAUNCH_FILES:
        assert launch_lookup('soft_gripper', name) == [str(share / 'launch' / name)]
    for dirpath, dirs, _ in os.walk(share):
        for d in dirs:
            assert not Path(dirpath, d).is_symlink(), f'{Path(dirpath, d)} is a folder link'
    for rel in SHARED:
        assert (share / rel).read_bytes() == (REPO / rel).read_bytes(), rel
    # every checkout file setup.py installs, and nothing else
    installed = {p.relative_to(share) for p in share.rglob('*') if not p.is_dir()}
    assert installed == {
        dest.relative_to('share/soft_gripper') for dest, _ in register_ament.data_files()
    }
    assert {p.name for p in (tmp_path / 'lib' / 'soft_gripper').iterdir()} == set(
        register_ament.console_scripts()
    )
    # idempotent, and a link whose checkout file is gone is dropped
    stale = share / 'config' / 'gone.yaml'
    stale.symlink_to(REPO / 'config' / 'gone.yaml')
    register_ament.register(tmp_path, bindir)
    assert not stale.is_symlink()
    assert launch_lookup('soft_gripper', 'sim.launch.py') == [
        str(share / 'launch' / 'sim.launch.py')
    ]
