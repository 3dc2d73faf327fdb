"""Sweep throughput: serial vs 2 local processes vs a 2-worker Dask LocalCluster.

    .venv/bin/python bench/sweeps.py [--map-n 100] [--mc-n 200] [--mc-big 1000] [--figures docs/figures]

Measures, in one run (ratios within the run are what to read on a shared machine):

1. the Table I predictor map (``--map-n`` x ``--map-n`` over [-30, 30]^2 deg, one grid row
   per batch) on each backend: points/s and the speed-up over serial;
2. Table II Monte Carlo (``--mc-n`` runs, parameters from the normal of
   docs/sweeps/table2_uncertainty.json: E 5 %, c_n 10 %, object mass 5 %) on each backend;
3. the Dask per-task overhead: the same ``--overhead-n`` cheap points (warm solves in the
   stable region) on a one-worker LocalCluster in batches of 1 and in one batch;
4. ``--mc-big`` Table II runs on 2 local processes (the hold probabilities of
   docs/sweeps.md), and with ``--figures`` the grasp map and the hold figure.

Prints a Markdown table; docs/sweeps.md has the figures of one run.
"""

from __future__ import annotations

import argparse
import dataclasses
import shutil
import sys
import tempfile
import time
from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from soft_gripper.sweep import load_spec, run  # noqa: E402
from soft_gripper.sweep.report import plot, read_table, summarise  # noqa: E402


class Quiet:
    def add(self, n, force=False):
        pass


def ident_json(path: Path) -> Path:
    """The stated uncertainty of docs/sweeps.md (an identification result's schema)."""
    shutil.copy(ROOT / "docs" / "sweeps" / "table2_uncertainty.json", path)
    return path


def spec_file(d: Path, name: str, data: dict) -> Path:
    p = d / f"{name}.yaml"
    p.write_text(yaml.safe_dump(data, sort_keys=False))
    return p


def timed(spec, out, **kw):
    t0 = time.perf_counter()
    run(spec, out, progress=Quiet(), **kw)
    return time.perf_counter() - t0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--map-n", type=int, default=100)
    ap.add_argument("--mc-n", type=int, default=200)
    ap.add_argument("--mc-big", type=int, default=1000)
    ap.add_argument(
        "--overhead-n",
        type=int,
        default=100,
        help="cheap points of the per-task overhead measurement",
    )
    ap.add_argument("--figures", type=Path, default=None)
    a = ap.parse_args(argv)
    from distributed import Client, LocalCluster

    d = Path(tempfile.mkdtemp(prefix="sweep-bench-"))
    ident_json(d / "ident.json")
    grid = {"start": -30.0, "stop": 30.0, "num": a.map_n}
    specs = {
        "map": load_spec(
            spec_file(
                d,
                "table1_map",
                {
                    "scene": "table2",
                    "compute": "predict",
                    "grid": {"theta1_deg": grid, "theta2_deg": grid},
                },
            )
        ),
        "mc": load_spec(
            spec_file(
                d,
                "table2_mc",
                {
                    "scene": "table2",
                    "compute": "simulate",
                    "batch": 4,
                    "samples": {"n": a.mc_n, "seed": 1, "normal": {"from": "ident.json"}},
                },
            )
        ),
    }
    cluster = LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None
    )
    client = Client(cluster)
    lines = [
        "| work | points | serial (points/s) | 2 processes (points/s, x) | "
        "LocalCluster 2 (points/s, x) |",
        "|---|---|---|---|---|",
    ]
    for key, spec in specs.items():
        # warm every backend once on a few points (kernel load / JIT is not throughput)
        warm = dataclasses.replace(spec, points=spec.points[:8], batch=1)
        for kw in ({"workers": 1}, {"workers": 2}, {"client": client}):
            timed(warm, d / f"warm-{key}-{len(kw)}-{id(kw)}", **kw)
        ts = timed(spec, d / f"{key}-serial", workers=1)
        tp = timed(spec, d / f"{key}-procs", workers=2)
        tc = timed(spec, d / f"{key}-dask", client=client)
        n = spec.n_points
        for other in ("procs", "dask"):
            assert (d / f"{key}-{other}" / "results.csv").read_bytes() == (
                d / f"{key}-serial" / "results.csv"
            ).read_bytes()
        lines.append(
            f"| {spec.name} | {n} | {n / ts:.1f} | {n / tp:.1f} ({ts / tp:.2f}x) | "
            f"{n / tc:.1f} ({ts / tc:.2f}x) |"
        )
    client.close()
    cluster.close()
    # Dask per-task overhead: cheap points in the stable region, 1 worker
    cluster = LocalCluster(
        n_workers=1, threads_per_worker=1, processes=True, dashboard_address=None
    )
    client = Client(cluster)
    cheap = {
        "scene": "table2",
        "compute": "predict",
        "grid": {
            "theta1_deg": {"start": 4.0, "stop": 8.0, "num": 10},
            "theta2_deg": {"start": 4.0, "stop": 8.0, "num": max(a.overhead_n // 10, 1)},
        },
    }
    one = load_spec(spec_file(d, "cheap1", {**cheap, "batch": 1}))
    big = load_spec(spec_file(d, "cheapall", {**cheap, "batch": one.n_points}))
    timed(big, d / "cheap-warm", client=client)
    t1 = timed(one, d / "cheap-1", client=client)
    tb = timed(big, d / "cheap-500", client=client)
    ts = timed(big, d / "cheap-serial", workers=1)
    client.close()
    cluster.close()
    n = one.n_points
    lines.append("")
    lines.append(
        f"Dask per-task overhead (1 worker, {n} warm predict points): batch 1 "
        f"{t1:.2f} s, one batch {tb:.2f} s, serial in-process {ts:.2f} s -> "
        f"{(t1 - tb) / (n - 1) * 1e3:.2f} ms per task"
    )
    big_mc = load_spec(
        spec_file(
            d,
            "table2_mc_big",
            {
                "scene": "table2",
                "compute": "simulate",
                "batch": 4,
                "samples": {"n": a.mc_big, "seed": 2, "normal": {"from": "ident.json"}},
            },
        )
    )
    tm = timed(big_mc, d / "mc-big", workers=2)
    s = summarise(big_mc, read_table(d / "mc-big" / "results.csv"))
    lines.append(
        f"{a.mc_big} Table II runs on 2 local processes: {tm:.1f} s ({a.mc_big / tm:.1f} runs/s)"
    )
    lines.append("")
    lines.append("| motion | held | P(hold) | Wilson 95 % | outcomes |")
    lines.append("|---|---|---|---|---|")
    for m in s["motions"]:
        lo, hi = m["wilson95"]
        lines.append(
            f"| {m['motion']} | {m['held']}/{m['points']} | "
            f"{m['hold_probability']:.3f} | {lo:.3f}-{hi:.3f} | {m['outcomes']} |"
        )
    if a.figures:
        a.figures.mkdir(parents=True, exist_ok=True)
        for spec, out, src, dst in (
            (specs["map"], d / "map-serial", "grasp_map.png", "sweep_grasp_map_table1.png"),
            (big_mc, d / "mc-big", "hold_probability.png", "sweep_hold_table2.png"),
        ):
            plot(spec, read_table(out / "results.csv"), out)
            shutil.copy(out / src, a.figures / dst)
        classes = summarise(specs["map"], read_table(d / "map-serial" / "results.csv"))
        lines.append("")
        lines.append(f"map classes: {classes['classes']}")
    print("\n".join(lines))
    shutil.rmtree(d, ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
