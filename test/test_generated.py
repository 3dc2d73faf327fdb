"""The generated code in soft_gripper/core/generated/ is what the generators write now.

Both generators run into a temporary directory (the committed files are not
touched) and their output is compared byte for byte with the committed
files; then the hash stamped into the kernels means something, and the
check at kernel load (:func:`soft_gripper.core.fast.check_kernels_stamp`)
is exercised with a wrong stamp.  Regenerating ``dynamics.py`` runs sympy
for about two minutes.
"""

import filecmp
import os
import subprocess
import sys

import pytest
import sympy  # noqa: F401  (a test dependency: the generator needs it)

from soft_gripper.core import fast

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
GENERATED = os.path.join(ROOT, "soft_gripper", "core", "generated")


def _run(tool, *args):
    subprocess.run(
        [sys.executable, os.path.join(ROOT, "tools", tool), *args],
        check=True,
        cwd=ROOT,
        timeout=1800,
        capture_output=True,
    )


def test_fast_kernels_and_equilibrium_are_what_the_generator_writes(tmp_path):
    """The kernels (with the PID law copied from core/pid.py) and the compiled equilibrium
    (with the fingertip law copied from core/fingertip.py) are current."""
    _run(
        "gen_fast_kernels.py",
        str(tmp_path / "fast_kernels.py"),
        os.path.join(GENERATED, "dynamics.py"),
        str(tmp_path / "fast_equilibrium.py"),
    )
    for name in ("fast_kernels.py", "fast_equilibrium.py"):
        assert filecmp.cmp(tmp_path / name, os.path.join(GENERATED, name), shallow=False), (
            f"core/generated/{name} is stale: run tools/gen_fast_kernels.py"
        )


def test_a_changed_law_makes_the_generated_code_stale(tmp_path, monkeypatch):
    """The comparison can fail: the kernels generated from an edited PID law differ."""
    from script_module import load_script

    gen = load_script("tools/gen_fast_kernels.py")
    from soft_gripper.core import pid

    def pid_output(kp, kd, ki, u_max, error, rate, integral):
        return 0.0, 0.0

    monkeypatch.setattr(pid, "COMPILED_LAW", (pid_output,) + pid.COMPILED_LAW[1:])
    gen.main(str(tmp_path / "k.py"), os.path.join(GENERATED, "dynamics.py"), str(tmp_path / "e.py"))
    assert not filecmp.cmp(
        tmp_path / "k.py", os.path.join(GENERATED, "fast_kernels.py"), shallow=False
    )
    assert filecmp.cmp(
        tmp_path / "e.py", os.path.join(GENERATED, "fast_equilibrium.py"), shallow=False
    )


def test_kernels_stamp_the_committed_dynamics():
    from soft_gripper.core.generated import fast_kernels

    assert fast_kernels._GENERATED_SHA256 == fast.generated_digest()
    fast.check_kernels_stamp(fast_kernels._GENERATED_SHA256)
    with pytest.raises(RuntimeError, match="gen_fast_kernels.py"):
        fast.check_kernels_stamp("0" * 64)


def test_dynamics_is_what_the_generator_writes(tmp_path):
    out = tmp_path / "dynamics.py"
    _run("gen_dynamics.py", str(out))
    assert filecmp.cmp(out, os.path.join(GENERATED, "dynamics.py"), shallow=False), (
        "core/generated/dynamics.py is stale: run tools/gen_dynamics.py, then tools/gen_fast_kernels.py"
    )


def test_the_folder_docstring_lists_every_generated_file():
    """generated/__init__.py names each machine-written file (it once omitted one)."""
    import soft_gripper.core.generated as gen

    files = sorted(f for f in os.listdir(GENERATED) if f.endswith(".py") and f != "__init__.py")
    assert files and not [f for f in files if f"``{f}``" not in gen.__doc__], files
