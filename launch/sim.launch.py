"""Simulated bring-up: ``gripper_sim``, ``pid_controller``, ``pose_predictor``.

Also ``robot_state_publisher`` (the URDF of the scene's geometry, from
``soft-gripper urdf``, and ``/joint_states`` -> ``/tf``), the object's frame
(``object_joint_states``: ``/object_pose/simulated`` -> ``/object_joint_states``,
and a second state publisher, ``object_state_publisher``), and optionally
``bag_recorder`` and RViz::

    ros2 launch soft_gripper sim.launch.py
    ros2 launch soft_gripper sim.launch.py scene:=radial pacing:=free_run rviz:=true
    ros2 launch soft_gripper sim.launch.py record_dir:=run1

``use_sim_time`` is true unless ``pacing`` is ``free_run``: in
``synchronous`` and ``lockstep`` the simulator publishes ``/clock``. Node
names and topics are the contract's (docs/interfaces.md); parameters come
from ``config/gripper.yaml`` and ``config/controller.yaml``, with the
arguments below on top. The loop waits for a reference on
``/pid_controller/reference`` (or run ``sequence.launch.py``).

Before anything starts the optional packages are checked: without
``robot_state_publisher`` the launch says so once and runs without ``/tf``;
``rviz:=true`` without ``rviz2`` starts nothing. When ``gripper_sim``,
``pid_controller`` or ``pose_predictor`` exits, the launch ends (the others
get SIGINT): no process outlives it.
"""

import os
import sys

from launch.conditions import IfCondition
from launch.substitutions import (
    Command,
    LaunchConfiguration,
    NotEqualsSubstitution,
    PathJoinSubstitution,
)
from launch_ros.actions import Node
from launch_ros.parameter_descriptions import ParameterValue
from launch_ros.substitutions import FindPackagePrefix

from launch import LaunchDescription

sys.path.insert(0, os.path.dirname(__file__))  # soft_gripper_launch.py lies beside this file
import soft_gripper_launch as common  # noqa: E402


def generate_launch_description():
    scene = ParameterValue(LaunchConfiguration('scene'), value_type=str)
    pacing = LaunchConfiguration('pacing')
    record_dir = LaunchConfiguration('record_dir')
    sim_time = common.sim_time()
    have_rsp = IfCondition(LaunchConfiguration('have_robot_state_publisher'))
    cli = PathJoinSubstitution(
        [FindPackagePrefix('soft_gripper'), 'lib', 'soft_gripper', 'soft-gripper']
    )
    urdf = Command([cli, ' urdf ', LaunchConfiguration('scene')])
    sim = common.package_node(
        'gripper_sim',
        [
            PathJoinSubstitution([common.SHARE, 'config', 'gripper.yaml']),
            {'scene': scene, 'pacing': pacing, 'use_sim_time': sim_time},
        ],
    )
    pid, predictor = common.controller_and_predictor()
    return LaunchDescription(
        [
            common.scene_argument(),
            common.pacing_argument('gripper_sim pacing'),
            *common.recording_arguments(),
            common.optional_packages(),
            *common.essential(sim, 'gripper_sim'),
            *common.essential(pid, 'pid_controller'),
            *common.essential(predictor, 'pose_predictor'),
            common.state_publisher('robot_state_publisher', urdf, have_rsp),
            # the object's frame: its pose as joint states, through a second state publisher
            common.package_node('object_joint_states', [{'use_sim_time': sim_time}]),
            common.state_publisher(
                'object_state_publisher',
                urdf,
                have_rsp,
                [
                    ('joint_states', '/object_joint_states'),
                    ('robot_description', 'object_state_publisher/robot_description'),
                ],
            ),
            common.package_node(
                'bag_recorder',
                [{'output': ParameterValue(record_dir, value_type=str), 'use_sim_time': sim_time}],
                IfCondition(NotEqualsSubstitution(record_dir, '')),
            ),
            Node(
                package='rviz2',
                executable='rviz2',
                name='rviz2',
                output='screen',
                arguments=['-d', PathJoinSubstitution([common.SHARE, 'rviz', 'soft_gripper.rviz'])],
                condition=IfCondition(LaunchConfiguration('rviz')),
                parameters=[{'use_sim_time': sim_time}],
            ),
        ]
    )
