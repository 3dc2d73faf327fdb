"""The cold path: what a fresh command imports, and the ahead-of-time kernels.

``make venv`` builds the ahead-of-time module (``python -m soft_gripper.precompile``);
under CI (test/deps.py) its absence fails these tests instead of skipping them.
No timings are asserted here (docs/startup.md has them, from bench/startup.py).
"""

import json
import os
import subprocess
import sys

import numpy as np
import pytest
from deps import install_hint, missing

from soft_gripper.core import fast
from soft_gripper.core.dynamics import Inputs
from soft_gripper.core.simulation import build_system
from soft_gripper.io.scene_files import load_scene


def _aot_or_skip():
    k = fast.kernels()
    if k.aot is None:
        missing(
            "the ahead-of-time kernels are not built",
            "make venv runs python -m soft_gripper.precompile",
        )
    return k


def _modules_after(args):
    """The heavy modules a fresh process has imported after running the CLI with ``args``."""
    code = (
        "import sys, json\nfrom soft_gripper.cli import main\n"
        "try:\n    main(%r)\nexcept SystemExit:\n    pass\n"
        "print(json.dumps([m for m in ('numba', 'scipy', 'scipy.integrate', 'rclpy', "
        "'matplotlib') if m in sys.modules]))" % (args,)
    )
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stderr
    return json.loads(p.stdout.strip().splitlines()[-1])


@pytest.mark.parametrize(
    "args, allowed",
    [
        (["--help"], []),
        (["predict", "--angles-deg", "6", "6"], []),
        (["simulate", "table2"], ["scipy"]),  # scipy's top level only if numpy pulls it
        # radau: scipy's OdeSolver around the ahead-of-time step kernel, no numba
        (
            [
                "simulate",
                os.path.join(
                    os.path.dirname(__file__), "..", "config", "scenes", "hard", "kp_x10.yaml"
                ),
            ],
            ["scipy", "scipy.integrate"],
        ),
    ],
)
def test_a_command_imports_only_what_it_uses(args, allowed):
    if args[0] == "simulate":
        _aot_or_skip()
    loaded = _modules_after(args)
    assert set(loaded) <= set(allowed), f"{' '.join(args)} imported {loaded}"


def test_aot_kernel_is_the_jit_kernel():
    """The same Rodas4 segment through the ahead-of-time and the JIT kernel: equal to rounding."""
    k = _aot_or_skip()
    scene = load_scene("table2")
    system = build_system(scene)
    fp = fast.FastPinch(system)
    inp = Inputs(theta_d=np.asarray(scene.motions[0].theta_d, float))
    U, G = fp.vectors(0.0, inp)
    y0 = system.state_from_full(scene.initial_q())
    ts = np.arange(1, 201) * 1e-3
    V = np.array([scene.gripper.delta_c, scene.gripper.a])
    Q = fast.ramp_vector(system, 0.0, inp)
    args = (0.0, 0.2, y0, fp.P, U, G, Q, 1e-6, 1e-9, 1e-5, ts, 10**6, V)
    aot = k.aot.rodas4s_dt_dyn(*args)
    jit = k.jit().rodas4s_dt_dyn(*args)
    assert aot[6] == jit[6] == 0  # status
    assert np.array_equal(aot[4], jit[4])  # counters: the same steps
    np.testing.assert_allclose(aot[0], jit[0], rtol=0, atol=1e-13)
    np.testing.assert_allclose(aot[2][: aot[3]], jit[2][: jit[3]], rtol=0, atol=1e-13)


def test_a_stale_aot_module_is_not_used(tmp_path, monkeypatch):
    _aot_or_skip()
    stamp = tmp_path / "stamp.json"
    stamp.write_text(json.dumps({"sha256": "0" * 64}))
    monkeypatch.setattr(fast, "AOT_STAMP", str(stamp))
    assert fast._load_aot() is None
    stamp.write_text(json.dumps({"sha256": fast.kernel_source_hash()}))
    assert fast._load_aot() is not None


def test_simulate_json_reports_startup_and_integration_apart():
    exe = os.path.join(os.path.dirname(sys.executable), "soft-gripper")
    p = subprocess.run(
        [exe, "simulate", "table2", "--json"], capture_output=True, text=True, timeout=300
    )
    assert p.returncode == 0, p.stderr
    d = json.loads(p.stdout)
    t = d["timing"]
    assert set(t) == {"startup_s", "kernel_load_s", "integration_wall_s", "process_s"}
    assert t["integration_wall_s"] == d["wall_time_s"]
    if t["startup_s"] is not None:  # /proc present (Linux)
        assert 0 < t["startup_s"] < t["process_s"]
        # the integration and the kernel load happen inside the process's life
        assert t["integration_wall_s"] + t["kernel_load_s"] < t["process_s"] + 0.02


def test_no_kernel_compiles_after_precompile():
    """The nodes' and the other integrators' kernels load from numba's cache, never compile.

    ``make venv`` ran ``python -m soft_gripper.precompile``; a fresh process that
    steps the simulated hardware (compiled ROS2), asks for the analytic Jacobian
    and solves an equilibrium with the compiled Newton, and a target beyond the fold with
    the compiled continuation (what a grasp map's first failing point calls), must save
    nothing to the cache.
    """
    if not fast.HAVE_NUMBA:
        missing("numba is not installed", install_hint("numba"))
    code = (
        "import math\n"
        "from soft_gripper.io.scene_files import load_scene\n"
        "from soft_gripper.core.hardware import SimulatedGripper\n"
        "from soft_gripper.core.equilibrium import EquilibriumSolver\n"
        "from soft_gripper.core.simulation import build_system\n"
        "from soft_gripper.core.dynamics import Inputs\n"
        "sc = load_scene('table2')\n"
        "g = SimulatedGripper(sc)\n"
        "g.advance([0.05, 0.05], 1e-3)\n"
        "s = build_system(sc)\n"
        "s.jacobian(0.0, s.state_from_full(sc.initial_q()), Inputs())\n"
        "EquilibriumSolver(fast=True).solve(math.radians(6), math.radians(6))\n"
        "from soft_gripper.core.equilibrium import NoEquilibrium\n"
        "try:\n"
        "    EquilibriumSolver(fast=True).solve(math.radians(-15), math.radians(25))\n"
        "except NoEquilibrium:\n"
        "    pass\n"
    )
    env = dict(os.environ, NUMBA_DEBUG_CACHE="1")
    p = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=600, env=env
    )
    assert p.returncode == 0, p.stderr
    saved = [ln for ln in (p.stdout + p.stderr).splitlines() if "data saved" in ln]
    assert not saved, (
        "compiled in a user command (run python -m soft_gripper.precompile):\n"
        + "\n".join(saved[:5])
    )
