"""Read ``launch/*.launch.py`` without the ``launch`` package (for the launch tests).

:func:`launch_description` evaluates what ``generate_launch_description()``
returns as far as it is constant: strings, lists, dicts, and every call as a
:class:`Call` record (name, evaluated arguments), so ``Node(...)``,
``DeclareLaunchArgument(...)``, ``PathJoinSubstitution([FindPackageShare(
'soft_gripper'), ...])`` can be inspected; :func:`resolve` performs the few
substitutions the launch files use, for given argument values. A call of
the shared helpers (``common.<function>(...)``, ``launch/soft_gripper_launch.py``)
is evaluated through the helper's own source, its arguments bound, so what it
returns is inspected as if written in the launch file. Plus the
package facts the files are checked against (console scripts, exec_depends,
node names, declared parameters).
"""

from __future__ import annotations

import ast
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

REPO = Path(__file__).resolve().parent.parent
#: the helper module the launch files import as ``common``
HELPERS = REPO / 'launch' / 'soft_gripper_launch.py'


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
        out = []
        for e in node.elts:
            if isinstance(e, ast.Starred):
                out += _evaluate(e.value, env)
            else:
                out.append(_evaluate(e, env))
        return out
    if isinstance(node, ast.Dict):
        return {_evaluate(k, env): _evaluate(v, env) for k, v in zip(node.keys, node.values)}
    if isinstance(node, ast.Name):
        value = env.get(node.id, Unknown(node.id))
        return Unknown(node.id) if isinstance(value, ast.FunctionDef) else value
    if isinstance(node, ast.BinOp) and isinstance(node.op, ast.Add):
        a, b = _evaluate(node.left, env), _evaluate(node.right, env)
        if type(a) is type(b) and isinstance(a, (str, list)):
            return a + b
        return Unknown(ast.unparse(node))
    if _is_helper(node):  # common.SHARE, common.PACING
        value = _helpers()[0].get(node.attr, Unknown(ast.unparse(node)))
        return Unknown(node.attr) if isinstance(value, ast.FunctionDef) else value
    if isinstance(node, ast.Call):
        func = node.func
        if isinstance(func, ast.Attribute) and func.attr == 'items' and not node.args:
            return _evaluate(func.value, env)  # {...}.items() of launch_arguments
        args = tuple(_evaluate(a, env) for a in node.args)
        kwargs = {k.arg: _evaluate(k.value, env) for k in node.keywords}
        if _is_helper(func) and func.attr in _helpers()[1]:
            return _inline(_helpers()[1][func.attr], args, kwargs)
        if isinstance(func, ast.Name) and isinstance(env.get(func.id), ast.FunctionDef):
            return _inline(env[func.id], args, kwargs)  # a helper calling a helper
        name = func.id if isinstance(func, ast.Name) else getattr(func, 'attr', '?')
        return Call(name, args, kwargs)
    return Unknown(ast.unparse(node))


def _is_helper(node) -> bool:
    return (
        isinstance(node, ast.Attribute)
        and isinstance(node.value, ast.Name)
        and node.value.id == 'common'
    )


def _assign(stmt, env: dict) -> None:
    """``name = ...`` and ``a, b = ...`` into ``env``."""
    if not (isinstance(stmt, ast.Assign) and len(stmt.targets) == 1):
        return
    target, value = stmt.targets[0], _evaluate(stmt.value, env)
    if isinstance(target, ast.Name):
        env[target.id] = value
    elif (
        isinstance(target, ast.Tuple) and isinstance(value, list) and len(value) == len(target.elts)
    ):
        for t, v in zip(target.elts, value):
            if isinstance(t, ast.Name):
                env[t.id] = v


_HELPER_CACHE: dict = {}


def _helpers():
    """``(module-level names, {function: FunctionDef})`` of :data:`HELPERS`."""
    if not _HELPER_CACHE:
        tree = ast.parse(HELPERS.read_text(), filename=str(HELPERS))
        env: dict = {}
        for stmt in tree.body:
            _assign(stmt, env)
        functions = {s.name: s for s in tree.body if isinstance(s, ast.FunctionDef)}
        env.update(functions)
        _HELPER_CACHE['v'] = (env, functions)
    return _HELPER_CACHE['v']


