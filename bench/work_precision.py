"""Work–precision benchmark of the pinch integrators (issue 4).

    .venv/bin/python bench/work_precision.py [--quick] [--out docs]
    soft-gripper bench accuracy [--quick] [--out docs]

Table II scene (8 s, PID, velocity-level rolling as in the paper):

* reference: compiled Rodas4 at rtol 1e-10 and scipy Radau at rtol 1e-8 with
  the analytic Jacobian; their agreement at the motion ends is reported and
  bounds every error below it;
* each method over a sweep of tolerances / steps: error at the 8 motion ends
  (x, y, θ_obj, θ₁, θ₂ against the reference), largest constraint residual,
  wall time, nfev / njev / nlu, real-time factor;
* explicit methods (rk4, rk45, dop853) need h < ~2e-5 s (MODEL.md §5): they
  run a 0.1 s horizon of motion 1 only and are compared there against the
  compiled Rodas4 at rtol 1e-10 on the same horizon;
* the stability limit of each explicit method from the spectrum of the
  analytic Jacobian at the end of motion 1.

Writes ``work_precision.csv``, ``work_precision.png`` and ``accuracy.md`` into
``--out``.
"""
from __future__ import annotations

import argparse
import csv
import dataclasses
import os
import platform
import statistics
import sys
import time

import numpy as np

from soft_gripper.core import fast
from soft_gripper.core.dynamics import Inputs
from soft_gripper.core.kinematics import constraints
from soft_gripper.core.simulation import build_system, simulate
from soft_gripper.io.scene_files import load_scene

#: real-axis stability boundaries |h λ| of the explicit methods
#: (Hairer–Nørsett–Wanner I, §IV.2: RK4 2.785; DOPRI5 ≈ 3.31; DOP853 ≈ 6.0)
EXPLICIT_BOUND = {"rk4": 2.785, "rk45": 3.31, "dop853": 6.0}


def rodas4_scene(scene, rtol, horizon=None, repeats=1):
    """Compiled Rodas4 through the scene's motions: (ends (k, 5), wall, counters, max|C|)."""
    system = build_system(scene)
    fp = fast.FastPinch(system)
    starts = scene.motion_starts()
    walls = []
    for _ in range(repeats):
        t_w = time.perf_counter()
        y = system.state_from_full(scene.initial_q())
        inp = Inputs()
        ends, cnt, h, cmax = [], np.zeros(5, int), 1e-5, 0.0
        for k, m in enumerate(scene.motions):
            t0, t1 = starts[k], starts[k] + m.duration_s
            if horizon is not None:
                if t0 >= horizon:
                    break
                t1 = min(t1, horizon)
            inp.theta_d = np.asarray(m.theta_d, float)
            U, G = fp.vectors(t0, inp)
            y, _, c, h, st = fp.rodas4(t0, t1, y, U, G, rtol, rtol * 1e-3, h0=h)
            if st != 0:
                raise RuntimeError(f"rodas4 failed (status {st}) in motion {k + 1}")
            cnt += c
            ends.append(np.r_[y[:3], y[3:5]])
        walls.append(time.perf_counter() - t_w)
    q9, qd9, _ = system.full(0.0, y, inp)
    C, _, _, _ = constraints(system.params, q9, qd9, system.kappa)
    cmax = float(np.max(np.abs(C)))
    return np.array(ends), statistics.median(walls), cnt, cmax


def simulate_scene(scene, name, rtol=None, step=None, horizon=None):
    sc = scene if horizon is None else _truncate(scene, horizon)
    r = simulate(sc, integrator=name, rtol=rtol, atol=None if rtol is None else rtol * 1e-3,
                 step_s=step, jacobian=name in ("radau", "bdf", "lsoda", "ros2"),
                 sample_rate_hz=100.0)
    ends = np.array([np.r_[m.pose, m.theta] for m in r.motions])
    cmax = max(m.max_constraint_residual for m in r.motions)
    return ends, r.wall_time_s, np.array([r.steps, 0, r.nfev, r.njev, r.nlu]), cmax


def _truncate(scene, horizon):
    m0 = dataclasses.replace(scene.motions[0], duration_s=horizon)
    return dataclasses.replace(scene, motions=(m0,) if isinstance(scene.motions, tuple) else [m0])


def errors(ends, ref):
    d = np.abs(ends - ref[:len(ends)])
    return float(d[:, :2].max()), float(d[:, 2].max()), float(d[:, 3:].max())


def stability_limits(scene):
    system = build_system(scene)
    fp = fast.FastPinch(system)
    inp = Inputs(theta_d=np.asarray(scene.motions[0].theta_d, float))
    y = system.state_from_full(scene.initial_q())
    U, G = fp.vectors(0.0, inp)
    y, _, _, _, _ = fp.rodas4(0.0, scene.motions[0].duration_s, y, U, G, 1e-8, 1e-11)
    ev = np.linalg.eigvals(system.jacobian(1.0, y, inp))
    lam = float(np.max(np.abs(ev)))
    return lam, {k: b / lam for k, b in EXPLICIT_BOUND.items()}, ev


