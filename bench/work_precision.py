"""Work–precision curves of the pinch integrators, the peers in the same run (issue 10).

    .venv/bin/python bench/work_precision.py [--quick] [--out docs] [--no-peers]
    .venv/bin/python bench/work_precision.py --replot     (the figure from the committed CSV)
    soft-gripper bench accuracy [--quick] [--out docs]

In the manner of the SciMLBenchmarks diagrams: for each method a curve over
a tolerance (or step) sweep, all on the same problem, log error against log
wall time, one panel per problem:

(a) ``table2``: the paper's Table II, the full 8 s, PID (every method; the
    explicit rk4/rk45/dop853 at their stable steps, the full run only:
    minutes each);
(b) ``external_force``: prescribed joints, a 2 N push (3 s);
(c) ``step``: violent set-point steps: after a 0.2 s grasp the set-point
    jumps between (8, 4) and (4, 8)° every 10 ms for 0.1 s
    (``hard/alternating_setpoints``, 0.3 s), every method.

Each run goes through :func:`simulate` with the scene's 1 kHz samples, as
``soft-gripper simulate`` does (validity checks and summaries included);
wall times are in-process and warm (the first, loading run is not counted):
the median of repeats (5 below 0.3 s, 3 below 3 s — 1 s with ``--quick`` —,
else 1) with the range.
Errors against each problem's reference (a tighter run of another method,
cross-checked against a second one; the difference between the two is the
*resolution floor*: an error below it is reported as the floor, flagged):

* ``err_end_theta_obj_rad``: largest |Δθ_obj| at the motion ends;
* ``err_traj_theta_obj_rad`` / ``err_traj_xy_m``: largest |Δθ_obj| / largest
  of |Δx|, |Δy| over the 1 kHz samples.

With the optional extra ``peers`` (``pip install -e '.[peers]'``) the same
Table II runs on MuJoCo (``bench/peers/mujoco_pinch.py``) and its curve is
placed on panel (a); without it the peer is skipped with a printed reason.

Writes ``work_precision.csv``, ``work_precision.png`` and ``accuracy.md`` into
``--out`` (the sections of accuracy.md that ``bench/stability_limits.py`` and
``bench/catalogue.py`` write are kept), and docs/startup.md's cold-start
section (``bench/startup.py``).
"""

from __future__ import annotations

import argparse
import csv
import dataclasses
import math
import os
import platform
import statistics
import sys
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
if HERE not in sys.path:
    sys.path.insert(0, HERE)

from soft_gripper.core.integrators import INTEGRATORS  # noqa: E402
from soft_gripper.core.simulation import simulate  # noqa: E402
from soft_gripper.io.scene_files import load_scene  # noqa: E402

#: the target of the "which integrator for what" table, rad
TARGET_RAD = 1e-6
#: sample columns compared: x, y, theta_obj (SAMPLE_COLUMNS 1, 2, 3)
XY, THETA = [1, 2], 3


@dataclasses.dataclass
class Problem:
    """One panel: a scene, its reference and cross-check, the method sweeps."""

    key: str
    scene: str
    title: str
    reference: tuple  # (method, rtol)
    cross_check: tuple  # (method, rtol)
    sweeps: dict  # method -> ("rtol" | "step", values)
    motions: int = 0  # keep only the first ``motions`` motions (0: all)
    peer: bool = False  # the peers run on this problem


def _decades(a, b):
    return tuple(10.0**-k for k in range(a, b + 1))


