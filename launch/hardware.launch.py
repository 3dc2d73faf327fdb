"""Hardware bring-up: ``pid_controller`` + ``pose_predictor`` + a driver chosen by argument.

::

    ros2 launch soft_gripper hardware.launch.py                       # dc_motor_driver
    ros2 launch soft_gripper hardware.launch.py driver:=cia402_driver # real drives, free_run
    ros2 launch soft_gripper hardware.launch.py pacing:=free_run      # wall clock

The driver speaks the hardware rows of the contract (``/joint_states``,
``/effort_controller/commands``); the PID and the predictor run on it
unchanged. ``use_sim_time`` is true unless ``pacing`` is ``free_run`` (a
driver that paces itself publishes ``/clock``). ``pacing:=auto`` (the
default) is what the driver needs: ``synchronous`` for ``dc_motor_driver``,
``free_run`` (the wall clock) for ``cia402_driver``. When any of the three nodes exits (a
driver that cannot open its bus, a bad parameter), the launch ends: no
process outlives it. One ``Node`` per driver, started when ``driver`` names
it; a new driver adds its name to ``choices`` and its ``Node`` below.
"""

import os
import sys

from launch.actions import DeclareLaunchArgument, SetLaunchConfiguration
from launch.conditions import IfCondition
from launch.substitutions import EqualsSubstitution, IfElseSubstitution, LaunchConfiguration
from launch_ros.parameter_descriptions import ParameterValue

from launch import LaunchDescription

sys.path.insert(0, os.path.dirname(__file__))  # soft_gripper_launch.py lies beside this file
import soft_gripper_launch as common  # noqa: E402


def generate_launch_description():
    pacing = LaunchConfiguration('pacing')
    driver = LaunchConfiguration('driver')
    sim_time = common.sim_time()
    dc_motor = common.package_node(
        'dc_motor_driver',
        [{'pacing': pacing, 'use_sim_time': sim_time}],
        IfCondition(EqualsSubstitution(driver, 'dc_motor_driver')),
    )
    drive_config = ParameterValue(LaunchConfiguration('drive_config'), value_type=str)
    cia402 = common.package_node(
        'cia402_driver',
        [{'drive_config': drive_config, 'pacing': pacing, 'use_sim_time': sim_time}],
        IfCondition(EqualsSubstitution(driver, 'cia402_driver')),
    )
    pid, predictor = common.controller_and_predictor()
    return LaunchDescription(
        [
            DeclareLaunchArgument(
                'driver',
                default_value='dc_motor_driver',
                choices=['dc_motor_driver', 'cia402_driver'],
                description='the hardware-side node (cia402_driver: real '
                'CiA 402 drives, on the wall clock)',
            ),
            DeclareLaunchArgument(
                'drive_config',
                default_value='epos4',
                description='cia402_driver: drive parameter file '
                '(config/drives/<name>.yaml or a path)',
            ),
            common.pacing_argument(
                'driver pacing (auto: synchronous for dc_motor_driver, free_run for cia402_driver)',
                'auto',
                ['auto'] + common.PACING,
            ),
            # auto: the pacing the driver needs (a real drive runs on the wall clock)
            SetLaunchConfiguration(
                'pacing',
                IfElseSubstitution(
                    EqualsSubstitution(pacing, 'auto'),
                    IfElseSubstitution(
                        EqualsSubstitution(driver, 'cia402_driver'), 'free_run', 'synchronous'
                    ),
                    pacing,
                ),
            ),
            common.scene_argument('scene whose physics the predictor uses'),
            *common.essential(dc_motor, 'dc_motor_driver'),
            *common.essential(cia402, 'cia402_driver'),
            *common.essential(pid, 'pid_controller'),
            *common.essential(predictor, 'pose_predictor'),
        ]
    )
