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
  'free_run'``, and ``pacing`` defaults to ``synchronous``;
* every ``LaunchConfiguration`` is a declared argument, every other file it
  names (RViz config, included launch file) exists, and the URDF command is
  ``soft-gripper urdf`` of the scene argument.

In a full ROS 2 Jazzy install, ``ros2 launch soft_gripper sim.launch.py``
starts them (README, "Launch, URDF, RViz").
"""
from __future__ import annotations

import ast
import os
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pytest
import yaml

REPO = Path(__file__).resolve().parent.parent
LAUNCH_FILES = sorted((REPO / 'launch').glob('*.launch.py'))
EXPECTED_LAUNCH_FILES = {'sim.launch.py', 'sequence.launch.py', 'hardware.launch.py'}
PACING = ('synchronous', 'lockstep', 'free_run')

if not os.environ.get('CI'):
    pytest.importorskip('rclpy')        # the node modules (ParamSpec tables) import rclpy


# ------------------------------------------------------------ a tiny evaluator
@dataclass(frozen=True)
class Call:
    """A call in a launch file, its arguments evaluated as far as they are constant."""

    name: str
    args: tuple
    kwargs: dict = field(hash=False)

    def kw(self, key, default=None):
        return self.kwargs.get(key, default)


@dataclass(frozen=True)
class Unknown:
    """An expression whose value is known only at launch time."""

    source: str


def _evaluate(node: ast.AST, env: dict) -> Any:
    if isinstance(node, ast.Constant):
        return node.value
    if isinstance(node, (ast.List, ast.Tuple)):
        return [_evaluate(e, env) for e in node.elts]
    if isinstance(node, ast.Dict):
        return {_evaluate(k, env): _evaluate(v, env) for k, v in zip(node.keys, node.values)}
    if isinstance(node, ast.Name):
        return env.get(node.id, Unknown(node.id))
    if isinstance(node, ast.Call):
        func = node.func
        if isinstance(func, ast.Attribute) and func.attr == 'items' and not node.args:
            return _evaluate(func.value, env)           # {...}.items() of launch_arguments
        name = func.id if isinstance(func, ast.Name) else getattr(func, 'attr', '?')
        return Call(name, tuple(_evaluate(a, env) for a in node.args),
                    {k.arg: _evaluate(k.value, env) for k in node.keywords})
    return Unknown(ast.unparse(node))


def _launch_description(path: Path) -> Call:
    """The ``LaunchDescription`` that ``generate_launch_description()`` returns."""
    tree = ast.parse(path.read_text(), filename=str(path))
    env: dict = {}

    def assign(stmt):
        if isinstance(stmt, ast.Assign) and len(stmt.targets) == 1 \
                and isinstance(stmt.targets[0], ast.Name):
            env[stmt.targets[0].id] = _evaluate(stmt.value, env)

    for stmt in tree.body:
        assign(stmt)
    (gen,) = [s for s in tree.body
              if isinstance(s, ast.FunctionDef) and s.name == 'generate_launch_description']
    for stmt in gen.body:
        assign(stmt)
        if isinstance(stmt, ast.Return):
            ld = _evaluate(stmt.value, env)
            assert isinstance(ld, Call) and ld.name == 'LaunchDescription', path.name
            return ld
    raise AssertionError(f'{path.name}: generate_launch_description returns nothing')


def _walk(value):
    """Every value inside ``value`` (calls, lists, dicts), depth first."""
    yield value
    children = []
    if isinstance(value, Call):
        children = list(value.args) + list(value.kwargs.values())
    elif isinstance(value, list):
        children = value
    elif isinstance(value, dict):
        children = list(value.keys()) + list(value.values())
    for c in children:
        yield from _walk(c)


def _calls(value, name):
    return [v for v in _walk(value) if isinstance(v, Call) and v.name == name]


def _path(value) -> Path | None:
    """The repository file of a ``PathJoinSubstitution([FindPackageShare('soft_gripper'), ...])``."""
    if not (isinstance(value, Call) and value.name == 'PathJoinSubstitution'):
        return None
    head, *parts = value.args[0]
    assert isinstance(head, Call) and head.name == 'FindPackageShare' \
        and head.args == ('soft_gripper',), f'unexpected path root {head!r}'
    assert all(isinstance(p, str) for p in parts), f'non-constant path {value!r}'
    return REPO.joinpath(*parts)


# ------------------------------------------------------------ the package's facts
def _console_scripts() -> dict:
    """``{script: 'module:function'}`` from setup.py's entry points."""
    tree = ast.parse((REPO / 'setup.py').read_text())
    for kw in (n for n in ast.walk(tree) if isinstance(n, ast.keyword)):
        if kw.arg == 'entry_points':
            scripts = ast.literal_eval(kw.value)['console_scripts']
            return dict((s.strip() for s in line.split('=', 1)) for line in scripts)
    raise AssertionError('setup.py has no entry_points')


