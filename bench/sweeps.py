"""Sweep throughput: serial vs 2 local processes vs a 2-worker Dask LocalCluster.

    .venv/bin/python bench/sweeps.py [--map-n 100] [--mc-n 200] [--mc-big 1000] [--map-big 0]
        [--repeats 3] [--figures docs/figures]

Measures, in one run (ratios within the run are what to read on a shared machine):

1. the Table I predictor map (``--map-n`` x ``--map-n`` over [-30, 30]^2 deg, one grid row
   per batch) on each backend: points/s and the speed-up over serial;
2. Table II Monte Carlo (``--mc-n`` runs, parameters from the normal of
   docs/sweeps/table2_uncertainty.json: E 5 %, c_n 10 %, object mass 5 %) on each backend;

   both ``--repeats`` times, interleaved (serial, 2 processes, a fresh 2-worker
   LocalCluster, then the control, in each repetition): the speed-ups are the medians of
   the repetitions' own ratios, so that the machine's drift between minutes (±20 % on a
   shared 2-vCPU host) does not enter them; the **control** is the same serial sweep in
   two independent processes at once against one alone (``2 t_alone / t_pair``), what
   two workers with no communication at all reach on this machine at that minute. Every
   route times a sweep after one untimed run of the same sweep (the steady state);
3. the Dask per-task overhead: the same ``--overhead-n`` cheap points (warm solves in the
   stable region) on a one-worker LocalCluster in batches of 1 and in one batch;
4. ``--mc-big`` Table II runs on 2 local processes (the hold probabilities of
   docs/sweeps.md), and with ``--figures`` the grasp map and the hold figure.

5. with ``--map-big N`` an N x N Table I map on 2 local processes, and what that makes of the
   1000 x 1000 map.

Wall and CPU time of each (this process, the reaped process-pool children, the Dask workers'
``process_time``) and the load average: on a loaded machine the CPU-based speed-up is the
figure to read.  Prints a Markdown table; docs/sweeps.md has the figures of one run.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import resource
import shutil
import sys
import tempfile
import time
from pathlib import Path
from statistics import median

import yaml

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from soft_gripper.sweep import load_spec, run  # noqa: E402
from soft_gripper.sweep.report import plot, read_table, summarise  # noqa: E402
from soft_gripper.sweep.run import dask_client  # noqa: E402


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


def table1_map(d: Path, name: str, n: int):
    """The Table I predictor map over [-30, 30]^2 deg, n x n."""
    grid = {"start": -30.0, "stop": 30.0, "num": n}
    data = {
        "scene": "table2",
        "compute": "predict",
        "grid": {"theta1_deg": grid, "theta2_deg": grid},
    }
    return load_spec(spec_file(d, name, data))


def warm_spec(spec, n: int = 32):
    """``n`` points spread over ``spec`` in batches of one: a warm-up that loads every kernel
    the sweep calls (a map's first points have no contact and load none: the first timed
    run then paid ~1 s of numba cache loading a process)."""
    idx = sorted({round(i * (spec.n_points - 1) / max(n - 1, 1)) for i in range(n)})
    return dataclasses.replace(spec, points=spec.points[idx], batch=1)


def _child(spec_path: str, out: str, barrier: str) -> int:
    """``--child``: warm, say ready, wait for go, run ``spec`` serially, print its wall."""
    spec = load_spec(Path(spec_path))
    warm = warm_spec(spec)
    run(warm, Path(out) / "warm", workers=1, progress=Quiet())
    b = Path(barrier)
    (b / f"ready-{os.getpid()}").touch()
    t_end = time.monotonic() + 120.0
    while not (b / "go").exists():
        if time.monotonic() > t_end:
            raise SystemExit("control child: no go within 120 s")
        time.sleep(0.005)
    t0 = time.perf_counter()
    run(spec, Path(out) / "run", workers=1, progress=Quiet())
    print(f"{time.perf_counter() - t0:.6f}")
    return 0


def control(spec_path: Path, d: Path, n: int) -> list:
    """Walls of ``n`` independent serial sweeps of ``spec_path`` started at once (each in a
    process of its own, warmed first, released together)."""
    import subprocess

    barrier = Path(tempfile.mkdtemp(dir=d, prefix="barrier-"))
    procs = [
        subprocess.Popen(
            [
                sys.executable,
                str(Path(__file__).resolve()),
                "--child",
                str(spec_path),
                str(Path(tempfile.mkdtemp(dir=d, prefix="child-"))),
                str(barrier),
            ],
            stdout=subprocess.PIPE,
            text=True,
        )
        for _ in range(n)
    ]
    t_end = time.monotonic() + 120.0
    while len(list(barrier.glob("ready-*"))) < n:
        if time.monotonic() > t_end or any(p.poll() is not None for p in procs):
            for p in procs:
                p.kill()
            raise SystemExit("control: a child did not get ready")
        time.sleep(0.01)
    (barrier / "go").touch()
    walls = []
    for p in procs:
        out, _ = p.communicate(timeout=600)
        if p.returncode != 0:
            raise SystemExit(f"control: a child failed ({p.returncode})")
        walls.append(float(out.strip().splitlines()[-1]))
    return walls


def _cpu(client=None) -> float:
    """CPU seconds so far of this process, its reaped children (the local process pools,
    shut down after each sweep) and, with a Dask client, the cluster's worker processes."""
    own = resource.getrusage(resource.RUSAGE_SELF)
    kids = resource.getrusage(resource.RUSAGE_CHILDREN)
    t = own.ru_utime + own.ru_stime + kids.ru_utime + kids.ru_stime
    if client is not None:
        t += sum(client.run(time.process_time).values())
    return t