def problems(quick: bool) -> list:
    """The three panels; ``quick`` trims the sweeps (and drops Table II's explicit methods)."""
    if quick:
        t2 = {
            "rodas4": ("rtol", _decades(3, 7)),
            "radau": ("rtol", _decades(3, 5)),
            "bdf": ("rtol", _decades(3, 5)),
            "lsoda": ("rtol", (1e-4,)),
            "rosenbrock_w2": ("step", (1e-3, 5e-4)),
        }
        ef = {
            "rodas4": ("rtol", _decades(3, 8)),
            "radau": ("rtol", _decades(3, 7)),
            "bdf": ("rtol", _decades(3, 6)),
            "lsoda": ("rtol", (1e-5,)),
            "rosenbrock_w2": ("step", (1e-3,)),
        }
        st = {
            "rodas4": ("rtol", _decades(3, 8)),
            "radau": ("rtol", (1e-3, 1e-5, 1e-7)),
            "bdf": ("rtol", (1e-3, 1e-5)),
            "lsoda": ("rtol", (1e-6,)),
            "rosenbrock_w2": ("step", (1e-3, 5e-4, 2.5e-4)),
            "rk4": ("step", (2e-5,)),
            "rk45": ("rtol", (1e-6,)),
            "dop853": ("rtol", (1e-6,)),
        }
    else:
        t2 = {
            "rodas4": ("rtol", _decades(3, 8)),
            "radau": ("rtol", _decades(3, 7)),
            "bdf": ("rtol", _decades(3, 7)),
            "lsoda": ("rtol", (1e-4, 1e-6)),
            "rosenbrock_w2": ("step", (1e-3, 5e-4, 2.5e-4, 1.25e-4)),
            "rk4": ("step", (2e-5,)),
            "rk45": ("rtol", (1e-6,)),
            "dop853": ("rtol", (1e-8,)),
        }
        ef = {
            "rodas4": ("rtol", _decades(3, 9)),
            "radau": ("rtol", _decades(3, 8)),
            "bdf": ("rtol", _decades(3, 8)),
            "lsoda": ("rtol", (1e-4, 1e-6, 1e-8)),
            "rosenbrock_w2": ("step", (1e-3, 5e-4, 2.5e-4)),
        }
        st = {
            "rodas4": ("rtol", _decades(3, 9)),
            "radau": ("rtol", _decades(3, 9)),
            "bdf": ("rtol", _decades(3, 8)),
            "lsoda": ("rtol", (1e-4, 1e-6, 1e-8)),
            "rosenbrock_w2": ("step", (1e-3, 5e-4, 2.5e-4, 1.25e-4)),
            "rk4": ("step", (2e-5, 1e-5, 5e-6)),
            "rk45": ("rtol", (1e-4, 1e-6, 1e-8)),
            "dop853": ("rtol", (1e-5, 1e-7, 1e-9, 1e-11)),
        }
    # references and cross-checks (the same in both modes: radau at rtol < 1e-8 on the
    # 8 s costs minutes; its agreement with rodas4 1e-10 is the resolution floor)
    refs = (
        (("rodas4", 1e-10), ("radau", 1e-8)),
        (("radau", 1e-9), ("bdf", 1e-9)),
        (("rodas4", 1e-10), ("radau", 1e-10)),
    )
    m1 = {k: v for k, v in t2.items() if k in ("rodas4", "radau", "bdf", "rosenbrock_w2")}
    return [
        Problem("table2", "table2", "(a) Table II, 8 s, PID", *refs[0], t2),
        Problem(
            "external_force",
            "external_force",
            "(b) external force, 3 s, prescribed joints",
            *refs[1],
            ef,
        ),
        Problem(
            "step",
            "hard/alternating_setpoints",
            "(c) set-point steps every 10 ms, 0.3 s",
            *refs[2],
            st,
        ),
        Problem(
            "table2_m1",
            "table2",
            "(d) Table II motion 1 (step to 6°, settle), 1 s",
            *refs[0],
            m1,
            motions=1,
            peer=True,
        ),
    ]


@dataclasses.dataclass
class Run:
    """One method at one setting on one problem (what the CSV row is made of)."""

    problem: str
    method: str
    setting: str
    walls: list
    ends: np.ndarray = None  # (n_motions, 5): x, y, theta_obj, theta1, theta2
    samples: np.ndarray = None  # (n, >= 4): t, x, y, theta_obj, ...
    counters: tuple = (0, 0, 0, 0)  # nfev, njev, nlu, steps
    status: str = "ok"
    sim_time_s: float = 0.0


#: repeats by the first run's wall time (``--quick`` repeats less)
REPEATS = {False: ((0.3, 5), (3.0, 3)), True: ((0.3, 5), (1.0, 3))}
QUICK = False


def _repeats(first_wall):
    for limit, n in REPEATS[QUICK]:
        if first_wall < limit:
            return n
    return 1


def run_simulate(problem, scene, method, kind=None, value=None, log=print, repeats=None):
    """``simulate`` at one setting, repeated by :func:`_repeats`: a :class:`Run`."""
    # the analytic Jacobian for every method that takes one: simulate()'s default
    kw = dict(integrator=method)
    if kind == "rtol":
        kw.update(rtol=value, atol=value * 1e-3)
    elif kind == "step":
        kw.update(step_s=value)
    setting = "" if kind is None else f"{'rtol' if kind == 'rtol' else 'h'}={value:g}"
    walls, r = [], None
    try:
        n = 1 if repeats is None else repeats
        k = 0
        while k < n:
            r = simulate(scene, **kw)
            walls.append(r.wall_time_s)
            if k == 0 and repeats is None:
                n = _repeats(r.wall_time_s)
            k += 1
    except Exception as e:  # noqa: BLE001 - a failed setting is a result, reported
        d = getattr(e, "diagnosis", None)
        why = (
            f"stopped at t = {d.time_s:.4f} s: {d.quantity}"
            if d is not None
            else f"{type(e).__name__}: {e}"
        )
        log(f"  {problem} {method} {setting}: {why}")
        return Run(problem, method, setting, walls, status=why)
    ends = np.array([np.r_[m.pose, m.theta] for m in r.motions])
    # t, x, y, θ_obj, θ1, θ2, dn1, dn2, dt1, dt2, ... (SAMPLE_COLUMNS[:10])
    return Run(
        problem,
        method,
        setting,
        walls,
        ends,
        r.samples[:, :10].copy(),
        (r.nfev, r.njev, r.nlu, r.steps),
        "ok",
        r.sim_time_s,
    )


