"""``python -m soft_gripper.precompile``: build the compiled kernels once, at install.

``make venv`` runs it after ``pip install``, so that no user command
compiles.  Two products, both idempotent:

1. numba's JIT cache (``__pycache__`` beside the kernel modules) for every
   kernel of :mod:`soft_gripper.core.generated.fast_kernels`, each variant with its
   signature from :data:`soft_gripper.core.fast.KERNEL_SIGNATURES`, and for
   the equilibrium Newton of :mod:`soft_gripper.core.generated.fast_equilibrium`
   (one warm solve): the nodes, the Python API and the other integrators
   then load a kernel instead of compiling it.  numba checks the source's
   time stamp itself, so a changed kernel source is recompiled here.
2. the ahead-of-time extension ``soft_gripper/core/_fast_aot`` (numba's
   ``pycc``) with :data:`~soft_gripper.core.fast.AOT_KERNELS` and its stamp
   ``_fast_aot.json`` holding :func:`~soft_gripper.core.fast.kernel_source_hash`:
   ``soft-gripper simulate`` with the default integrator then imports
   neither numba nor a JIT cache (the cold-start figures are in
   docs/startup.md).  It is rebuilt only when the hash differs; a stale one
   is never used (``fast._load_aot`` compares the hash at import).

Without a C compiler the ahead-of-time build fails with a printed reason and
the JIT path (1.) serves every command; exit code 0 either way unless
``--strict``.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import sys
import tempfile
import time
import warnings


def warm_jit(log=print) -> int:
    """Compile (or load from numba's cache) every JIT kernel; the number of kernels."""
    from numba.core.registry import CPUDispatcher

    from .core import fast
    from .core.generated import fast_kernels as fk

    n = 0
    for name in sorted(dir(fk)):
        d = getattr(fk, name)
        if not isinstance(d, CPUDispatcher) or name.startswith("_") or name.endswith("_raw"):
            continue
        if (
            name.startswith(
                (
                    "qdd_",
                    "lu_",
                    "pid_output",
                    "pid_zdot",
                    "pid_partials",
                    "jac_ft_",
                    "min_jerk_ramp",
                    "prescribed_inputs",
                    "joint_friction",
                )
            )
            or name == "pid_torques"
        ):
            continue  # helpers (and the law's copied source): compiled as callees
        d.compile(fast.kernel_signature(name))
        n += 1
    warm_equilibrium()
    log(f"precompile: {n} JIT kernels and the equilibrium Newton and continuation in numba's cache")
    return n


def warm_equilibrium() -> None:
    """Compile (or load) the equilibrium kernels: a grasp (the Newton) and a target beyond
    the fold (the continuation ``eq_follow``, which a grasp alone never calls: without it
    the first grasp map of a checkout compiled it, ~15 s of CPU in each worker)."""
    import math

    from .core.equilibrium import EquilibriumSolver, NoEquilibrium

    s = EquilibriumSolver(fast=True)
    s.solve(math.radians(6.0), math.radians(6.0))
    try:
        s.solve(math.radians(-15.0), math.radians(25.0))  # Table II's motion 7: the fold
    except NoEquilibrium:
        pass


def aot_up_to_date() -> bool:
    """Whether the ahead-of-time module is built and matches the kernel sources."""
    from .core import fast

    try:
        with open(fast.AOT_STAMP) as fh:
            return (
                json.load(fh).get("sha256") == fast.kernel_source_hash() and _aot_file() is not None
            )
    except (OSError, ValueError):
        return False


def _aot_file():
    from .core import fast

    here = os.path.dirname(fast.AOT_STAMP)
    for f in os.listdir(here):
        if f.startswith(fast.AOT_MODULE + ".") and f.endswith((".so", ".pyd")):
            return os.path.join(here, f)
    return None


def build_aot(log=print) -> None:
    """Compile :data:`AOT_KERNELS` into the extension beside ``core/fast.py``."""
    from numba.pycc import CC

    from .core import fast
    from .core.generated import fast_kernels as fk

    digest = fast.kernel_source_hash()
    with tempfile.TemporaryDirectory() as tmp:
        cc = CC(fast.AOT_MODULE)
        cc.output_dir = tmp
        cc.verbose = False
        for name in fast.AOT_KERNELS:
            cc.export(name, fast.kernel_signature(name))(getattr(fk, name).py_func)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # pycc's pending deprecation
            cc.compile()
        built = [f for f in os.listdir(tmp) if f.startswith(fast.AOT_MODULE + ".")]
        if len(built) != 1:
            raise RuntimeError(f"pycc produced {built!r}")
        # the stamp goes last: a half-written module is never taken as fresh
        if os.path.exists(fast.AOT_STAMP):
            os.remove(fast.AOT_STAMP)
        old = _aot_file()
        if old is not None:
            os.remove(old)
        shutil.move(
            os.path.join(tmp, built[0]), os.path.join(os.path.dirname(fast.AOT_STAMP), built[0])
        )
    with open(fast.AOT_STAMP, "w") as fh:
        json.dump({"sha256": digest, "kernels": list(fast.AOT_KERNELS)}, fh, indent=1)
    log(f"precompile: ahead-of-time module {fast.AOT_MODULE} ({', '.join(fast.AOT_KERNELS)})")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--force", action="store_true", help="rebuild the ahead-of-time module")
    ap.add_argument(
        "--strict",
        action="store_true",
        help="exit 1 when the ahead-of-time build fails (default: JIT fallback)",
    )
    a = ap.parse_args(argv)
    from .core import fast

    if not fast.HAVE_NUMBA:
        print(
            "precompile: numba is not installed; the reference (numpy) path serves every command",
            file=sys.stderr,
        )
        return 0
    t0 = time.perf_counter()
    warm_jit()
    if aot_up_to_date() and not a.force:
        print("precompile: the ahead-of-time module is up to date")
    else:
        try:
            build_aot()
        except Exception as e:  # noqa: BLE001 - reported; the JIT path still serves
            print(
                f"precompile: the ahead-of-time build failed ({type(e).__name__}: {e}); "
                f"commands use numba's JIT cache instead",
                file=sys.stderr,
            )
            if a.strict:
                return 1
    print(f"precompile: done in {time.perf_counter() - t0:.1f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