#: (wall s, CPU s) of each timed sweep, by output directory name
CPU: dict = {}


def timed(spec, out, **kw):
    """Wall time of ``run(spec, out)``; its (wall, CPU) in :data:`CPU` under ``out``'s name."""
    c0 = _cpu(kw.get("client"))
    t0 = time.perf_counter()
    run(spec, Path(out), progress=Quiet(), **kw)
    wall = time.perf_counter() - t0
    CPU[Path(out).name] = (wall, _cpu(kw.get("client")) - c0)
    return wall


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
    ap.add_argument(
        "--map-big",
        type=int,
        default=0,
        help="also an N x N Table I map on 2 local processes (wall, CPU, the 1000 x 1000 "
        "extrapolation)",
    )
    ap.add_argument("--figures", type=Path, default=None)
    ap.add_argument(
        "--repeats",
        type=int,
        default=3,
        help="interleaved repetitions of the backend table; its speed-ups are the medians "
        "of the repetitions' ratios (default 3)",
    )
    ap.add_argument("--child", nargs=3, metavar=("SPEC", "OUT", "BARRIER"), help=argparse.SUPPRESS)
    a = ap.parse_args(argv)
    if a.child:
        return _child(*a.child)
    from distributed import Client, LocalCluster

    d = Path(tempfile.mkdtemp(prefix="sweep-bench-"))
    ident_json(d / "ident.json")
    specs = {
        "map": table1_map(d, "table1_map", a.map_n),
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
    spec_paths = {"map": d / "table1_map.yaml", "mc": d / "table2_mc.yaml"}
    lines = [
        f"load average at the start: {os.getloadavg()[0]:.1f} (2 cores); {a.repeats} "
        f"interleaved repetitions; x = wall speed-up over serial, the median of the "
        f"repetitions' own ratios [their range]; cpu x = serial CPU / (the route's CPU / 2); "
        f"control = 2 t_alone / t_pair of the same serial sweep in two independent processes",
        "",
        "| work | points | serial (points/s; CPU s) | 2 processes (x [range]; cpu x) | "
        "LocalCluster 2 (x [range]; cpu x) | control (x [range]) |",
        "|---|---|---|---|---|---|",
    ]
    # throughput is the steady state: every route times a sweep after one untimed run of the
    # same sweep (kernel loading, the worker's scenes and solvers, the symmetric grasps it
    # remembers, a heap grown to size: a fresh LocalCluster's first run of the map took
    # ~1 s longer than its second). The forked local workers inherit this process's warm
    # state from the serial run; a fresh cluster each repetition gets its own warm run.
    for key, spec in specs.items():
        timed(spec, d / f"warm-{key}-serial", workers=1)
        timed(warm_spec(spec), d / f"warm-{key}-2", workers=2)
    reps = {(key, b): [] for key in specs for b in ("serial", "procs", "dask", "control")}
    for r in range(a.repeats):
        # serial and processes while no cluster exists: its scheduler runs in this process
        # and would add its CPU to the serial figure; a fresh cluster each repetition
        for key, spec in specs.items():
            for b, kw in (("serial", {"workers": 1}), ("procs", {"workers": 2})):
                t = timed(spec, d / f"{key}-{b}-{r}", **kw)
                reps[key, b].append((t, CPU[f"{key}-{b}-{r}"][1]))
        client, cluster = dask_client("local", 2)  # the --scheduler local route's cluster
        for key, spec in specs.items():
            timed(spec, d / f"warm-{key}-dask-{r}", client=client)
            t = timed(spec, d / f"{key}-dask-{r}", client=client)
            reps[key, "dask"].append((t, CPU[f"{key}-dask-{r}"][1]))
        client.close()
        cluster.close()
        for key in specs:
            (alone,) = control(spec_paths[key], d, 1)
            pair = control(spec_paths[key], d, 2)
            reps[key, "control"].append((alone, 2.0 * alone / median(pair)))
        for key in specs:
            for b in ("procs", "dask"):
                assert (d / f"{key}-{b}-{r}" / "results.csv").read_bytes() == (
                    d / f"{key}-serial-0" / "results.csv"
                ).read_bytes()
    wall = {}
    for key, spec in specs.items():
        n = spec.n_points
        ser = reps[key, "serial"]
        wall[key, "serial"] = median([t for t, _ in ser])
        cells = []
        for b in ("procs", "dask"):
            x = [s_[0] / o[0] for s_, o in zip(ser, reps[key, b])]
            xc = [s_[1] / (o[1] / 2.0) for s_, o in zip(ser, reps[key, b])]
            cells.append(f"{median(x):.2f}x [{min(x):.2f}-{max(x):.2f}]; {median(xc):.2f}x")
        xk = [c for _, c in reps[key, "control"]]
        cells.append(f"{median(xk):.2f}x [{min(xk):.2f}-{max(xk):.2f}]")
        lines.append(
            f"| {spec.name} | {n} | {n / wall[key, 'serial']:.1f}; "
            f"{median([c for _, c in ser]):.2f} s | " + " | ".join(cells) + " |"
        )
    lines.append("")
    lines.append(
        "per repetition (serial s, 2 processes s, LocalCluster s, control x): "
        + "; ".join(
            f"{key} "
            + ", ".join(
                f"({reps[key, 'serial'][r][0]:.2f}, {reps[key, 'procs'][r][0]:.2f}, "
                f"{reps[key, 'dask'][r][0]:.2f}, {reps[key, 'control'][r][1]:.2f}x)"
                for r in range(a.repeats)
            )
            for key in specs
        )
    )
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
    if a.map_big:
        big_map = table1_map(d, "table1_map_big", a.map_big)
        t = timed(big_map, d / "map-big", workers=2)
        c = CPU["map-big"][1]
        n = big_map.n_points
        lines.append(
            f"{a.map_big} x {a.map_big} Table I map on 2 local processes: {t:.1f} s wall, "
            f"{c:.1f} s CPU (load {os.getloadavg()[0]:.1f}) -> 1000 x 1000: "
            f"{t * 1e6 / n:.0f} s wall at this load, {c * 1e6 / n / 2:.0f} s with 2 idle cores "
            f"(CPU / 2)"
        )
    tm = timed(big_mc, d / "mc-big", workers=2)
    s = summarise(big_mc, read_table(d / "mc-big" / "results.csv"))
    cm = CPU["mc-big"][1]
    lines.append(
        f"{a.mc_big} Table II runs on 2 local processes: {tm:.1f} s wall ({a.mc_big / tm:.1f} "
        f"runs/s), {cm:.1f} s CPU ({cm / a.mc_big * 1e3:.0f} ms a run; 1000 runs with 2 idle "
        f"cores: {cm / a.mc_big * 1000 / 2:.0f} s; load {os.getloadavg()[0]:.1f})"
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
            (specs["map"], d / "map-serial-0", "grasp_map.png", "sweep_grasp_map_table1.png"),
            (big_mc, d / "mc-big", "hold_probability.png", "sweep_hold_table2.png"),
        ):
            plot(spec, read_table(out / "results.csv"), out)
            shutil.copy(out / src, a.figures / dst)
        classes = summarise(specs["map"], read_table(d / "map-serial-0" / "results.csv"))
        lines.append("")
        lines.append(f"map classes: {classes['classes']}")
    print("\n".join(lines))
    shutil.rmtree(d, ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
