"""``soft-gripper bench accuracy``: the work–precision benchmark (issue 4).

Registered by :mod:`soft_gripper.cli` through :func:`add_parsers`.  The
benchmark itself lives in ``bench/work_precision.py`` (a script beside the
package, not installed); this command finds it in the source tree.
"""

from __future__ import annotations

import importlib.util
import os
import sys


def _load_bench():
    here = os.path.dirname(os.path.abspath(__file__))
    path = os.path.join(here, "..", "bench", "work_precision.py")
    if not os.path.exists(path):
        raise FileNotFoundError(f"{path}: the benchmark runs from a source checkout")
    spec = importlib.util.spec_from_file_location("work_precision", path)
    mod = importlib.util.module_from_spec(spec)
    sys.modules["work_precision"] = mod  # its dataclasses look their module up
    spec.loader.exec_module(mod)
    return mod


def cmd_accuracy(args) -> int:
    try:
        mod = _load_bench()
    except FileNotFoundError as e:
        print(f"soft-gripper: {e}")
        return 2
    mod.run(args.out, args.quick)
    return 0


def add_parsers(subparsers) -> None:
    """Add ``bench`` with its ``accuracy`` subcommand."""
    bench = subparsers.add_parser("bench", help="benchmarks (accuracy: work-precision)")
    sub = bench.add_subparsers(dest="bench_command", required=True)
    p = sub.add_parser(
        "accuracy", help="work-precision of the integrators -> CSV, PNG, docs/accuracy.md"
    )
    p.add_argument("--out", default="docs", help="output directory (default docs)")
    p.add_argument("--quick", action="store_true", help="fewer settings (a few minutes)")
    p.set_defaults(func=cmd_accuracy)