def _inline(fn: ast.FunctionDef, args: tuple, kwargs: dict) -> Any:
    """What helper ``fn`` returns for these arguments (assignments, then ``return``)."""
    params = [a.arg for a in fn.args.args]
    defaults = dict(zip(params[len(params) - len(fn.args.defaults) :], fn.args.defaults))
    env = dict(_helpers()[0])
    for name, value in zip(params, args):
        env[name] = value
    for name in params[len(args) :]:
        env[name] = kwargs[name] if name in kwargs else _evaluate(defaults[name], env)
    for stmt in fn.body:
        _assign(stmt, env)
        if isinstance(stmt, ast.Return):
            return _evaluate(stmt.value, env)
    raise AssertionError(f'{HELPERS.name}: {fn.name} returns nothing')


def launch_description(path: Path) -> Call:
    """The ``LaunchDescription`` that ``generate_launch_description()`` returns."""
    tree = ast.parse(path.read_text(), filename=str(path))
    env: dict = {}
    for stmt in tree.body:
        _assign(stmt, env)
    (gen,) = [
        s
        for s in tree.body
        if isinstance(s, ast.FunctionDef) and s.name == 'generate_launch_description'
    ]
    for stmt in gen.body:
        _assign(stmt, env)
        if isinstance(stmt, ast.Return):
            ld = _evaluate(stmt.value, env)
            assert isinstance(ld, Call) and ld.name == 'LaunchDescription', path.name
            return ld
    raise AssertionError(f'{path.name}: generate_launch_description returns nothing')


def walk(value):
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
        yield from walk(c)


def calls(value, name):
    """The calls named ``name`` in ``value``, each once (an action referenced twice,
    e.g. the sequencer and the exit handler's ``target_action``, is one action)."""
    seen, out = set(), []
    for v in walk(value):
        if isinstance(v, Call) and v.name == name and id(v) not in seen:
            seen.add(id(v))
            out.append(v)
    return out


def share_path(value) -> Path | None:
    """The checkout's file of ``PathJoinSubstitution([FindPackageShare('soft_gripper'), ...])``.

    ``share/soft_gripper`` mirrors the checkout's ``config``, ``launch``, ``urdf``
    and ``rviz`` (setup.py's data_files; ``make colcon-check`` checks it), so
    the file a launch would open is the checkout's one.
    """
    if not (isinstance(value, Call) and value.name == 'PathJoinSubstitution'):
        return None
    head, *parts = value.args[0]
    assert (
        isinstance(head, Call)
        and head.name == 'FindPackageShare'
        and head.args == ('soft_gripper',)
    ), f'unexpected path root {head!r}'
    assert all(isinstance(p, str) for p in parts), f'non-constant path {value!r}'
    return REPO.joinpath(*parts)


# ------------------------------------------------------------ the package's facts
def console_scripts() -> dict:
    """``{script: 'module:function'}`` from setup.py's entry points."""
    tree = ast.parse((REPO / 'setup.py').read_text())
    for kw in (n for n in ast.walk(tree) if isinstance(n, ast.keyword)):
        if kw.arg == 'entry_points':
            scripts = ast.literal_eval(kw.value)['console_scripts']
            return dict((s.strip() for s in line.split('=', 1)) for line in scripts)
    raise AssertionError('setup.py has no entry_points')


def exec_depends() -> set:
    root = ET.parse(REPO / 'package.xml').getroot()
    return {e.text.strip() for e in root.iter('exec_depend')}


def node_name(module: str) -> str:
    """The name a node module's class passes to ``super().__init__`` (its first argument)."""
    tree = ast.parse(Path(REPO, *module.split('.')).with_suffix('.py').read_text())
    for call in (n for n in ast.walk(tree) if isinstance(n, ast.Call)):
        f = call.func
        if (
            isinstance(f, ast.Attribute)
            and f.attr == '__init__'
            and isinstance(f.value, ast.Call)
            and getattr(f.value.func, 'id', '') == 'super'
            and call.args
            and isinstance(call.args[0], ast.Constant)
        ):
            return call.args[0].value
    raise AssertionError(f'{module}: no super().__init__(<node name>, ...)')


