"""package.xml lists a run dependency for every third-party module the nodes import.

(The nodes and the other installed executables: setup.py's console scripts.)

A colcon user gets the run dependencies from ``rosdep install``, which reads
only package.xml; a module missing there leaves a node unable to start.
The nodes' imports are read from the source (every ``import``, including the
lazy ones inside functions), following imports of soft_gripper modules, so
the core, io and CLI code a node reaches counts too.  A module either maps to
an ``exec_depend`` rosdep key or is named in package.xml's pip-only comment.
"""

import ast
import os
import re
import sys
import xml.etree.ElementTree as ET

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
PKG = os.path.join(ROOT, "soft_gripper")

#: Python module -> rosdep key, where they differ (ROS packages are their own key).
ROSDEP_KEY = {
    "numpy": "python3-numpy",
    "scipy": "python3-scipy",
    "yaml": "python3-yaml",
    "numba": "python3-numba",
    "matplotlib": "python3-matplotlib",
    "can": "python3-can",
    "serial": "python3-serial",
}


def _module_file(dotted):
    base = os.path.join(ROOT, *dotted.split("."))
    for cand in (base + ".py", os.path.join(base, "__init__.py")):
        if os.path.isfile(cand):
            return cand
    return None


def _imports(path, dotted):
    """(third-party top-level names, soft_gripper modules) imported by one file."""
    tree = ast.parse(open(path, encoding="utf-8").read(), path)
    pkg = dotted if path.endswith("__init__.py") else dotted.rpartition(".")[0]
    third, ours = set(), set()
    for node in ast.walk(tree):
        names = []
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = pkg.split(".")
                base = base[: len(base) - node.level + 1]
                mod = ".".join(base + ([node.module] if node.module else []))
                names = [mod] + [f"{mod}.{a.name}" for a in node.names]
            else:
                names = [node.module] + [f"{node.module}.{a.name}" for a in node.names]
        if (
            isinstance(node, ast.Constant)
            and isinstance(node.value, str)
            and re.fullmatch(r"soft_gripper(\.\w+)+", node.value)
        ):
            names = [node.value]  # importlib.import_module of a plugin by name
        for n in names:
            top = n.split(".")[0]
            if top == "soft_gripper":
                if _module_file(n):
                    ours.add(n)
            elif top not in sys.stdlib_module_names and top != "__future__":
                third.add(top)
    return third, ours


def entry_modules():
    """soft_gripper/nodes/*.py and the modules of setup.py's console scripts."""
    mods = {
        f"soft_gripper.nodes.{f[:-3]}"
        for f in os.listdir(os.path.join(PKG, "nodes"))
        if f.endswith(".py")
    }
    setup_py = open(os.path.join(ROOT, "setup.py"), encoding="utf-8").read()
    mods |= set(re.findall(r"=\s*(soft_gripper[\w.]*):\w+", setup_py))
    return mods


def node_imports():
    """Third-party top-level modules reachable from the nodes and the console scripts."""
    todo = sorted(entry_modules())
    assert "soft_gripper.cli" in todo
    seen, third = set(), set()
    while todo:
        mod = todo.pop()
        if mod in seen:
            continue
        seen.add(mod)
        path = _module_file(mod)
        t, ours = _imports(path, mod)
        third |= t
        todo.extend(ours - seen)
    return third


def package_xml():
    text = open(os.path.join(ROOT, "package.xml"), encoding="utf-8").read()
    root = ET.fromstring(text.split("?>", 2)[-1])
    run = {e.text.strip() for tag in ("exec_depend", "depend") for e in root.iter(tag)}
    pip_only = set()
    for m in re.finditer(r"<!--(.*?)-->", text, re.S):
        if "pip-only (no rosdep key)" in m.group(1):
            mods = re.search(r"Python modules ([\w ,]+?):", m.group(1)).group(1)
            pip_only |= set(re.split(r"\s*,\s*|\s+and\s+", mods.strip()))
    return run, pip_only


def test_run_dependencies_cover_the_nodes_imports():
    run, pip_only = package_xml()
    mods = node_imports()
    assert {"rclpy", "numpy", "sensor_msgs"} <= mods  # the walk does see the nodes
    missing = sorted(m for m in mods if ROSDEP_KEY.get(m, m) not in run and m not in pip_only)
    assert not missing, (
        f"package.xml has no exec_depend (nor a pip-only note) for "
        f"{missing}: rosdep install would leave the nodes unable to start"
    )


#: Run dependencies no soft_gripper module imports itself: what needs them.
INDIRECT = {
    "python3-can": "canopen's CAN bus layer (cia402_driver)",
    "python3-serial": "python-can's SLCAN interface (cia402_driver on a serial adapter)",
}


def test_every_python_rosdep_key_is_used():
    """No python3-* run dependency that no module needs (ROS packages may serve launch
    files; INDIRECT ones are needed by a dependency)."""
    run, _ = package_xml()
    used = {ROSDEP_KEY.get(m, m) for m in node_imports()} | set(INDIRECT)
    unused = sorted(k for k in run - used if k.startswith("python3-"))
    assert not unused, f"package.xml lists Python run dependencies no module needs: {unused}"