def _exec_depends() -> set:
    root = ET.parse(REPO / 'package.xml').getroot()
    return {e.text.strip() for e in root.iter('exec_depend')}


def _node_name(module: str) -> str:
    """The name a node module's class passes to ``super().__init__`` (its first argument)."""
    tree = ast.parse(Path(REPO, *module.split('.')).with_suffix('.py').read_text())
    for call in (n for n in ast.walk(tree) if isinstance(n, ast.Call)):
        f = call.func
        if isinstance(f, ast.Attribute) and f.attr == '__init__' \
                and isinstance(f.value, ast.Call) and getattr(f.value.func, 'id', '') == 'super' \
                and call.args and isinstance(call.args[0], ast.Constant):
            return call.args[0].value
    raise AssertionError(f'{module}: no super().__init__(<node name>, ...)')


def _declared_parameters(executable: str) -> set:
    """Names of the parameters the node behind ``executable`` declares.

    From the nodes' ``ParamSpec`` tables (``soft_gripper/nodes/*.py``);
    ``bag_recorder`` declares its own with ``declare_parameter``. Every rclpy
    node also has ``use_sim_time``.
    """
    from soft_gripper.nodes import hardware_node, node_support
    names = {'use_sim_time'}
    if executable in ('gripper_sim', 'dc_motor_driver'):
        from soft_gripper.nodes.dc_motor_driver import DC_SPECS
        from soft_gripper.nodes.gripper_sim import SIM_SPECS
        own = SIM_SPECS if executable == 'gripper_sim' else DC_SPECS
        specs = tuple(hardware_node.HARDWARE_SPECS) + tuple(own)
    elif executable == 'pid_controller':
        from soft_gripper.nodes import pid_controller as pc
        specs = pc.COMMON_SPECS + tuple(
            s for j in node_support.DEFAULT_JOINT_NAMES for s in pc._joint_specs(j))
    elif executable == 'pose_predictor':
        from soft_gripper.nodes.pose_predictor import SPECS as specs
    elif executable == 'grasp_sequencer':
        from soft_gripper.nodes.grasp_sequencer import SPECS as specs
    elif executable == 'bag_recorder':
        tree = ast.parse((REPO / 'soft_gripper/nodes/bag_recorder.py').read_text())
        return names | {c.args[0].value for c in ast.walk(tree) if isinstance(c, ast.Call)
                        and getattr(c.func, 'attr', '') == 'declare_parameter'}
    else:
        raise AssertionError(f'{executable}: add its parameter table to _declared_parameters')
    return names | {s.name for s in specs}


def _flatten(d: dict, prefix: str = '') -> set:
    """Dotted parameter names of a ``ros__parameters`` mapping."""
    out = set()
    for k, v in d.items():
        if isinstance(v, dict):
            out |= _flatten(v, f'{prefix}{k}.')
        else:
            out.add(prefix + k)
    return out


# ------------------------------------------------------------ the tests
def test_the_three_launch_files_are_there():
    assert {p.name for p in LAUNCH_FILES} >= EXPECTED_LAUNCH_FILES


