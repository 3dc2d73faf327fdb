"""Structure of ``launch/*.launch.py``, checked without the ``launch`` package.

``launch`` and ``launch_ros`` are not on PyPI, so the launch files cannot be
run here. They are small and declarative; this test reads each one with
:mod:`ast`, evaluates its constant parts (strings, lists, dicts, the
``FindPackageShare('soft_gripper')`` paths) and checks what a launch would
otherwise find out at start-up, one process at a time:

* every executable of this package that it names is a console script of
  ``setup.py``, under the node name that the node's class gives itself;
  other packages' executables are ``exec_depend`` in ``package.xml``;
* every parameter file it names exists, is the node's (its top key), and
  every parameter in it and every parameter set inline is one the node
  declares (the ``ParamSpec`` tables of ``soft_gripper/nodes``, by name:
  the values are the nodes' to check);
* every node gets ``use_sim_time`` from the one expression ``pacing !=
  'free_run'``, and ``pacing`` defaults to ``synchronous`` (on hardware to
  ``auto``: ``free_run`` for the CiA 402 driver, which runs on the wall clock);
* a launch starts all its nodes or none: the optional packages are checked
  before the first node, and the exit of any node of this package ends the
  launch (``OnProcessExit`` -> ``Shutdown``), so none outlives it;
* every ``LaunchConfiguration`` is a declared argument, every other file it
  names (RViz config, included launch file) exists, and the URDF command is
  ``soft-gripper urdf`` of the scene argument.

In a full ROS 2 Jazzy install, ``ros2 launch soft_gripper sim.launch.py``
starts them (README, "Launch, URDF, RViz"). The launch files share one
helper module (``launch/soft_gripper_launch.py``, imported as ``common``);
``launch_structure`` evaluates its functions as part of each file.
"""

from __future__ import annotations

import os

import pytest
import yaml
from deps import require
from launch_structure import (
    REPO,
    Call,
    Unknown,
    calls,
    console_scripts,
    declared_parameters,
    defaults,
    exec_depends,
    flatten,
    launch_description,
    node_name,
    set_by_checks,
    share_path,
    walk,
)

LAUNCH_FILES = sorted((REPO / 'launch').glob('*.launch.py'))
EXPECTED_LAUNCH_FILES = {'sim.launch.py', 'sequence.launch.py', 'hardware.launch.py'}
PACING = ('synchronous', 'lockstep', 'free_run')

require('rclpy')  # the node modules (ParamSpec tables) import rclpy


# ------------------------------------------------------------ the tests
def test_the_three_launch_files_are_there():
    assert {p.name for p in LAUNCH_FILES} >= EXPECTED_LAUNCH_FILES


@pytest.mark.parametrize('path', LAUNCH_FILES, ids=lambda p: p.name)
def test_nodes_are_console_scripts_under_their_own_names(path):
    scripts, depends = console_scripts(), exec_depends()
    nodes = calls(launch_description(path), 'Node')
    assert nodes, f'{path.name} starts no node'
    for n in nodes:
        package, executable, name = n.kw('package'), n.kw('executable'), n.kw('name')
        assert isinstance(executable, str), f'{path.name}: executable {executable!r} not constant'
        if package == 'soft_gripper':
            assert executable in scripts, (
                f'{path.name}: {executable!r} is not a console script of setup.py'
            )
            assert name == node_name(scripts[executable].split(':')[0]), (
                f'{path.name}: node {executable!r} renamed to {name!r}'
            )
            assert not n.kw('remappings'), f'{path.name}: {executable} is remapped off the contract'
        else:
            assert package in depends, (
                f'{path.name}: {package} is not an exec_depend in package.xml'
            )


@pytest.mark.parametrize('path', LAUNCH_FILES, ids=lambda p: p.name)
def test_parameters_are_files_that_exist_and_names_the_node_declares(path):
    scripts = console_scripts()
    for n in calls(launch_description(path), 'Node'):
        if n.kw('package') != 'soft_gripper':
            continue
        exe = n.kw('executable')
        declared = declared_parameters(exe)
        params = n.kw('parameters') or []
        assert isinstance(params, list), f'{path.name}: {exe} parameters {params!r}'
        for entry in params:
            if isinstance(entry, dict):
                where, names = 'inline', set(entry)
            else:
                file = share_path(entry)
                assert file is not None, f'{path.name}: {exe}: parameter entry {entry!r}'
                assert file.is_file(), f'{path.name}: {exe}: {file.relative_to(REPO)} missing'
                data = yaml.safe_load(file.read_text())
                own = node_name(scripts[exe].split(':')[0])
                assert set(data) <= {own, '/**'}, (
                    f'{file.relative_to(REPO)}: top keys {sorted(data)} are not {own!r}'
                )
                where = str(file.relative_to(REPO))
                names = set().union(*(flatten(v['ros__parameters']) for v in data.values()))
            unknown = names - declared
            assert not unknown, f'{path.name}: {exe} ({where}) sets undeclared {sorted(unknown)}'