def errors(run: Run, ref: Run) -> dict:
    """Errors of ``run`` against ``ref``: motion ends and along the common 1 kHz grid.

    Returns
    -------
    dict with ``end_xy`` (m), ``end_theta_obj`` (rad), ``end_joints`` (rad),
    ``traj_xy`` (m), ``traj_theta_obj`` (rad); NaN where ``run`` has no data.
    """
    nan = float("nan")
    if run.ends is None:
        return dict(end_xy=nan, end_theta_obj=nan, end_joints=nan, traj_xy=nan, traj_theta_obj=nan)
    d = np.abs(run.ends - ref.ends[: len(run.ends)])
    n = min(len(run.samples), len(ref.samples))
    if not np.allclose(run.samples[:n, 0], ref.samples[:n, 0], rtol=0, atol=1e-9):
        raise ValueError(f"{run.method} {run.setting}: sample grid differs from the reference's")
    D = np.abs(run.samples[:n, 1:4] - ref.samples[:n, 1:4])
    return dict(
        end_xy=float(d[:, :2].max()),
        end_theta_obj=float(d[:, 2].max()),
        end_joints=float(d[:, 3:5].max()) if d.shape[1] >= 5 else nan,
        traj_xy=float(D[:, :2].max()),
        traj_theta_obj=float(D[:, 2].max()),
    )


#: the error measures that are floored and plotted, in this order
MEASURES = ("end_theta_obj", "traj_theta_obj", "traj_xy")


def floored(err: dict, floor: dict):
    """``err`` with each measure below the reference's resolution raised to it; the raised."""
    out, low = dict(err), []
    for k in MEASURES + ("end_xy",):
        if out[k] == out[k] and out[k] < floor[k]:
            out[k] = floor[k]
            low.append(k)
    return out, low


HEAD = (
    "problem",
    "method",
    "setting",
    "status",
    "repeats",
    "wall_median_s",
    "wall_min_s",
    "wall_max_s",
    "err_end_xy_m",
    "err_end_theta_obj_rad",
    "err_end_joints_rad",
    "err_traj_xy_m",
    "err_traj_theta_obj_rad",
    "at_reference_floor",
    "nfev",
    "njev",
    "nlu",
    "steps",
    "realtime_factor",
)


def row(run: Run, err: dict, low) -> dict:
    w = statistics.median(run.walls) if run.walls else float("nan")
    nan = float("nan")
    return dict(
        problem=run.problem,
        method=run.method,
        setting=run.setting,
        status=run.status,
        repeats=len(run.walls),
        wall_median_s=w,
        wall_min_s=min(run.walls) if run.walls else nan,
        wall_max_s=max(run.walls) if run.walls else nan,
        err_end_xy_m=err["end_xy"],
        err_end_theta_obj_rad=err["end_theta_obj"],
        err_end_joints_rad=err["end_joints"],
        err_traj_xy_m=err["traj_xy"],
        err_traj_theta_obj_rad=err["traj_theta_obj"],
        at_reference_floor=";".join(low),
        nfev=run.counters[0],
        njev=run.counters[1],
        nlu=run.counters[2],
        steps=run.counters[3],
        realtime_factor=run.sim_time_s / w if run.walls and w > 0 else nan,
    )


def run_problem(pb: Problem, log=print):
    """Reference, cross-check and every sweep of one problem: (rows, meta)."""
    scene = load_scene(pb.scene)
    if pb.motions:
        scene = dataclasses.replace(scene, motions=tuple(scene.motions[: pb.motions]))
    t0 = time.perf_counter()
    ref = run_simulate(pb.key, scene, pb.reference[0], "rtol", pb.reference[1], log, repeats=1)
    cross = run_simulate(
        pb.key, scene, pb.cross_check[0], "rtol", pb.cross_check[1], log, repeats=1
    )
    if ref.status != "ok" or cross.status != "ok":
        raise RuntimeError(f"{pb.key}: reference run failed ({ref.status}; {cross.status})")
    floor = errors(cross, ref)
    log(
        f"{pb.key}: reference {pb.reference[0]} rtol {pb.reference[1]:g} ({ref.walls[0]:.1f} s) "
        f"vs {pb.cross_check[0]} rtol {pb.cross_check[1]:g} ({cross.walls[0]:.1f} s): "
        + ", ".join(f"{k} {v:.1e}" for k, v in floor.items())
    )
    rows = []
    for method, (kind, values) in pb.sweeps.items():
        if INTEGRATORS[method].takes_jacobian:  # compiled kernels to load first
            run_simulate(pb.key, scene, method, kind, values[0], log, repeats=1)  # warm-up
        for v in values:
            run = run_simulate(pb.key, scene, method, kind, v, log)
            e, low = floored(errors(run, ref), floor)
            rows.append(row(run, e, low))
            if run.walls:
                log(
                    f"  {pb.key} {method} {run.setting}: {rows[-1]['wall_median_s']:.3f} s, "
                    f"traj θ {rows[-1]['err_traj_theta_obj_rad']:.1e}"
                )
    meta = dict(problem=pb, floor=floor, ref=ref, scene=scene, wall=time.perf_counter() - t0)
    return rows, meta


def peer_rows(meta, quick, log=print):
    """MuJoCo's rows on ``meta``'s problem (empty, with a printed reason, without the extra)."""
    try:
        from peers import mujoco_pinch
    except ImportError as e:
        log(f"peer MuJoCo skipped: {e} (pip install -e '.[peers]')")
        return [], None
    runs, info = mujoco_pinch.sweep(
        meta["scene"], meta["ref"], load_scene("table2"), meta["problem"].key, quick=quick, log=log
    )
    rows = []
    for run in runs:
        e, low = floored(errors(run, meta["ref"]), meta["floor"])
        rows.append(row(run, e, low))
    return rows, info


