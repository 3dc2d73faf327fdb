"""What the three launch files share (imported by them from beside them, not a launch file).

* :func:`pacing_argument`, :func:`scene_argument` and :func:`sim_time` -- one
  ``pacing`` argument and one rule: ``use_sim_time`` unless ``pacing`` is
  ``free_run`` (in ``synchronous`` and ``lockstep`` the plant side publishes
  ``/clock``);
* :func:`controller_and_predictor` -- ``pid_controller`` and ``pose_predictor``,
  the same two nodes on the simulator and on hardware;
* :func:`package_node`, :func:`state_publisher` and :func:`recording_arguments`
  -- a node of this package under its contract name, a ``robot_state_publisher``
  of a URDF, and the ``record_dir`` / ``rviz`` arguments that ``sequence.launch.py``
  passes on to ``sim.launch.py``;
* :func:`end_with` and :func:`essential` (a node with its handler) -- a launch
  starts every node it names or none: when an
  essential node exits (a bad parameter, a driver that cannot start, Ctrl-C
  on it), the launch shuts down and the others get SIGINT;
* :func:`optional_packages` -- checked before anything starts: a missing
  ``robot_state_publisher`` is said once (the loop runs without ``/tf``); RViz
  asked for but not installed refuses the launch before any process starts.

``test/test_launch_files.py`` reads these functions with the launch files
(with :mod:`ast`: keep them declarative -- assignments and one ``return``).
"""

from ament_index_python.packages import PackageNotFoundError, get_package_prefix
from launch.actions import (
    DeclareLaunchArgument,
    EmitEvent,
    LogInfo,
    OpaqueFunction,
    RegisterEventHandler,
    SetLaunchConfiguration,
)
from launch.event_handlers import OnProcessExit
from launch.events import Shutdown
from launch.substitutions import LaunchConfiguration, NotEqualsSubstitution, PathJoinSubstitution
from launch_ros.actions import Node
from launch_ros.parameter_descriptions import ParameterValue
from launch_ros.substitutions import FindPackageShare

SHARE = FindPackageShare('soft_gripper')
PACING = ['synchronous', 'lockstep', 'free_run']


def pacing_argument(description, default_value='synchronous', choices=PACING):
    """The ``pacing`` argument."""
    return DeclareLaunchArgument(
        'pacing',
        default_value=default_value,
        choices=choices,
        description=description + '; use_sim_time unless free_run',
    )


def scene_argument(description='scene name (config/scenes) or YAML path'):
    return DeclareLaunchArgument('scene', default_value='table2', description=description)


def sim_time():
    """``use_sim_time`` of every node: ``pacing != free_run``."""
    return NotEqualsSubstitution(LaunchConfiguration('pacing'), 'free_run')


def package_node(executable, parameters, condition=None):
    """A node of this package under its own name (the contract's), output on the screen."""
    return Node(
        package='soft_gripper',
        executable=executable,
        name=executable,
        output='screen',
        condition=condition,
        parameters=parameters,
    )


def state_publisher(name, description, condition, remappings=None):
    """A ``robot_state_publisher`` named ``name`` publishing the URDF ``description``."""
    return Node(
        package='robot_state_publisher',
        executable='robot_state_publisher',
        name=name,
        output='screen',
        condition=condition,
        remappings=remappings,
        parameters=[
            {
                'robot_description': ParameterValue(description, value_type=str),
                'use_sim_time': sim_time(),
            }
        ],
    )


def recording_arguments():
    """``record_dir`` and ``rviz``: sim.launch.py's, passed on by sequence.launch.py."""
    return [
        DeclareLaunchArgument(
            'record_dir',
            default_value='',
            description='record the contract topics to this MCAP bag '
            'directory (empty: no recording)',
        ),
        DeclareLaunchArgument(
            'rviz', default_value='false', description='open RViz with rviz/soft_gripper.rviz'
        ),
    ]


def controller_and_predictor():
    """``pid_controller`` (config/controller.yaml) and ``pose_predictor`` (the scene)."""
    pid = package_node(
        'pid_controller',
        [PathJoinSubstitution([SHARE, 'config', 'controller.yaml']), {'use_sim_time': sim_time()}],
    )
    scene = ParameterValue(LaunchConfiguration('scene'), value_type=str)
    predictor = package_node('pose_predictor', [{'scene': scene, 'use_sim_time': sim_time()}])
    return [pid, predictor]


def end_with(node, reason='an essential node exited'):
    """Shut the launch down when ``node``'s process exits (for whatever reason)."""
    return RegisterEventHandler(
        OnProcessExit(target_action=node, on_exit=[EmitEvent(event=Shutdown(reason=reason))])
    )


def essential(node, name):
    """``node`` and the handler that ends the launch when it exits (``'<name> exited'``)."""
    return [node, end_with(node, name + ' exited')]


def _have(package):
    try:
        get_package_prefix(package)
        return True
    except (PackageNotFoundError, ValueError):
        return False


def _check_optional_packages(context):
    """Before any node starts: ``have_robot_state_publisher``, and RViz if asked for."""
    rviz = LaunchConfiguration('rviz').perform(context).lower() in ('true', '1')
    if rviz and not _have('rviz2'):
        raise RuntimeError(
            'rviz:=true but package rviz2 is not installed (apt install '
            'ros-jazzy-rviz2, or launch without rviz:=true): nothing started'
        )
    if _have('robot_state_publisher'):
        return [SetLaunchConfiguration('have_robot_state_publisher', 'true')]
    return [
        SetLaunchConfiguration('have_robot_state_publisher', 'false'),
        LogInfo(
            msg='robot_state_publisher is not installed: running without /tf and '
            'without the robot model in RViz (apt install '
            'ros-jazzy-robot-state-publisher to have them)'
        ),
    ]


def optional_packages():
    """The check, as the first action of a launch file (nothing has started yet)."""
    return OpaqueFunction(function=_check_optional_packages)