@pytest.mark.parametrize('path', LAUNCH_FILES, ids=lambda p: p.name)
def test_use_sim_time_follows_pacing_on_every_node(path):
    ld = launch_description(path)
    args = {a.args[0]: a for a in calls(ld, 'DeclareLaunchArgument')}
    if path.name == 'hardware.launch.py':  # auto: the driver's (test_hardware_pacing...)
        assert args['pacing'].kw('default_value') == 'auto'
        assert set(args['pacing'].kw('choices')) == set(PACING) | {'auto'}
    else:
        assert args['pacing'].kw('default_value') == 'synchronous'
        assert set(args['pacing'].kw('choices')) == set(PACING)
    expected = Call(
        'NotEqualsSubstitution', (Call('LaunchConfiguration', ('pacing',), {}), 'free_run'), {}
    )
    for n in calls(ld, 'Node'):
        inline = [e for e in (n.kw('parameters') or []) if isinstance(e, dict)]
        values = [e['use_sim_time'] for e in inline if 'use_sim_time' in e]
        assert values == [expected], (
            f'{path.name}: {n.kw("executable")} use_sim_time {values!r}, not pacing != free_run'
        )


@pytest.mark.parametrize('path', LAUNCH_FILES, ids=lambda p: p.name)
def test_configurations_are_declared_and_named_files_exist(path):
    ld = launch_description(path)
    declared = {a.args[0] for a in calls(ld, 'DeclareLaunchArgument')}
    if calls(ld, 'OpaqueFunction'):  # the optional-package check
        declared |= set_by_checks()
    used = {c.args[0] for c in calls(ld, 'LaunchConfiguration')}
    assert used <= declared, f'{path.name}: undeclared arguments {sorted(used - declared)}'
    for p in walk(ld):
        if (
            isinstance(p, Call)
            and p.name == 'PathJoinSubstitution'
            and p.args[0][0].name == 'FindPackageShare'
        ):
            file = share_path(p)
            assert file.is_file(), f'{path.name}: {file.relative_to(REPO)} missing'


def test_sim_launch_describes_the_robot_with_soft_gripper_urdf_of_the_scene():
    ld = launch_description(REPO / 'launch' / 'sim.launch.py')
    rsp, obj = [n for n in calls(ld, 'Node') if n.kw('package') == 'robot_state_publisher']
    (desc,) = [e['robot_description'] for e in rsp.kw('parameters') if 'robot_description' in e]
    assert desc.name == 'ParameterValue' and desc.kw('value_type') == Unknown('str')
    # the object's frame: the same description, fed the relay's joint states
    assert not rsp.kw('remappings')
    assert [e['robot_description'] for e in obj.kw('parameters') if 'robot_description' in e] == [
        desc
    ]
    remap = dict(obj.kw('remappings'))
    relay = (REPO / 'soft_gripper/nodes/object_joint_states.py').read_text()
    assert f"JointState, '{remap['joint_states']}'" in relay
    assert 'object_joint_states' in [n.kw('executable') for n in calls(ld, 'Node')]
    (command,) = desc.args
    cli, sub, scene = command.args[0]
    prefix, *parts = cli.args[0]
    assert prefix == Call('FindPackagePrefix', ('soft_gripper',), {})
    assert parts[:2] == ['lib', 'soft_gripper'] and parts[2] in console_scripts()
    assert parts[2] == 'soft-gripper' and sub.strip() == 'urdf'
    assert scene == Call('LaunchConfiguration', ('scene',), {})
    # and that command exists and prints the URDF of a scene
    from soft_gripper.cli import main

    assert main(['urdf', 'table2', '--out', os.devnull]) == 0
    (rviz,) = [n for n in calls(ld, 'Node') if n.kw('package') == 'rviz2']
    assert rviz.kw('arguments')[0] == '-d' and share_path(rviz.kw('arguments')[1]).is_file()