def run(out_dir="docs", quick=False, log=print):
    os.makedirs(out_dir, exist_ok=True)
    scene = load_scene("table2")
    T = scene.duration_s
    rows = []
    t_start = time.perf_counter()
    # ---- reference
    ref, w_ref, _, _ = rodas4_scene(scene, 1e-10)
    ref_radau, w_rad, c_rad, _ = simulate_scene(scene, "radau", rtol=1e-8 if not quick else 1e-7)
    agree = errors(ref_radau, ref)
    log(f"reference: rodas4 rtol 1e-10 ({w_ref:.2f} s) vs radau ({w_rad:.1f} s): "
        f"xy {agree[0]:.1e} m, theta {agree[1]:.1e} rad, joints {agree[2]:.1e} rad")
    # ---- sweeps over the full scene
    for rtol in (1e-3, 1e-4, 1e-5, 1e-6, 1e-7, 1e-8):
        ends, w, c, cm = rodas4_scene(scene, rtol, repeats=5)
        rows.append(("table2", "rodas4 (compiled)", f"rtol={rtol:g}", *errors(ends, ref), cm, w,
                     *c[[2, 3, 4]], T / w))
    sweeps = {"radau": (1e-4, 1e-6), "bdf": (1e-4, 1e-6), "lsoda": (1e-4,)}
    if quick:
        sweeps = {"radau": (1e-4,), "bdf": (1e-4,)}
    for name, tols in sweeps.items():
        for rtol in tols:
            ends, w, c, cm = simulate_scene(scene, name, rtol=rtol)
            rows.append(("table2", name + " (analytic J)", f"rtol={rtol:g}", *errors(ends, ref),
                         cm, w, *c[[2, 3, 4]], T / w))
            log(f"  {name} rtol {rtol:g}: {w:.2f} s")
    ends, w, c, cm = simulate_scene(scene, "ros2", step=1e-3)
    rows.append(("table2", "ros2 (analytic J)", "h=1e-3", *errors(ends, ref), cm, w,
                 *c[[2, 3, 4]], T / w))
    # ---- explicit methods on a short horizon
    H = 0.1
    ref_h, _, _, _ = rodas4_scene(scene, 1e-10, horizon=H)
    for name, kw in (("rk4", dict(step=1e-5)), ("rk45", dict(rtol=1e-6)),
                     ("dop853", dict(rtol=1e-8))):
        try:
            ends, w, c, cm = simulate_scene(scene, name, horizon=H, **kw)
            rows.append((f"table2[0,{H}s]", name, ", ".join(f"{k}={v:g}" for k, v in kw.items()),
                         *errors(ends, ref_h), cm, w, *c[[2, 3, 4]], H / w))
        except Exception as e:  # noqa: BLE001 - reported, not hidden
            log(f"  {name}: {e}")
    lam, hmax, _ = stability_limits(scene)
    wall_total = time.perf_counter() - t_start
    _write(out_dir, rows, agree, lam, hmax, wall_total, quick)
    return rows


HEAD = ("scene", "method", "setting", "err_xy_m", "err_theta_obj_rad", "err_joints_rad",
        "max_constraint_m", "wall_s", "nfev", "njev", "nlu", "realtime_factor")


def _write(out_dir, rows, agree, lam, hmax, wall_total, quick):
    with open(os.path.join(out_dir, "work_precision.csv"), "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(HEAD)
        w.writerows(rows)
    try:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
        fig, ax = plt.subplots(figsize=(7, 5))
        for meth in dict.fromkeys(r[1] for r in rows):
            pts = sorted((r[7], max(r[4], 1e-16)) for r in rows if r[1] == meth)
            ax.loglog([p[0] for p in pts], [p[1] for p in pts], "o-", label=meth)
        ax.axhline(1e-6, color="k", lw=0.5, ls="--")
        ax.set_xlabel("wall time (s)")
        ax.set_ylabel("max |θ_obj error| at motion ends (rad)")
        ax.set_title("Table II work–precision (explicit methods: 0.1 s horizon)")
        ax.legend(fontsize=8)
        fig.tight_layout()
        fig.savefig(os.path.join(out_dir, "work_precision.png"), dpi=110)
    except ImportError:
        pass
    lines = ["# Accuracy and cost of the integrators", "",
             "Generated by `bench/work_precision.py` (`soft-gripper bench accuracy`"
             f"{' --quick' if quick else ''}); total bench wall time {wall_total:.0f} s.", "",
             f"Machine: {platform.machine()}, {os.cpu_count()} cores, "
             f"{platform.processor() or platform.platform()}, Python {sys.version.split()[0]}, "
             f"numpy {np.__version__}.", "",
             "Reference (Table II): compiled Rodas4 at rtol 1e-10 vs scipy Radau (analytic "
             f"Jacobian): they agree to {agree[0]:.1e} m in x, y, {agree[1]:.1e} rad in θ_obj, "
             f"{agree[2]:.1e} rad in the joints at the motion ends.", "",
             "| scene | method | setting | err x,y (m) | err θ_obj (rad) | err joints (rad) | "
             "max constraint (m) | wall (s) | nfev | njev | nlu | × real time |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r[0]} | {r[1]} | {r[2]} | {r[3]:.1e} | {r[4]:.1e} | {r[5]:.1e} | "
                     f"{r[6]:.1e} | {r[7]:.4f} | {r[8]} | {r[9]} | {r[10]} | {r[11]:.1f} |")
    lines += ["", "Wall times of the compiled Rodas4 are medians of 5 runs; the others single "
              "runs of `simulate()` (sampling at 100 Hz, validity checks included).", "",
              f"Stability limits of the explicit methods at the end of motion 1: spectral radius "
              f"of the Jacobian {lam:.3e} s⁻¹, so h_max ≈ "
              + ", ".join(f"{k} {v:.2e} s" for k, v in hmax.items())
              + " (real-axis boundary / spectral radius).", ""]
    with open(os.path.join(out_dir, "accuracy.md"), "w") as fh:
        fh.write("\n".join(lines))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--out", default="docs")
    ap.add_argument("--quick", action="store_true", help="fewer settings, looser radau check")
    a = ap.parse_args(argv)
    run(a.out, a.quick)
    return 0


if __name__ == "__main__":
    sys.exit(main())