# ---------------------------------------------------------------- effects
def effect_rows(rtol=1e-6, log=print):
    """Table II with one effect off, every variant asked the same rtol; state size beside."""
    from soft_gripper.core.simulation import build_system

    scene = load_scene("table2")
    out = []
    for label, change, name in (
        ("all effects (default)", {}, "rodas4"),
        ("tangential_deformation off", {"tangential_deformation": False}, "rodas4"),
        ("viscosity off", {"viscosity": False}, "rodas4"),
        ("gravity off", {"gravity": False}, "rodas4"),
        (
            "finger_dynamics off (prescribed joints)",
            {"finger_dynamics": False, "controller": "none"},
            "rodas4",
        ),
    ):
        sc = dataclasses.replace(scene, effects=dataclasses.replace(scene.effects, **change))
        ny = build_system(sc).ny
        if name == "rodas4":
            try:
                simulate(sc, integrator=name, rtol=1e-3)  # kernel load, not timed
            except Exception:  # noqa: BLE001 - the timed run below reports the outcome
                pass
        t_w = time.perf_counter()
        try:
            r = simulate(sc, integrator=name, rtol=rtol, atol=rtol * 1e-3)
            outcome, res = f"ran {r.sim_time_s:.1f} s", r
        except Exception as e:  # noqa: BLE001 - leaving validity is an outcome
            res = getattr(e, "partial", None)
            d = getattr(e, "diagnosis", None)
            outcome = (
                f"stopped at t = {d.time_s:.3f} s: {d.quantity} ({d.fingertip})"
                if d is not None
                else f"failed: {e}"
            )
        w = time.perf_counter() - t_w
        sim_t = res.sim_time_s if res is not None else 0.0
        out.append(
            dict(
                variant=label,
                integrator=f"{name} rtol={rtol:g}",
                state_size=ny,
                outcome=outcome,
                wall_s=w,
                nfev=res.nfev if res else 0,
                njev=res.njev if res else 0,
                nlu=res.nlu if res else 0,
                realtime=sim_t / w if w > 0 else 0.0,
            )
        )
        log(f"  effect {label}: {w:.3f} s, {outcome}")
    return out


# ---------------------------------------------------------------- derived table
def cheapest(rows, problem, target=TARGET_RAD, methods=None):
    """The cheapest row of ``problem`` whose θ_obj errors (end and trajectory) are ≤ target."""
    ok = [
        r
        for r in rows
        if r["problem"] == problem
        and r["status"] == "ok"
        and (methods is None or r["method"] in methods)
        and r["err_end_theta_obj_rad"] <= target
        and r["err_traj_theta_obj_rad"] <= target
    ]
    return min(ok, key=lambda r: r["wall_median_s"]) if ok else None


def cheapest_within(rows, problem, bounds: dict):
    """The cheapest ok row of ``problem`` whose errors are all ≤ ``bounds`` (column -> value)."""
    ok = [
        r
        for r in rows
        if r["problem"] == problem
        and r["status"] == "ok"
        and all(r[c] <= v for c, v in bounds.items())
    ]
    return min(ok, key=lambda r: r["wall_median_s"]) if ok else None


#: the error columns compared with the peer at equal error
PEER_COLUMNS = ("err_end_theta_obj_rad", "err_traj_theta_obj_rad", "err_traj_xy_m")


def which_integrator(rows, peer_prefix="mujoco"):
    """Rows of the "which integrator for what" table, derived from the curves.

    For each problem: the cheapest setting of ours that reaches :data:`TARGET_RAD`
    in θ_obj; where a peer ran, its most accurate setting (smallest trajectory
    x, y error) and our cheapest setting at least as accurate in every one of
    :data:`PEER_COLUMNS`, with the ratio of wall times.
    """
    out = []
    for pb in dict.fromkeys(r["problem"] for r in rows):
        ours = [r for r in rows if r["problem"] == pb and not r["method"].startswith(peer_prefix)]
        best = cheapest(ours, pb)
        peers = [
            r
            for r in rows
            if r["problem"] == pb and r["method"].startswith(peer_prefix) and r["status"] == "ok"
        ]
        vs = None
        if peers:
            peer = min(peers, key=lambda r: (r["err_traj_xy_m"], r["wall_median_s"]))
            match = cheapest_within(ours, pb, {c: peer[c] for c in PEER_COLUMNS})
            if match is not None:
                vs = (peer, match, peer["wall_median_s"] / match["wall_median_s"])
            else:
                vs = (peer, None, None)
        out.append((pb, best, vs))
    return out


# ---------------------------------------------------------------- output
def _e(v):
    return "—" if v != v else f"{v:.1e}"


