"""``sim.launch.py`` plus ``grasp_sequencer``; everything stops when the sequence is done.

::

    ros2 launch soft_gripper sequence.launch.py                 # Table II, simulated time
    ros2 launch soft_gripper sequence.launch.py sequence:=my.yaml hold_s:=2.0 rviz:=true

The sequencer prints one line per motion and the per-motion summary, then
exits; its exit shuts the launch down (the other nodes get SIGINT).
"""

import os
import sys

from launch.actions import DeclareLaunchArgument, IncludeLaunchDescription
from launch.launch_description_sources import PythonLaunchDescriptionSource
from launch.substitutions import LaunchConfiguration, PathJoinSubstitution
from launch_ros.parameter_descriptions import ParameterValue

from launch import LaunchDescription

sys.path.insert(0, os.path.dirname(__file__))  # soft_gripper_launch.py lies beside this file
import soft_gripper_launch as common  # noqa: E402


def generate_launch_description():
    sequence = ParameterValue(LaunchConfiguration('sequence'), value_type=str)
    hold_s = ParameterValue(LaunchConfiguration('hold_s'), value_type=float)
    sequencer = common.package_node(
        'grasp_sequencer',
        [{'sequence': sequence, 'hold_s': hold_s, 'use_sim_time': common.sim_time()}],
    )
    return LaunchDescription(
        [
            common.scene_argument(),
            common.pacing_argument('gripper_sim pacing'),
            *common.recording_arguments(),
            DeclareLaunchArgument(
                'sequence',
                default_value='table2',
                description='sequence name (config/sequences) or YAML path',
            ),
            DeclareLaunchArgument(
                'hold_s',
                default_value='0.0',
                description='override every motion\'s hold, s (0: as in the file)',
            ),
            IncludeLaunchDescription(
                PythonLaunchDescriptionSource(
                    PathJoinSubstitution([common.SHARE, 'launch', 'sim.launch.py'])
                ),
                launch_arguments={
                    'scene': LaunchConfiguration('scene'),
                    'pacing': LaunchConfiguration('pacing'),
                    'record_dir': LaunchConfiguration('record_dir'),
                    'rviz': LaunchConfiguration('rviz'),
                }.items(),
            ),
            sequencer,
            common.end_with(sequencer, 'grasp_sequencer finished'),
        ]
    )
