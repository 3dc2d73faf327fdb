"""Hardware bring-up: ``pid_controller`` + ``pose_predictor`` + a driver chosen by argument.

::

    ros2 launch soft_gripper hardware.launch.py                       # dc_motor_driver
    ros2 launch soft_gripper hardware.launch.py driver:=cia402_driver pacing:=free_run
    ros2 launch soft_gripper hardware.launch.py pacing:=free_run      # wall clock

The driver speaks the hardware rows of the contract (``/joint_states``,
``/effort_controller/commands``); the PID and the predictor run on it
unchanged. ``use_sim_time`` is true unless ``pacing`` is ``free_run`` (a
driver that paces itself publishes ``/clock``); a real drive runs on the
wall clock, i.e. with ``pacing:=free_run``. One ``Node`` per driver, started
when ``driver`` names it; a new driver adds its name to ``choices`` and its
``Node`` below.
"""
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.conditions import IfCondition
from launch.substitutions import (EqualsSubstitution, LaunchConfiguration, NotEqualsSubstitution,
                                  PathJoinSubstitution)
from launch_ros.actions import Node
from launch_ros.parameter_descriptions import ParameterValue
from launch_ros.substitutions import FindPackageShare

SHARE = FindPackageShare('soft_gripper')


def generate_launch_description():
    scene = ParameterValue(LaunchConfiguration('scene'), value_type=str)
    pacing = LaunchConfiguration('pacing')
    driver = LaunchConfiguration('driver')
    sim_time = NotEqualsSubstitution(pacing, 'free_run')
    return LaunchDescription([
        DeclareLaunchArgument('driver', default_value='dc_motor_driver',
                              choices=['dc_motor_driver', 'cia402_driver'],
                              description='the hardware-side node (cia402_driver: real '
                                          'CiA 402 drives, with pacing:=free_run)'),
        DeclareLaunchArgument('drive_config', default_value='epos4',
                              description='cia402_driver: drive parameter file '
                                          '(config/drives/<name>.yaml or a path)'),
        DeclareLaunchArgument('pacing', default_value='synchronous',
                              choices=['synchronous', 'lockstep', 'free_run'],
                              description='driver pacing; use_sim_time unless free_run'),
        DeclareLaunchArgument('scene', default_value='table2',
                              description='scene whose physics the predictor uses'),
        Node(package='soft_gripper', executable='dc_motor_driver', name='dc_motor_driver',
             output='screen', condition=IfCondition(EqualsSubstitution(driver, 'dc_motor_driver')),
             parameters=[{'pacing': pacing, 'use_sim_time': sim_time}]),
        Node(package='soft_gripper', executable='cia402_driver', name='cia402_driver',
             output='screen', condition=IfCondition(EqualsSubstitution(driver, 'cia402_driver')),
             parameters=[{'drive_config': ParameterValue(LaunchConfiguration('drive_config'),
                                                         value_type=str),
                          'pacing': pacing, 'use_sim_time': sim_time}]),
        Node(package='soft_gripper', executable='pid_controller', name='pid_controller',
             output='screen',
             parameters=[PathJoinSubstitution([SHARE, 'config', 'controller.yaml']),
                         {'use_sim_time': sim_time}]),
        Node(package='soft_gripper', executable='pose_predictor', name='pose_predictor',
             output='screen',
             parameters=[{'scene': scene, 'use_sim_time': sim_time}]),
    ])