def test_sequence_launch_includes_sim_and_shuts_down_when_the_sequencer_exits():
    ld = launch_description(REPO / 'launch' / 'sequence.launch.py')
    (include,) = calls(ld, 'IncludeLaunchDescription')
    assert share_path(include.args[0].args[0]) == REPO / 'launch' / 'sim.launch.py'
    (handler,) = calls(ld, 'OnProcessExit')
    target = handler.kw('target_action')
    assert isinstance(target, Call) and target.kw('executable') == 'grasp_sequencer'
    assert [e.args[0] if e.args else e.kw('event') for e in handler.kw('on_exit')][
        0
    ].name == 'Shutdown'


def test_hardware_launch_offers_only_drivers_that_are_console_scripts():
    ld = launch_description(REPO / 'launch' / 'hardware.launch.py')
    args = {a.args[0]: a for a in calls(ld, 'DeclareLaunchArgument')}
    choices = args['driver'].kw('choices')
    assert args['driver'].kw('default_value') == 'dc_motor_driver' and 'dc_motor_driver' in choices
    assert set(choices) <= set(console_scripts())
    nodes = {n.kw('executable'): n for n in calls(ld, 'Node')}
    for driver in choices:  # each started exactly when chosen
        assert nodes[driver].kw('condition') == Call(
            'IfCondition',
            (
                Call(
                    'EqualsSubstitution', (Call('LaunchConfiguration', ('driver',), {}), driver), {}
                ),
            ),
            {},
        )
    assert {'pid_controller', 'pose_predictor'} <= set(nodes)


def test_the_evaluator_sees_a_wrong_parameter(tmp_path):
    """The structure checks can fail: an undeclared name and a missing file are caught."""
    bad = tmp_path / 'bad.launch.py'
    bad.write_text(
        (REPO / 'launch' / 'sim.launch.py')
        .read_text()
        .replace("{'scene': scene,", "{'scenery': scene,")
        .replace("'gripper.yaml'", "'griper.yaml'")
    )
    with pytest.raises(AssertionError, match='griper.yaml'):
        test_parameters_are_files_that_exist_and_names_the_node_declares(bad)
    bad.write_text(bad.read_text().replace("'griper.yaml'", "'gripper.yaml'"))
    with pytest.raises(AssertionError, match="undeclared \\['scenery'\\]"):
        test_parameters_are_files_that_exist_and_names_the_node_declares(bad)
    bad.write_text(bad.read_text().replace("'use_sim_time': sim_time}", "'use_sim_time': True}", 1))
    with pytest.raises(AssertionError, match='not pacing != free_run'):
        test_use_sim_time_follows_pacing_on_every_node(bad)


#: the nodes of this package without which a launch is not what it says
ESSENTIAL = {
    'gripper_sim',
    'pid_controller',
    'pose_predictor',
    'dc_motor_driver',
    'cia402_driver',
    'grasp_sequencer',
}


def _shutdown_targets(ld):
    out = []
    for h in calls(ld, 'OnProcessExit'):
        events = [e.kw('event') for e in h.kw('on_exit') if e.name == 'EmitEvent']
        if any(isinstance(e, Call) and e.name == 'Shutdown' for e in events):
            out.append(h.kw('target_action'))
    return out


@pytest.mark.parametrize('path', LAUNCH_FILES, ids=lambda p: p.name)
def test_the_exit_of_an_essential_node_ends_the_launch(path):
    ld = launch_description(path)
    targets = _shutdown_targets(ld)
    for n in calls(ld, 'Node'):
        if n.kw('package') == 'soft_gripper' and n.kw('executable') in ESSENTIAL:
            assert any(t is n for t in targets), (
                f'{path.name}: {n.kw("executable")} can exit and leave the others running '
                f'(no OnProcessExit -> Shutdown on it)'
            )


