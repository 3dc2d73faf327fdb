"""Where a sweep's CPU goes: a grasp map by class of point, a Monte Carlo run by part.

    .venv/bin/python bench/sweep_classes.py [--n 200] [--mc 40]

Runs the ``--n`` x ``--n`` Table I map over [-30, 30]^2 deg the way a sweep's worker does
(``run_batch`` row by row, then the rows' CSV text) and times, with ``time.process_time``,
each point's solve (``EquilibriumSolver.solve_own``) and inside it the compiled calls: the
Newton at the symmetric grasp the continuation starts from, the continuation
(``eq_follow``) and, where the branch ends first, the Newton from the initial pose. What is left of a
point's solves is Python (validity, classification, diagnosis, result objects). Prints,
per class, the points, the CPU per point of each part, the Newton iterations per point
and the class's share of the map's CPU. The timers add ~1 us a call: read the parts
against each other, and the bench's total (bench/sweeps.py) for the absolute figure.

With ``--mc N`` also N Table II Monte Carlo runs (bench/sweeps.py's normal uncertainty, a
worker's 4-run batches): the CPU per run of the scene's building, the compiled Rodas4
segments, the sample rows of each segment (``sample_block``), the per-motion summaries
and the rest of ``simulate`` and the row.
"""

from __future__ import annotations

import argparse
import collections
import math
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "bench"))

from sweeps import table1_map  # noqa: E402

from soft_gripper.core import equilibrium as eqm  # noqa: E402
from soft_gripper.sweep import evaluate as ev  # noqa: E402

PARTS = ("solve", "newton", "newton_symmetric", "continuation")


