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
"""
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.conditions import IfCondition
from launch.substitutions import (Command, LaunchConfiguration, NotEqualsSubstitution,
                                  PathJoinSubstitution)
from launch_ros.actions import Node
from launch_ros.parameter_descriptions import ParameterValue
from launch_ros.substitutions import FindPackagePrefix, FindPackageShare

SHARE = FindPackageShare('soft_gripper')


def generate_launch_description():
    scene = ParameterValue(LaunchConfiguration('scene'), value_type=str)
    pacing = LaunchConfiguration('pacing')
    record_dir = LaunchConfiguration('record_dir')
    sim_time = NotEqualsSubstitution(pacing, 'free_run')
    cli = PathJoinSubstitution([FindPackagePrefix('soft_gripper'), 'lib', 'soft_gripper',
                                'soft-gripper'])
    urdf = Command([cli, ' urdf ', LaunchConfiguration('scene')])
    return LaunchDescription([
        DeclareLaunchArgument('scene', default_value='table2',
                              description='scene name (config/scenes) or YAML path'),
        DeclareLaunchArgument('pacing', default_value='synchronous',
                              choices=['synchronous', 'lockstep', 'free_run'],
                              description='gripper_sim pacing; use_sim_time unless free_run'),
        DeclareLaunchArgument('record_dir', default_value='',
                              description='record the contract topics to this MCAP bag '
                                          'directory (empty: no recording)'),
        DeclareLaunchArgument('rviz', default_value='false',
                              description='open RViz with rviz/soft_gripper.rviz'),
        Node(package='soft_gripper', executable='gripper_sim', name='gripper_sim',
             output='screen',
             parameters=[PathJoinSubstitution([SHARE, 'config', 'gripper.yaml']),
                         {'scene': scene, 'pacing': pacing, 'use_sim_time': sim_time}]),
        Node(package='soft_gripper', executable='pid_controller', name='pid_controller',
             output='screen',
             parameters=[PathJoinSubstitution([SHARE, 'config', 'controller.yaml']),
                         {'use_sim_time': sim_time}]),
        Node(package='soft_gripper', executable='pose_predictor', name='pose_predictor',
             output='screen',
             parameters=[{'scene': scene, 'use_sim_time': sim_time}]),
        Node(package='robot_state_publisher', executable='robot_state_publisher',
             name='robot_state_publisher', output='screen',
             parameters=[{'robot_description': ParameterValue(urdf, value_type=str),
                          'use_sim_time': sim_time}]),
        # the object's frame: its pose as joint states, through a second state publisher
        Node(package='soft_gripper', executable='object_joint_states',
             name='object_joint_states', output='screen',
             parameters=[{'use_sim_time': sim_time}]),
        Node(package='robot_state_publisher', executable='robot_state_publisher',
             name='object_state_publisher', output='screen',
             remappings=[('joint_states', '/object_joint_states'),
                         ('robot_description', 'object_state_publisher/robot_description')],
             parameters=[{'robot_description': ParameterValue(urdf, value_type=str),
                          'use_sim_time': sim_time}]),
        Node(package='soft_gripper', executable='bag_recorder', name='bag_recorder',
             output='screen', condition=IfCondition(NotEqualsSubstitution(record_dir, '')),
             parameters=[{'output': ParameterValue(record_dir, value_type=str),
                          'use_sim_time': sim_time}]),
        Node(package='rviz2', executable='rviz2', name='rviz2', output='screen',
             arguments=['-d', PathJoinSubstitution([SHARE, 'rviz', 'soft_gripper.rviz'])],
             condition=IfCondition(LaunchConfiguration('rviz')),
             parameters=[{'use_sim_time': sim_time}]),
    ])