def declared_parameters(executable: str) -> set:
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
            s for j in node_support.DEFAULT_JOINT_NAMES for s in pc._joint_specs(j)
        )
    elif executable == 'pose_predictor':
        from soft_gripper.nodes.pose_predictor import SPECS as specs
    elif executable == 'grasp_sequencer':
        from soft_gripper.nodes.grasp_sequencer import SPECS as specs
    elif executable == 'cia402_driver':
        from soft_gripper.nodes.cia402_driver import SPECS as specs
    elif executable == 'object_joint_states':
        from soft_gripper.nodes.object_joint_states import SPECS as specs
    elif executable == 'bag_recorder':
        tree = ast.parse((REPO / 'soft_gripper/nodes/bag_recorder.py').read_text())
        return names | {
            c.args[0].value
            for c in ast.walk(tree)
            if isinstance(c, ast.Call) and getattr(c.func, 'attr', '') == 'declare_parameter'
        }
    else:
        raise AssertionError(f'{executable}: add its parameter table to declared_parameters')
    return names | {s.name for s in specs}


def flatten(d: dict, prefix: str = '') -> set:
    """Dotted parameter names of a ``ros__parameters`` mapping."""
    out = set()
    for k, v in d.items():
        if isinstance(v, dict):
            out |= flatten(v, f'{prefix}{k}.')
        else:
            out.add(prefix + k)
    return out


# ------------------------------------------------------------ what a launch would run
def resolve(value, args: dict) -> str:
    """Perform the substitutions the launch files use, for launch arguments ``args``."""
    if isinstance(value, str):
        return value
    if isinstance(value, list):  # a list of substitutions concatenates
        return ''.join(resolve(v, args) for v in value)
    if isinstance(value, Call):
        if value.name == 'LaunchConfiguration':
            return args[value.args[0]]
        if value.name in ('EqualsSubstitution', 'NotEqualsSubstitution'):
            same = resolve(value.args[0], args) == resolve(value.args[1], args)
            return str(same == (value.name == 'EqualsSubstitution')).lower()
        if value.name == 'ParameterValue':
            return resolve(value.args[0], args)
        if value.name == 'IfElseSubstitution':
            cond, yes, no = value.args
            return resolve(yes if resolve(cond, args).lower() in ('true', '1') else no, args)
        if value.name == 'PathJoinSubstitution' and share_path(value) is not None:
            return str(share_path(value))
    raise AssertionError(f'cannot resolve {value!r} without launch')


def defaults(ld: Call, given: dict | None = None) -> dict:
    """The launch configurations of ``ld`` for the arguments ``given``.

    The ``DeclareLaunchArgument`` defaults, ``given`` on top, then the
    launch description's own ``SetLaunchConfiguration``s in their order.
    """
    out = {a.args[0]: a.kw('default_value') for a in calls(ld, 'DeclareLaunchArgument')}
    out.update(given or {})
    for s in calls(ld, 'SetLaunchConfiguration'):
        out[s.args[0]] = resolve(s.args[1], out)
    return out


def set_by_checks() -> set:
    """Launch configurations that the helpers' start-up check sets (an ``OpaqueFunction``)."""
    tree = ast.parse(HELPERS.read_text())
    return {
        c.args[0].value
        for c in ast.walk(tree)
        if isinstance(c, ast.Call)
        and getattr(c.func, 'id', '') == 'SetLaunchConfiguration'
        and isinstance(c.args[0], ast.Constant)
    }


def node_command(node: Call, args: dict):
    """``(executable, ros_args)`` as ``launch_ros`` would start this package's ``node``.

    ``None`` for a node of another package or one whose condition is false.
    """
    if node.kw('package') != 'soft_gripper':
        return None
    cond = node.kw('condition')
    if cond is not None:
        assert cond.name == 'IfCondition', cond
        if resolve(cond.args[0], args).lower() not in ('true', '1'):
            return None
    argv = ['--ros-args', '-r', f'__node:={node.kw("name")}']
    for entry in node.kw('parameters') or []:
        if not isinstance(entry, dict):
            argv += ['--params-file', resolve(entry, args)]
            continue
        for key, value in entry.items():
            text = resolve(value, args)
            if (
                isinstance(value, Call)
                and value.name == 'ParameterValue'
                and value.kw('value_type') == Unknown('float')
            ):
                text = repr(float(text))
            argv += ['-p', f'{key}:={text}']
    return node.kw('executable'), argv