def monte_carlo(n: int) -> None:
    """Print the CPU per Table II run of each part of a Monte Carlo point."""
    from sweeps import ident_json, spec_file

    from soft_gripper.core import results, simulation, steppers
    from soft_gripper.sweep import load_spec

    d = Path(tempfile.mkdtemp(prefix="sweep-classes-mc-"))
    ident_json(d / "ident.json")
    data = {"scene": "table2", "compute": "simulate", "batch": 4}
    data["samples"] = {"n": n + 2, "seed": 1, "normal": {"from": "ident.json"}}
    spec = load_spec(spec_file(d, "mc", data))
    payload = spec.payload()
    ev.batch_text(payload, [0, 1], spec.points[:2])  # the kernels loaded before timing
    cpu = collections.Counter()
    clk = time.process_time

    def timed(owner, name, part):
        fn = getattr(owner, name)

        def wrapper(*args, **kw):
            t = clk()
            try:
                return fn(*args, **kw)
            finally:
                cpu[part] += clk() - t

        setattr(owner, name, wrapper)

    timed(ev, "build_scene", "scene")
    timed(simulation, "simulate", "simulate")
    timed(steppers, "sample_block", "sample rows")
    timed(results, "summarise_motions", "summaries")
    init = steppers.Rodas4Segments.__init__

    def init_timed(self, *args):
        init(self, *args)
        kernel = self.kernel

        def k(*kargs):
            t = clk()
            try:
                return kernel(*kargs)
            finally:
                cpu["rodas4 kernel"] += clk() - t

        self.kernel = k

    steppers.Rodas4Segments.__init__ = init_timed
    ids = list(range(2, n + 2))
    t0 = clk()
    for k in range(0, n, 4):
        ev.batch_text(payload, ids[k : k + 4], spec.points[ids[k : k + 4]])
    total = clk() - t0
    rest = total - cpu["scene"] - cpu["simulate"]
    inner = cpu["simulate"] - cpu["rodas4 kernel"] - cpu["sample rows"] - cpu["summaries"]
    print()
    print(
        f"{n} Table II Monte Carlo runs, serial: {total / n * 1e3:.1f} ms CPU a run; "
        f"load {os.getloadavg()[0]:.1f}"
    )
    print()
    print("| part | ms a run | share |")
    print("|---|---|---|")
    for part, x in (
        ("rodas4 kernel (compiled)", cpu["rodas4 kernel"]),
        ("sample rows (sample_block)", cpu["sample rows"]),
        ("per-motion summaries", cpu["summaries"]),
        ("the rest of simulate", inner),
        ("the scene (build_scene)", cpu["scene"]),
        ("the row and its text", rest),
    ):
        print(f"| {part} | {x / n * 1e3:.2f} | {x / total * 100:.0f} % |")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--n", type=int, default=200)
    ap.add_argument("--mc", type=int, default=0, help="also this many Table II runs")
    a = ap.parse_args(argv)
    n = a.n
    spec = table1_map(Path(tempfile.mkdtemp(prefix="sweep-classes-")), "classes", n)
    payload = spec.payload()
    pts = np.asarray(spec.points, float)
    # the kernels loaded before timing (a grasp, a continuation)
    ev.run_batch(payload, [0, 1], np.array([[6.0, 6.0], [-15.0, 25.0]]))
    clk = time.process_time
    target = [None]
    cpu = collections.defaultdict(lambda: collections.defaultdict(float))
    its = collections.defaultdict(lambda: collections.defaultdict(int))

    def timed(fn, part):
        def wrapper(self, *args):
            t = clk()
            out = fn(self, *args)
            key = part
            if part == "newton" and tuple(args[:2]) != target[0]:
                key = "newton_symmetric"
            cpu[target[0]][key] += clk() - t
            its[target[0]][key] += out[2] if part == "newton" else out[4]
            return out

        return wrapper

    solve = eqm.EquilibriumSolver.solve_own

    def timed_solve(self, th1, th2):
        target[0] = (th1, th2)
        t = clk()
        try:
            return solve(self, th1, th2)
        finally:
            cpu[(th1, th2)]["solve"] += clk() - t

    eqm.EquilibriumSolver.solve_own = timed_solve
    eqm.CompiledNewton.newton = timed(eqm.CompiledNewton.newton, "newton")
    eqm.CompiledNewton.follow = timed(eqm.CompiledNewton.follow, "continuation")
    rows = []
    t0 = clk()
    cols = ev.columns(payload)
    for b in range(n):
        batch = ev.run_batch(payload, list(range(b * n, (b + 1) * n)), pts[b * n : (b + 1) * n])
        ev.rows_text(cols, batch)
        rows += batch
    total = clk() - t0
    by = collections.defaultdict(lambda: collections.defaultdict(float))
    count = collections.Counter()
    for r, v in zip(rows, pts):
        k = (math.radians(v[0]), math.radians(v[1]))
        c = r["class"]
        count[c] += 1
        for part, x in cpu[k].items():
            by[c][part] += x
        for part, x in its[k].items():
            by[c]["it_" + part] += x
    solves = sum(by[c]["solve"] for c in by)
    print(
        f"{n} x {n} Table I map, serial: {total / n / n * 1e6:.1f} us CPU a point "
        f"({solves / n / n * 1e6:.1f} in the solves, the rest rows and their text); "
        f"load {os.getloadavg()[0]:.1f}"
    )
    print()
    print(
        "| class | points | solve (us/pt) | Newton from the initial pose | symmetric Newton "
        "| continuation | Python | Newton it/pt (initial pose, symmetric, continuation) "
        "| share of CPU |"
    )
    print("|---|---|---|---|---|---|---|---|---|")
    for c in sorted(count, key=lambda c: -by[c]["solve"]):
        m = count[c]
        us = {p: by[c][p] / m * 1e6 for p in PARTS}
        py = us["solve"] - us["newton"] - us["newton_symmetric"] - us["continuation"]
        it = [by[c]["it_" + p] / m for p in PARTS[1:]]
        print(
            f"| {c} | {m} | {us['solve']:.0f} | {us['newton']:.0f} | "
            f"{us['newton_symmetric']:.0f} | {us['continuation']:.0f} | {py:.0f} | "
            f"{it[0]:.1f}, {it[1]:.1f}, {it[2]:.1f} | {by[c]['solve'] / total * 100:.0f} % |"
        )
    if a.mc:
        monte_carlo(a.mc)
    return 0


if __name__ == "__main__":
    sys.exit(main())
