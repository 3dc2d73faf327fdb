"""soft_gripper.core (and the offline CLI paths, the URDF generator too) never import rclpy.

Two independent checks: a static scan of every source file under core/, and
a fresh interpreter that imports every core module (and runs the offline
CLI) and then looks at ``sys.modules``.
"""

import pathlib
import re
import subprocess
import sys

import pytest

import soft_gripper.core as core

CORE = pathlib.Path(core.__file__).parent


def test_no_rclpy_in_core_sources():
    offenders = [
        str(p)
        for p in CORE.rglob("*.py")
        if re.search(r"^\s*(import|from)\s+(rclpy|rosidl|[a-z_]+_msgs)\b", p.read_text(), re.M)
    ]
    assert offenders == []


@pytest.mark.parametrize("floor", ["identify", "sweep"])
def test_upper_floors_never_import_ros_or_the_nodes(floor):
    """identify sits on core and io, sweep on core, io and identification results
    (docs/architecture.md): no rclpy, no message packages, no soft_gripper.nodes, no demo,
    in the sources and in a fresh interpreter that imports every module of the floor."""
    src = CORE.parent / floor
    pattern = (
        r"^\s*(import|from)\s+(rclpy|rosidl|[a-z_]+_msgs|soft_gripper\.nodes|"
        r"\.\.nodes|\.\.demo)\b"
    )
    offenders = [str(p) for p in src.rglob("*.py") if re.search(pattern, p.read_text(), re.M)]
    assert src.is_dir() and offenders == []
    code = f"""
import sys, pkgutil, importlib
import soft_gripper.{floor} as floor
for m in pkgutil.walk_packages(floor.__path__, 'soft_gripper.{floor}.'):
    importlib.import_module(m.name)
bad = sorted(n for n in sys.modules if n.split('.')[0] in ('rclpy', 'rosidl_runtime_py')
             or n.startswith('soft_gripper.nodes'))
print('BAD', bad)
"""
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert "BAD []" in out.stdout, out.stdout


def test_importing_core_and_running_offline_cli_loads_no_ros():
    code = """
import sys, pkgutil, importlib, io, contextlib
import soft_gripper.core as core
for m in pkgutil.walk_packages(core.__path__, 'soft_gripper.core.'):
    importlib.import_module(m.name)
import soft_gripper.io.scene_files, soft_gripper.io.results
import soft_gripper.sweep
for m in pkgutil.walk_packages(soft_gripper.sweep.__path__, 'soft_gripper.sweep.'):
    importlib.import_module(m.name)
from soft_gripper import cli
with contextlib.redirect_stdout(io.StringIO()):
    rc = cli.main(['predict', '--angles-deg', '6', '6', '--json'])
assert rc == 0, rc
import os
assert cli.main(['urdf', '--out', os.devnull]) == 0      # the robot description, ROS-free
ros = sorted(n for n in sys.modules if n.split('.')[0] in ('rclpy', 'rosidl_runtime_py', 'rpyutils'))
print('ROS_MODULES', ros)
"""
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert "ROS_MODULES []" in out.stdout, out.stdout