@pytest.mark.parametrize('path', LAUNCH_FILES, ids=lambda p: p.name)
def test_nodes_are_console_scripts_under_their_own_names(path):
    scripts, depends = _console_scripts(), _exec_depends()
    nodes = _calls(_launch_description(path), 'Node')
    assert nodes, f'{path.name} starts no node'
    for n in nodes:
        package, executable, name = n.kw('package'), n.kw('executable'), n.kw('name')
        assert isinstance(executable, str), f'{path.name}: executable {executable!r} not constant'
        if package == 'soft_gripper':
            assert executable in scripts, \
                f'{path.name}: {executable!r} is not a console script of setup.py'
            assert name == _node_name(scripts[executable].split(':')[0]), \
                f'{path.name}: node {executable!r} renamed to {name!r}'
            assert not n.kw('remappings'), f'{path.name}: {executable} is remapped off the contract'
        else:
            assert package in depends, f'{path.name}: {package} is not an exec_depend in package.xml'


@pytest.mark.parametrize('path', LAUNCH_FILES, ids=lambda p: p.name)
def test_parameters_are_files_that_exist_and_names_the_node_declares(path):
    scripts = _console_scripts()
    for n in _calls(_launch_description(path), 'Node'):
        if n.kw('package') != 'soft_gripper':
            continue
        exe = n.kw('executable')
        declared = _declared_parameters(exe)
        params = n.kw('parameters') or []
        assert isinstance(params, list), f'{path.name}: {exe} parameters {params!r}'
        for entry in params:
            if isinstance(entry, dict):
                where, names = 'inline', set(entry)
            else:
                file = _path(entry)
                assert file is not None, f'{path.name}: {exe}: parameter entry {entry!r}'
                assert file.is_file(), f'{path.name}: {exe}: {file.relative_to(REPO)} missing'
                data = yaml.safe_load(file.read_text())
                node_name = _node_name(scripts[exe].split(':')[0])
                assert set(data) <= {node_name, '/**'}, \
                    f'{file.relative_to(REPO)}: top keys {sorted(data)} are not {node_name!r}'
                where = str(file.relative_to(REPO))
                names = set().union(*(_flatten(v['ros__parameters']) for v in data.values()))
            unknown = names - declared
            assert not unknown, f'{path.name}: {exe} ({where}) sets undeclared {sorted(unknown)}'


@pytest.mark.parametrize('path', LAUNCH_FILES, ids=lambda p: p.name)
def test_use_sim_time_follows_pacing_on_every_node(path):
    ld = _launch_description(path)
    args = {a.args[0]: a for a in _calls(ld, 'DeclareLaunchArgument')}
    assert args['pacing'].kw('default_value') == 'synchronous'
    assert set(args['pacing'].kw('choices')) == set(PACING)
    expected = Call('NotEqualsSubstitution', (Call('LaunchConfiguration', ('pacing',), {}),
                                              'free_run'), {})
    for n in _calls(ld, 'Node'):
        inline = [e for e in (n.kw('parameters') or []) if isinstance(e, dict)]
        values = [e['use_sim_time'] for e in inline if 'use_sim_time' in e]
        assert values == [expected], \
            f'{path.name}: {n.kw("executable")} use_sim_time {values!r}, not pacing != free_run'


@pytest.mark.parametrize('path', LAUNCH_FILES, ids=lambda p: p.name)
def test_configurations_are_declared_and_named_files_exist(path):
    ld = _launch_description(path)
    declared = {a.args[0] for a in _calls(ld, 'DeclareLaunchArgument')}
    used = {c.args[0] for c in _calls(ld, 'LaunchConfiguration')}
    assert used <= declared, f'{path.name}: undeclared arguments {sorted(used - declared)}'
    for p in _walk(ld):
        if isinstance(p, Call) and p.name == 'PathJoinSubstitution' \
                and p.args[0][0].name == 'FindPackageShare':
            assert _path(p).is_file(), f'{path.name}: {_path(p).relative_to(REPO)} missing'


