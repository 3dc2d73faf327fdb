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

Outside CI a Python environment that is not a venv, or one without the step,
is skipped with the reason; under CI (``make test`` after a fresh ``make
venv``) it fails.
"""
from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from deps import missing, require
from launch_structure import REPO, console_scripts

PREFIX = Path(sys.prefix)
MARKER = PREFIX / 'share' / 'ament_index' / 'resource_index' / 'packages' / 'soft_gripper'
SHARED = ('package.xml', 'config/gripper.yaml', 'config/controller.yaml',
          'config/scenes/table2.yaml', 'launch/sim.launch.py', 'launch/sequence.launch.py',
          'launch/hardware.launch.py', 'urdf/soft_gripper.urdf',
          'urdf/meshes/fingertip_hemisphere.stl', 'rviz/soft_gripper.rviz')
FIX = 'run `make venv` (or .venv/bin/python tools/register_ament.py)'


@pytest.fixture(scope='module')
def registered():
    if PREFIX == Path(sys.base_prefix):
        missing(f'{sys.executable} is not a virtual environment: nothing to check',
                'run the tests from the venv (make venv)')
    if not MARKER.is_file():
        missing(f'{PREFIX} has no ament index entry for soft_gripper ({MARKER})', FIX)
    return PREFIX


@pytest.fixture
def only_the_venv(monkeypatch, registered):
    monkeypatch.setenv('AMENT_PREFIX_PATH', str(registered))


def test_ament_index_finds_the_package_in_the_venv(only_the_venv):
    require('ament_index_python')
    from ament_index_python.packages import (get_package_prefix, get_package_share_directory,
                                             get_packages_with_prefixes)
    assert get_packages_with_prefixes()['soft_gripper'] == str(PREFIX)
    assert Path(get_package_prefix('soft_gripper')) == PREFIX
    share = Path(get_package_share_directory('soft_gripper'))
    for rel in SHARED:
        f = share / rel
        assert f.is_file(), f'{f} missing: {FIX}'
        assert f.read_bytes() == (REPO / rel).read_bytes(), \
            f'{f} is not this checkout\'s {rel} (a stale venv?): {FIX}'


def test_every_console_script_is_where_ros2_run_looks(registered):
    libdir = registered / 'lib' / 'soft_gripper'
    for exe in console_scripts():
        path = libdir / exe
        assert path.is_file() and os.access(path, os.X_OK), f'{path} missing: {FIX}'
    # and it runs from there (the CLI: no ROS graph needed)
    out = subprocess.run([str(libdir / 'soft-gripper'), 'urdf', 'table2'], capture_output=True,
                         text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout == (REPO / 'urdf' / 'soft_gripper.urdf').read_text()
