"""soft_gripper.core (and the offline CLI paths, the URDF generator too) never import rclpy.

Two independent checks: a static scan of every source file under core/, and
a fresh interpreter that imports every core module (and runs the offline
CLI) and then looks at ``sys.modules``.
"""
import pathlib
import re
import subprocess
import sys

import soft_gripper.core as core

CORE = pathlib.Path(core.__file__).parent


def test_no_rclpy_in_core_sources():
    offenders = [str(p) for p in CORE.rglob("*.py")
                 if re.search(r"^\s*(import|from)\s+(rclpy|rosidl|[a-z_]+_msgs)\b",
                              p.read_text(), re.M)]
    assert offenders == []


def test_sweep_imports_neither_ros_nor_the_nodes():
    """soft_gripper/sweep sits on core, io and identification results, below the nodes."""
    sweep = CORE.parent / "sweep"
    offenders = [str(p) for p in sweep.rglob("*.py")
                 if re.search(r"^\s*(import|from)\s+(rclpy|rosidl|[a-z_]+_msgs|soft_gripper\.nodes"
                              r"|\.\.nodes|\.\.demo)\b", p.read_text(), re.M)]
    assert sweep.is_dir() and offenders == []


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