def test_optional_packages_are_checked_before_any_node_starts():
    ld = launch_description(REPO / 'launch' / 'sim.launch.py')
    entities = ld.args[0]
    kinds = [e.name if isinstance(e, Call) else None for e in entities]
    assert 'OpaqueFunction' in kinds, 'sim.launch.py does not check its optional packages'
    assert kinds.index('OpaqueFunction') < kinds.index('Node'), (
        'sim.launch.py starts a node before it checks the optional packages'
    )
    assert 'have_robot_state_publisher' in set_by_checks()
    have = Call(
        'IfCondition', (Call('LaunchConfiguration', ('have_robot_state_publisher',), {}),), {}
    )
    for n in calls(ld, 'Node'):
        if n.kw('package') == 'robot_state_publisher':  # started only where installed
            assert n.kw('condition') == have, n.kw('name')
    # sequence.launch.py includes sim.launch.py before its own node
    seq = launch_description(REPO / 'launch' / 'sequence.launch.py').args[0]
    kinds = [e.name if isinstance(e, Call) else None for e in seq]
    assert kinds.index('IncludeLaunchDescription') < kinds.index('Node')


@pytest.mark.parametrize(
    'driver, given, pacing',
    [
        ('dc_motor_driver', None, 'synchronous'),
        ('cia402_driver', None, 'free_run'),
        ('cia402_driver', 'free_run', 'free_run'),
        ('dc_motor_driver', 'lockstep', 'lockstep'),
    ],
)
def test_hardware_pacing_auto_is_what_the_driver_needs(driver, given, pacing):
    """``driver:=cia402_driver`` alone runs the drive on the wall clock (it refuses
    ``synchronous``: cia402_driver checks its pacing at start-up)."""
    ld = launch_description(REPO / 'launch' / 'hardware.launch.py')
    args = defaults(ld, {'driver': driver, **({'pacing': given} if given else {})})
    assert args['pacing'] == pacing
    from launch_structure import node_command

    (cmd,) = [
        c
        for n in calls(ld, 'Node')
        if n.kw('executable') == driver and (c := node_command(n, args)) is not None
    ]
    assert (
        f'pacing:={pacing}' in cmd[1]
        and f'use_sim_time:={str(pacing != "free_run").lower()}' in cmd[1]
    )


def test_rviz_config_shows_robot_markers_and_both_poses():
    from soft_gripper.description import FRAME_ID

    cfg = yaml.safe_load((REPO / 'rviz' / 'soft_gripper.rviz').read_text())
    manager = cfg['Visualization Manager']
    assert manager['Global Options']['Fixed Frame'] == FRAME_ID
    shown = {}
    for d in manager['Displays']:
        topic = d.get('Description Topic', d.get('Topic', {})).get('Value')
        shown.setdefault(d['Class'].split('/')[-1], set()).add(topic)
    assert shown['RobotModel'] == {'/robot_description'}
    # gripper_sim publishes its markers on ~/markers, i.e. /<node name>/markers
    sim = node_name('soft_gripper.nodes.gripper_sim')
    assert "'~/markers'" in (REPO / 'soft_gripper/nodes/gripper_sim.py').read_text()
    assert shown['MarkerArray'] == {f'/{sim}/markers'}
    assert shown['Pose'] == {'/object_pose/simulated', '/object_pose/predicted'}


NUMBERS = {'six': 6, 'seven': 7, 'eight': 8, 'nine': 9, 'ten': 10, 'eleven': 11, 'twelve': 12}


def test_readme_counts_the_executables_and_names_every_launch_argument():
    """The README's node count and node table match setup.py's console scripts, and its
    launch table names every argument each launch file declares (e.g. drive_config)."""
    import re

    readme = (REPO / 'README.md').read_text()
    nodes = sorted(set(console_scripts()) - {'soft-gripper'})
    counts = {
        NUMBERS[w.lower()]
        for w in re.findall(r'\b(\w+) node executables', readme)
        if w.lower() in NUMBERS
    }
    assert counts == {len(nodes)}, (
        f'README counts {counts} node executables, setup.py has {len(nodes)}: {nodes}'
    )
    table = {m.group(1) for m in re.finditer(r'^\| `(\w+)` \|', readme, re.M)}
    assert set(nodes) <= table, f'not in the README node table: {sorted(set(nodes) - table)}'
    for path in LAUNCH_FILES:
        (row,) = [line for line in readme.splitlines() if line.startswith(f'| `{path.name}`')]
        declared = {a.args[0] for a in calls(launch_description(path), 'DeclareLaunchArgument')}
        if path.name == 'sequence.launch.py':  # "the same" as sim.launch.py, plus its own
            declared -= {
                a.args[0]
                for a in calls(
                    launch_description(REPO / 'launch' / 'sim.launch.py'), 'DeclareLaunchArgument'
                )
            }
        missing = {a for a in declared if f'`{a}`' not in row}
        assert not missing, f'README launch table, {path.name}: {sorted(missing)} not named'