def write_csv(path, rows):
    with open(path, "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=HEAD)
        w.writeheader()
        for r in rows:
            w.writerow({k: (f"{v:.6g}" if isinstance(v, float) else v) for k, v in r.items()})


_LABELS = {
    "end_theta_obj": "motion-end |Δθ_obj| (rad)",
    "traj_theta_obj": "max |Δθ_obj| on 1 kHz samples (rad)",
    "traj_xy": "max |Δx|, |Δy| on 1 kHz samples (m)",
}
_COL = {
    "end_theta_obj": "err_end_theta_obj_rad",
    "traj_theta_obj": "err_traj_theta_obj_rad",
    "traj_xy": "err_traj_xy_m",
}


def plot(path, rows, metas):
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
        import matplotlib.ticker
    except ImportError:
        return False
    methods = list(dict.fromkeys(r["method"] for r in rows))
    cmap = plt.get_cmap("tab10")
    style = {
        m: (cmap(i % 10), "os^vD<>ph*"[i % 10])
        for i, m in enumerate(m for m in methods if not m.startswith("mujoco"))
    }
    for i, m in enumerate(m for m in methods if m.startswith("mujoco")):
        style[m] = (("0.0", "0.35", "0.6")[i % 3], "XPd"[i % 3])
    probs = [m["problem"] for m in metas]
    fig, axes = plt.subplots(
        len(MEASURES), len(probs), figsize=(5.2 * len(probs), 11), squeeze=False
    )
    for j, meta in enumerate(metas):
        pb = meta["problem"]
        for i, meas in enumerate(MEASURES):
            ax = axes[i, j]
            for m in methods:
                rs = sorted(
                    (
                        r
                        for r in rows
                        if r["problem"] == pb.key and r["method"] == m and r["status"] == "ok"
                    ),
                    key=lambda r: r["wall_median_s"],
                )
                if not rs:
                    continue
                col, mk = style[m]
                x = np.array([r["wall_median_s"] for r in rs])
                y = np.maximum([r[_COL[meas]] for r in rs], 1e-16)  # 0 on a log axis
                xerr = np.array(
                    [
                        [r["wall_median_s"] - r["wall_min_s"] for r in rs],
                        [r["wall_max_s"] - r["wall_median_s"] for r in rs],
                    ]
                )
                ax.errorbar(
                    x,
                    y,
                    xerr=xerr,
                    color=col,
                    marker=mk,
                    ms=5,
                    lw=1.2,
                    capsize=2,
                    label=m,
                    ls="--" if m.startswith("mujoco") else "-",
                )
                low = [k for k, r in enumerate(rs) if meas in r["at_reference_floor"]]
                if low:
                    ax.plot(x[low], y[low], ls="", marker=mk, ms=9, mfc="none", mec="k")
            fl = meta["floor"][meas]
            ax.axhspan(1e-17, fl, color="0.85", zorder=0)
            if meas != "traj_xy":
                ax.axhline(TARGET_RAD, color="k", lw=0.6, ls=":")
            ax.set_xscale("log")
            ax.set_yscale("log")
            ax.xaxis.set_minor_formatter(matplotlib.ticker.NullFormatter())
            ax.set_ylim(bottom=max(fl / 3, 1e-16))
            ax.grid(True, which="major", lw=0.3)
            if i == 0:
                ax.set_title(pb.title, fontsize=10)
            if i == len(MEASURES) - 1:
                ax.set_xlabel("wall time, warm, in-process (s; median, bar = range)")
            if j == 0:
                ax.set_ylabel(_LABELS[meas])
    h, lab = [], []
    for ax in axes.flat:
        for hh, ll in zip(*ax.get_legend_handles_labels()):
            if ll not in lab:
                h.append(hh)
                lab.append(ll)
    fig.legend(h, lab, loc="lower center", ncol=min(len(lab), 8), fontsize=8)
    fig.suptitle(
        "Work–precision: error against each problem's reference vs wall time "
        "(grey band: below the reference's resolution; hollow ring: at that floor; "
        "dotted: 1e-6 rad)",
        fontsize=9,
    )
    fig.tight_layout(rect=(0, 0.05, 1, 0.97))
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return True


def run(out_dir="docs", quick=False, log=print, peers=True, cold=True):
    global QUICK
    QUICK = quick
    os.makedirs(out_dir, exist_ok=True)
    t_start = time.perf_counter()
    load0 = os.getloadavg()
    rows, metas = [], []
    for pb in problems(quick):
        r, m = run_problem(pb, log)
        rows += r
        metas.append(m)
    info = None
    if peers:
        for m in metas:
            if m["problem"].peer:
                prow, info = peer_rows(m, quick, log)
                rows += prow
    write_csv(os.path.join(out_dir, "work_precision.csv"), rows)  # early: the curves' data
    effects = effect_rows(log=log)
    timings = hot_path_timings(load_scene("table2"))
    startup = None
    if cold:
        import startup as su

        startup = su.measure(runs=5, log=log)
        su.write(os.path.join(out_dir, "startup.md"), su.section(startup, 5))
    wall_total = time.perf_counter() - t_start
    write_csv(os.path.join(out_dir, "work_precision.csv"), rows)
    plot(os.path.join(out_dir, "work_precision.png"), rows, metas)
    write_md(
        os.path.join(out_dir, "accuracy.md"),
        rows,
        metas,
        info,
        effects,
        timings,
        startup,
        quick,
        wall_total,
        load0,
        os.getloadavg(),
    )
    log(f"work_precision: {wall_total:.0f} s")
    return rows


def hot_path_timings(scene, n=2000):
    """Medians (µs), warm: equilibrium solve; one 1 ms control period; a gripper_sim cycle."""
    from soft_gripper.core.equilibrium import EquilibriumSolver
    from soft_gripper.core.hardware import SimulatedGripper

    out = {}
    for fast_path in (True, False):
        s = EquilibriumSolver(scene.gripper, scene.effects, scene.kappa(), fast=fast_path)
        s.solve(math.radians(5.0), math.radians(7.0))
        ts = []
        for k in range(n if fast_path else n // 10):
            a = math.radians(5.0 + 0.01 * (k % 2))
            t0 = time.perf_counter()
            s.solve(a, math.radians(7.0))
            ts.append(time.perf_counter() - t0)
        out["warm equilibrium solve (" + ("compiled" if fast_path else "reference") + ")"] = (
            1e6 * statistics.median(ts)
        )
    g = SimulatedGripper(scene)
    g.advance([0.0, 0.0], 1e-3)
    adv, cyc_min, cyc_all = [], [], []
    tau = [0.05, 0.05]  # a small squeeze held open loop: restart every 0.5 s
    for k in range(n):
        if k % 500 == 499:
            g.reset()
            g.advance([0.0, 0.0], 1e-3)
        t0 = time.perf_counter()
        g.advance(tau, 1e-3)
        t1 = time.perf_counter()
        g.joint_positions(), g.joint_velocities(), g.applied_torque()
        g.object_pose()
        t2 = time.perf_counter()
        g.contact_wrenches()
        g.full_coordinates()
        t3 = time.perf_counter()
        adv.append(t1 - t0)
        cyc_min.append(t2 - t0)
        cyc_all.append(t3 - t0)
    out["SimulatedGripper.advance, 1 ms period (compiled rosenbrock_w2)"] = 1e6 * statistics.median(
        adv
    )
    out["gripper_sim cycle: advance + joint states + pose"] = 1e6 * statistics.median(cyc_min)
    out["gripper_sim cycle: ... + contact wrenches + markers' coordinates (every topic)"] = (
        1e6 * statistics.median(cyc_all)
    )
    return out


def _fmt_row(r):
    rng = f"{r['wall_min_s']:.3g}–{r['wall_max_s']:.3g}" if r["repeats"] > 1 else "1 run"
    if r["status"] != "ok":
        return f"| {r['method']} | {r['setting']} | {r['status']} | — | — | — | — | — | — | — | — |"
    fl = ", ".join(r["at_reference_floor"].split(";")) if r["at_reference_floor"] else ""
    if r["method"].startswith("mujoco"):  # no solver counters: its steps instead
        return (
            f"| {r['method']} | {r['setting']} | {r['wall_median_s']:.4g} ({rng}) | "
            f"{_e(r['err_end_theta_obj_rad'])} | {_e(r['err_traj_theta_obj_rad'])} | "
            f"{_e(r['err_traj_xy_m'])} | — | {fl or '—'} | {r['steps']} steps | — | "
            f"{r['realtime_factor']:.3g} |"
        )
    return (
        f"| {r['method']} | {r['setting']} | {r['wall_median_s']:.4g} ({rng}) | "
        f"{_e(r['err_end_theta_obj_rad'])} | {_e(r['err_traj_theta_obj_rad'])} | "
        f"{_e(r['err_traj_xy_m'])} | {_e(r['err_end_joints_rad'])} | {fl or '—'} | "
        f"{r['nfev']} | {r['njev']}/{r['nlu']} | {r['realtime_factor']:.3g} |"
    )


def write_md(path, rows, metas, info, effects, timings, startup, quick, wall_total, load0, load1):
    cmd = f".venv/bin/python bench/work_precision.py{' --quick' if quick else ''}"
    L = [
        "# Accuracy and cost of the integrators",
        "",
        f"Generated by `{cmd}` (also `soft-gripper bench accuracy{' --quick' if quick else ''}`)"
        f" in {wall_total:.0f} s; it writes this file, `work_precision.csv`, "
        "`work_precision.png` and the cold-start section of `startup.md`.",
        "",
        f"Machine: {platform.machine()}, {os.cpu_count()} cores, {platform.platform()}, Python "
        f"{sys.version.split()[0]}, numpy {np.__version__}.  Load average (1, 5, 15 min) at "
        f"the start {load0[0]:.2f}, {load0[1]:.2f}, {load0[2]:.2f}, at the end {load1[0]:.2f}, "
        f"{load1[1]:.2f}, {load1[2]:.2f}: "
        + (
            "a shared machine — the wall times are upper bounds and their ratios are what "
            "carries over."
            if max(load0[0], load1[0]) > 1.2
            else "a quiet machine."
        ),
        "",
    ]
    if quick:
        L += [
            "`--quick`: fewer settings per method, fewer repeats, and Table II without "
            "the explicit methods (rk4, rk45, dop853 need h ≲ 2e-5 s: 1–3 min each for the "
            "8 s; the full run has them).",
            "",
        ]
    L += [
        "![work-precision](work_precision.png)",
        "",
        "How to read it: one column per problem, one row per error measure; each curve is one "
        "method over its tolerance (rtol, atol = 1e-3·rtol) or step sweep; x is the warm, "
        "in-process wall time of `simulate()` with the scene's 1 kHz samples (what "
        "`soft-gripper simulate` spends integrating: sampling, validity checks and summaries "
        "included; the cold, whole-process cost is in `startup.md`), the median of repeats "
        "with the range as a bar.  Errors are integration errors against a tighter run of "
        "the same model; an error below the reference's resolution (the grey band: the "
        "difference between the reference and an independent cross-check) is reported as "
        "that floor and ringed.",
        "",
        "## References",
        "",
        "| problem | reference | cross-check | resolution: end θ_obj (rad) | traj θ_obj (rad) |"
        " traj x,y (m) |",
        "|---|---|---|---|---|---|",
    ]
    for m in metas:
        pb, fl = m["problem"], m["floor"]
        L.append(
            f"| {pb.title} | {pb.reference[0]} rtol {pb.reference[1]:g} | "
            f"{pb.cross_check[0]} rtol {pb.cross_check[1]:g} | {fl['end_theta_obj']:.1e} | "
            f"{fl['traj_theta_obj']:.1e} | {fl['traj_xy']:.1e} |"
        )
    L += [
        "",
        "## Which integrator for what",
        "",
        f"Derived from the curves: the cheapest measured setting whose θ_obj error is ≤ "
        f"{TARGET_RAD:g} rad both at the motion ends and along the 1 kHz trajectory; where "
        "the peer ran, our cheapest setting at least as accurate as the peer's most accurate "
        "one in every measure (end and trajectory θ_obj, trajectory x, y).",
        "",
        "| problem | cheapest to 1e-6 rad | wall (s) | × real time | vs the peer at equal error |",
        "|---|---|---|---|---|",
    ]
    titles = {m["problem"].key: m["problem"].title for m in metas}
    for pb, best, vs in which_integrator(rows):
        if pb not in titles:
            continue
        b = (
            (
                f"{best['method']} {best['setting']}",
                f"{best['wall_median_s']:.3g}",
                f"{best['realtime_factor']:.3g}",
            )
            if best
            else ("none reached it", "—", "—")
        )
        peer_pb = any(m["problem"].key == pb and m["problem"].peer for m in metas)
        if vs is None:
            v = (
                "peer not run (extra `peers` absent)"
                if peer_pb
                else "MuJoCo drops the object at motion 2 (see the peer under (d))"
                if pb == "table2" and info is not None
                else "no peer on this problem"
            )
        else:
            peer, match, ratio = vs
            v = (
                f"MuJoCo's most accurate ({peer['method']} {peer['setting']}): "
                f"{peer['err_traj_xy_m']:.1e} m, {peer['err_traj_theta_obj_rad']:.1e} rad in "
                f"{peer['wall_median_s']:.3g} s; "
            )
            v += (
                f"{match['method']} {match['setting']} is at least as accurate in every "
                f"measure in {match['wall_median_s']:.3g} s: **{ratio:.3g}×** faster"
                if match is not None
                else "none of ours measured at that error"
            )
        L.append(f"| {titles[pb]} | {b[0]} | {b[1]} | {b[2]} | {v} |")
    for m in metas:
        pb = m["problem"]
        L += [
            "",
            f"## {pb.title}",
            "",
            "| method | setting | wall (s), median (range) | end θ_obj (rad) | traj θ_obj (rad) "
            "| traj x,y (m) | end joints (rad) | at floor | nfev | njev/nlu | × real time |",
            "|---|---|---|---|---|---|---|---|---|---|---|",
        ]
        L += [_fmt_row(r) for r in rows if r["problem"] == pb.key]
        if pb.peer and info is not None:
            L += ["", "### The peer: MuJoCo", "", info["note"]]
            L += [
                "",
                "What the missing moment does to θ_obj: motion 1 is symmetric, so θ_obj "
                "stays 0 in both models and its error there says nothing; in the asymmetric "
                "motions the model's θ_obj (−0.29 rad at the end of motion 2) comes from the "
                "pads' moments and rolling, which MuJoCo's point contacts cannot produce — and "
                "there it drops the object.",
            ]
    L += [
        "",
        "## What each effect costs (Table II, one effect off)",
        "",
        "Every variant is asked the same accuracy (rtol 1e-6, atol 1e-9; rodas4, the default "
        "integrator, for every variant); warm, one run each, 1 kHz samples.",
        "",
        "| scene variant | state size | integrator | outcome | wall (s) | nfev | njev | nlu |"
        " × real time |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for e in effects:
        L.append(
            f"| {e['variant']} | {e['state_size']} | {e['integrator']} | {e['outcome']} | "
            f"{e['wall_s']:.4f} | {e['nfev']} | {e['njev']} | {e['nlu']} | "
            f"{e['realtime']:.1f} |"
        )
    L += [
        "",
        "Motion 7 lies beyond the fold of minima (docs/model.md §8): with every effect on the "
        "grasp survives it; with one of them off the object creeps out of the closed forms' "
        "validity and the run stops with the diagnosis shown (docs/model.md §9) — an outcome, not a "
        "failure of the integrator.",
        "",
    ]
    L += ["## Hot paths (warm, in-process medians)", "", "| what | µs |", "|---|---|"]
    L += [f"| {k} | {v:.1f} |" for k, v in timings.items()]
    if startup:
        L += [
            "",
            "## Cold: the same work as a fresh process",
            "",
            "| command | whole process, median of 5 (s) | range (s) |",
            "|---|---|---|",
        ]
        L += [
            f"| `{r['label']}` | {r['median_s']:.3f} | {r['min_s']:.3f}–{r['max_s']:.3f} |"
            for r in startup
        ]
        L += ["", "Details, targets and what makes the cold path fast: `startup.md`."]
    L += [""] + _targets(rows, timings)
    L += [
        "",
        "## Compiled path",
        "",
        "numba: the right-hand side and its Jacobian are straight-line scalar code generated "
        "with sympy (`tools/gen_dynamics.py`) that numba compiles unchanged; "
        "`core/generated/fast_kernels.py` (generated by `tools/gen_fast_kernels.py`: the Rosenbrock-W method of `rosenbrock_w2`, Rodas4 with "
        "dense output and validity checks) and `core/generated/fast_equilibrium.py`.  `make venv` "
        "compiles them once (`python -m soft_gripper.precompile`: numba's cache, plus an "
        "ahead-of-time module for `simulate`), so no user command compiles.  The numpy code "
        "stays the readable reference; tests check that both agree.",
        "",
        "## Left to do",
        "",
        "* The OdeSolver integrators pay ~70 µs of Python per 1 kHz sample (`evaluate`); on "
        "Table II that is ~0.6 s of every radau/bdf/lsoda/rosenbrock_w2/rk* point, a floor under their "
        "curves that rodas4 (vectorised samples) does not have.",
        "* A second peer (e.g. a DAE solver on the same equations) was not added.",
        "",
    ]
    kept = ""
    if os.path.exists(path):
        old = open(path).read()
        # sections other benches write: bench/stability_limits.py, bench/catalogue.py
        for name in ("stability-limits", "catalogue"):
            b, e = f"<!-- {name}:begin -->", f"<!-- {name}:end -->"
            if b in old and e in old:
                kept += old[old.index(b) : old.index(e) + len(e)] + "\n"
    with open(path, "w") as fh:
        fh.write("\n".join(L) + ("\n" + kept if kept else ""))


def _targets(rows, timings):
    """The issue-4 targets, each with its status, from this run's figures."""
    out = ["## Targets (issue 4)", ""]
    r = next(
        (
            r
            for r in rows
            if r["problem"] == "table2"
            and r["method"] == "rodas4"
            and r["setting"] == "rtol=0.0001"
            and r["status"] == "ok"
        ),
        None,
    )
    if r is not None:
        ok = (
            r["err_traj_theta_obj_rad"] < 1e-6
            and r["err_traj_xy_m"] < 1e-7
            and r["realtime_factor"] >= 100
        )
        out.append(
            f"* Default integrator (Table II: rodas4, rtol 1e-4) through `simulate()` with "
            f"1 kHz samples: {r['wall_median_s'] * 1e3:.1f} ms = "
            f"{r['realtime_factor']:.0f}× real time (warm); along the whole 1 kHz "
            f"trajectory within {r['err_traj_xy_m']:.1e} m / "
            f"{r['err_traj_theta_obj_rad']:.1e} rad (target 1e-7 m, 1e-6 rad, ≥ 100×): "
            f"**{'met' if ok else 'missed'}**."
        )
    for key, lim, label in (
        ("warm equilibrium solve (compiled)", 50, "Warm-started equilibrium solve"),
        (
            "SimulatedGripper.advance, 1 ms period (compiled rosenbrock_w2)",
            100,
            "One 1 ms control period",
        ),
    ):
        v = timings.get(key)
        if v is not None:
            out.append(
                f"* {label}: {v:.1f} µs (target < {lim} µs): **{'met' if v < lim else 'missed'}**."
            )
    return out


def replot(out_dir: str) -> str:
    """Redraw ``work_precision.png`` from the committed ``work_precision.csv``, no rerun.

    The resolution floors (the grey bands) are read from the References table of
    ``accuracy.md`` in the same directory (two significant digits, as printed).
    """
    with open(os.path.join(out_dir, "work_precision.csv"), newline="") as fh:
        rows = list(csv.DictReader(fh))
    text_cols = ("problem", "method", "setting", "status", "at_reference_floor")
    for r in rows:
        for k, v in r.items():
            if k not in text_cols:
                r[k] = float(v) if v not in ("", None) else float("nan")
    floors = {}
    with open(os.path.join(out_dir, "accuracy.md")) as fh:
        for line in fh:
            cells = [c.strip() for c in line.strip().strip("|").split("|")]
            if len(cells) == 6 and cells[3][:1].isdigit():
                floors[cells[0]] = dict(zip(MEASURES, map(float, cells[3:6])))
    keys = set(r["problem"] for r in rows)
    metas = [
        dict(problem=pb, floor=floors[pb.title])
        for pb in problems(False)
        if pb.key in keys and pb.title in floors
    ]
    path = os.path.join(out_dir, "work_precision.png")
    if not plot(path, rows, metas):
        raise RuntimeError("plotting needs matplotlib")
    return path


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--out", default=os.path.join(os.path.dirname(HERE), "docs"))
    ap.add_argument("--quick", action="store_true", help="fewer settings (a few minutes)")
    ap.add_argument("--no-peers", action="store_true", help="skip MuJoCo even if installed")
    ap.add_argument("--no-cold", action="store_true", help="skip the fresh-process timings")
    ap.add_argument(
        "--replot",
        action="store_true",
        help="only redraw work_precision.png from --out's work_precision.csv",
    )
    a = ap.parse_args(argv)
    if a.replot:
        print(replot(a.out))
        return 0
    run(a.out, a.quick, peers=not a.no_peers, cold=not a.no_cold)
    return 0


if __name__ == "__main__":
    sys.exit(main())