def test_sim_launch_describes_the_robot_with_soft_gripper_urdf_of_the_scene():
    ld = _launch_description(REPO / 'launch' / 'sim.launch.py')
    (rsp,) = [n for n in _calls(ld, 'Node') if n.kw('package') == 'robot_state_publisher']
    (desc,) = [e['robot_description'] for e in rsp.kw('parameters') if 'robot_description' in e]
    assert desc.name == 'ParameterValue' and desc.kw('value_type') == Unknown('str')
    (command,) = desc.args
    cli, sub, scene = command.args[0]
    prefix, *parts = cli.args[0]
    assert prefix == Call('FindPackagePrefix', ('soft_gripper',), {})
    assert parts[:2] == ['lib', 'soft_gripper'] and parts[2] in _console_scripts()
    assert parts[2] == 'soft-gripper' and sub.strip() == 'urdf'
    assert scene == Call('LaunchConfiguration', ('scene',), {})
    # and that command exists and prints the URDF of a scene
    from soft_gripper.cli import main
    assert main(['urdf', 'table2', '--out', os.devnull]) == 0
    (rviz,) = [n for n in _calls(ld, 'Node') if n.kw('package') == 'rviz2']
    assert rviz.kw('arguments')[0] == '-d' and _path(rviz.kw('arguments')[1]).is_file()


def test_sequence_launch_includes_sim_and_shuts_down_when_the_sequencer_exits():
    ld = _launch_description(REPO / 'launch' / 'sequence.launch.py')
    (include,) = _calls(ld, 'IncludeLaunchDescription')
    assert _path(include.args[0].args[0]) == REPO / 'launch' / 'sim.launch.py'
    (handler,) = _calls(ld, 'OnProcessExit')
    target = handler.kw('target_action')
    assert isinstance(target, Call) and target.kw('executable') == 'grasp_sequencer'
    assert [e.args[0] if e.args else e.kw('event') for e in handler.kw('on_exit')][0].name \
        == 'Shutdown'


def test_hardware_launch_offers_only_drivers_that_are_console_scripts():
    ld = _launch_description(REPO / 'launch' / 'hardware.launch.py')
    args = {a.args[0]: a for a in _calls(ld, 'DeclareLaunchArgument')}
    choices = args['driver'].kw('choices')
    assert args['driver'].kw('default_value') == 'dc_motor_driver' and 'dc_motor_driver' in choices
    assert set(choices) <= set(_console_scripts())
    nodes = {n.kw('executable'): n for n in _calls(ld, 'Node')}
    for driver in choices:     # each started exactly when chosen
        assert nodes[driver].kw('condition') == Call('IfCondition', (Call(
            'EqualsSubstitution', (Call('LaunchConfiguration', ('driver',), {}), driver), {}),), {})
    assert {'pid_controller', 'pose_predictor'} <= set(nodes)


def test_the_evaluator_sees_a_wrong_parameter(tmp_path):
    """The structure checks can fail: an undeclared name and a missing file are caught."""
    bad = tmp_path / 'bad.launch.py'
    bad.write_text((REPO / 'launch' / 'hardware.launch.py').read_text()
                   .replace("{'scene': scene,", "{'scenery': scene,")
                   .replace("'controller.yaml'", "'controler.yaml'"))
    with pytest.raises(AssertionError, match='controler.yaml'):
        test_parameters_are_files_that_exist_and_names_the_node_declares(bad)
    bad.write_text(bad.read_text().replace("'controler.yaml'", "'controller.yaml'"))
    with pytest.raises(AssertionError, match="undeclared \\['scenery'\\]"):
        test_parameters_are_files_that_exist_and_names_the_node_declares(bad)
    bad.write_text(bad.read_text().replace("'use_sim_time': sim_time}", "'use_sim_time': True}", 1))
    with pytest.raises(AssertionError, match='not pacing != free_run'):
        test_use_sim_time_follows_pacing_on_every_node(bad)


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
    sim = _node_name('soft_gripper.nodes.gripper_sim')
    assert "'~/markers'" in (REPO / 'soft_gripper/nodes/gripper_sim.py').read_text()
    assert shown['MarkerArray'] == {f'/{sim}/markers'}
    assert shown['Pose'] == {'/object_pose/simulated', '/object_pose/predicted'}
