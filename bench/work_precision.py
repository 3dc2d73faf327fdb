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
* explicit methods (rk4, rk45, dop853) need h < ~2e-5 s (docs/model.md §5): they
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


def simulate_scene(scene, name, rtol=None, step=None, horizon=None, rate=100.0,
                   with_samples=False, repeats=1):
    sc = scene if horizon is None else _truncate(scene, horizon)
    walls = []
    for _ in range(repeats):
        r = simulate(sc, integrator=name, rtol=rtol, atol=None if rtol is None else rtol * 1e-3,
                     step_s=step, jacobian=name in ("radau", "bdf", "lsoda", "rosenbrock_w2"),
                     sample_rate_hz=rate)
        walls.append(r.wall_time_s)
    ends = np.array([np.r_[m.pose, m.theta] for m in r.motions])
    cmax = max(m.max_constraint_residual for m in r.motions)
    out = (ends, statistics.median(walls), np.array([r.steps, 0, r.nfev, r.njev, r.nlu]), cmax)
    return out + (r.samples,) if with_samples else out


#: sample columns compared along the trajectory: x, y | theta | theta1, theta2
_TRAJ = ([1, 2], [3], [4, 5])


def traj_errors(samples, ref_samples):
    """Largest error along the trajectory (x, y; θ_obj), on the coarser of the two grids."""
    step = int(round((ref_samples[1, 0] - ref_samples[0, 0]) ** -1
                     / (samples[1, 0] - samples[0, 0]) ** -1))
    R = ref_samples[::max(step, 1)][:len(samples)]
    n = min(len(R), len(samples))
    assert np.allclose(R[:n, 0], samples[:n, 0]), "sample grids differ"
    d = np.abs(samples[:n] - R[:n])
    return float(d[:, _TRAJ[0]].max()), float(d[:, _TRAJ[1]].max())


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
    log(f"  radau reference {w_rad:.1f} s")
    agree = errors(ref_radau, ref)
    log(f"reference: rodas4 rtol 1e-10 ({w_ref:.2f} s) vs radau ({w_rad:.1f} s): "
        f"xy {agree[0]:.1e} m, theta {agree[1]:.1e} rad, joints {agree[2]:.1e} rad")
    # reference samples at the scene's 1 kHz, for the errors along the trajectory
    ends_s, w_refs, _, _, ref_S = simulate_scene(scene, "rodas4", rtol=1e-10, rate=1000.0,
                                                with_samples=True)
    log(f"reference through simulate (rodas4 rtol 1e-10, 1 kHz samples): {w_refs:.1f} s; "
        f"its motion ends differ from the kernel's by {max(errors(ends_s, ref)):.1e}")
    nan2 = (float("nan"), float("nan"))
    # ---- sweeps over the full scene
    for rtol in (1e-3, 1e-4, 1e-5, 1e-6, 1e-7, 1e-8):
        ends, w, c, cm = rodas4_scene(scene, rtol, repeats=5)
        rows.append(("table2", "rodas4 (kernel only)", f"rtol={rtol:g}", *errors(ends, ref),
                     *nan2, cm, w, *c[[2, 3, 4]], T / w))
    for rtol in ((1e-3, 1e-4, 1e-5) if quick else (1e-3, 1e-4, 1e-5, 1e-6)):
        ends, w, c, cm, S = simulate_scene(scene, "rodas4", rtol=rtol, rate=1000.0,
                                           with_samples=True, repeats=5)
        rows.append(("table2", "rodas4 simulate() 1 kHz", f"rtol={rtol:g}", *errors(ends, ref),
                     *traj_errors(S, ref_S), cm, w, *c[[2, 3, 4]], T / w))
        log(f"  rodas4 simulate rtol {rtol:g}: {w * 1e3:.1f} ms")
    sweeps = {"radau": (1e-4, 1e-6), "bdf": (1e-4, 1e-6), "lsoda": (1e-4,)}
    if quick:
        sweeps = {"radau": (1e-4,), "bdf": (1e-4,)}
    for name, tols in sweeps.items():
        for rtol in tols:
            ends, w, c, cm, S = simulate_scene(scene, name, rtol=rtol, with_samples=True)
            rows.append(("table2", name + " (analytic J)", f"rtol={rtol:g}", *errors(ends, ref),
                         *traj_errors(S, ref_S), cm, w, *c[[2, 3, 4]], T / w))
            log(f"  {name} rtol {rtol:g}: {w:.2f} s")
    ends, w, c, cm, S = simulate_scene(scene, "rosenbrock_w2", step=1e-3, with_samples=True)
    rows.append(("table2", "rosenbrock_w2 (analytic J)", "h=1e-3", *errors(ends, ref),
                 *traj_errors(S, ref_S), cm, w, *c[[2, 3, 4]], T / w))
    # ---- explicit methods on a short horizon
    H = 0.1
    ref_h, _, _, _ = rodas4_scene(scene, 1e-10, horizon=H)
    for name, kw in (("rk4", dict(step=1e-5)), ("rk45", dict(rtol=1e-6)),
                     ("dop853", dict(rtol=1e-8))):
        try:
            ends, w, c, cm = simulate_scene(scene, name, horizon=H, **kw)
            rows.append((f"table2[0,{H}s]", name, ", ".join(f"{k}={v:g}" for k, v in kw.items()),
                         *errors(ends, ref_h), *nan2, cm, w, *c[[2, 3, 4]], H / w))
        except Exception as e:  # noqa: BLE001 - reported, not hidden
            log(f"  {name}: {e}")
    # ---- the external-force scene (prescribed joints: OdeSolver integrators only)
    ext = load_scene("external_force")
    Te = ext.duration_s
    e_rt = 1e-9 if quick else 1e-10
    e_ref, w_eref, _, _, e_S = simulate_scene(ext, "radau", rtol=e_rt, with_samples=True)
    e_bdf, _, _, _ = simulate_scene(ext, "bdf", rtol=e_rt)
    e_agree = errors(e_bdf, e_ref)
    log(f"external_force reference: radau rtol {e_rt:g} ({w_eref:.1f} s) vs bdf: "
        f"{max(e_agree):.1e}")
    for name, rtol in (("radau", 1e-4), ("radau", 1e-7), ("bdf", 1e-6)) + \
            (() if quick else (("lsoda", 1e-6), ("bdf", 1e-4))):
        ends, w, c, cm, S = simulate_scene(ext, name, rtol=rtol, with_samples=True)
        rows.append(("external_force", name + " (analytic J)", f"rtol={rtol:g}",
                     *errors(ends, e_ref), *traj_errors(S, e_S), cm, w, *c[[2, 3, 4]], Te / w))
    # ---- what each effect costs: Table II with one effect off (not comparable in error)
    effect_rows = []
    for label, change, name in (("all effects (default)", {}, "rodas4"),
                                ("tangential_deformation off",
                                 {"tangential_deformation": False}, "rodas4"),
                                ("viscosity off", {"viscosity": False}, "rodas4"),
                                ("gravity off", {"gravity": False}, "rodas4"),
                                ("finger_dynamics off (prescribed joints)",
                                 {"finger_dynamics": False, "controller": "none"}, "radau")):
        sc = dataclasses.replace(scene, effects=dataclasses.replace(scene.effects, **change))
        rtol = 1e-4 if name == "rodas4" else 1e-6
        t_w = time.perf_counter()
        try:
            r = simulate(sc, integrator=name, rtol=rtol, jacobian=True)
            outcome = f"ran {r.sim_time_s:.1f} s"
            res = r
        except Exception as e:  # noqa: BLE001 - reported: leaving validity is an outcome
            res = getattr(e, "partial", None)
            d = getattr(e, "diagnosis", None)
            outcome = (f"stopped at t = {d.time_s:.3f} s: {d.quantity} ({d.fingertip})"
                       if d is not None else f"failed: {e}")
        w = time.perf_counter() - t_w
        sim_t = res.sim_time_s if res is not None else 0.0
        effect_rows.append((label, f"{name} rtol={rtol:g}", outcome, w,
                            res.nfev if res else 0, res.njev if res else 0,
                            res.nlu if res else 0, sim_t / w if w > 0 else 0.0))
        log(f"  effect {label}: {w:.3f} s, {outcome}")
    timings = hot_path_timings(scene)
    for k, v in timings.items():
        log(f"  {k}: {v:.1f} us")
    lam, hmax, _ = stability_limits(scene)
    wall_total = time.perf_counter() - t_start
    _write(out_dir, rows, agree, lam, hmax, wall_total, quick, effect_rows=effect_rows,
           timings=timings, e_agree=(e_agree, e_rt))
    return rows


def hot_path_timings(scene, n=2000):
    """Medians (µs): warm equilibrium solve; 1 ms control period; a gripper_sim-like cycle."""
    import math as _m
    from soft_gripper.core.equilibrium import EquilibriumSolver
    from soft_gripper.core.hardware import SimulatedGripper
    out = {}
    for fast_path in (True, False):
        s = EquilibriumSolver(scene.gripper, scene.effects, scene.kappa(), fast=fast_path)
        s.solve(_m.radians(5.0), _m.radians(7.0))
        ts = []
        for k in range(n if fast_path else n // 10):
            a = _m.radians(5.0 + 0.01 * (k % 2))
            t0 = time.perf_counter()
            s.solve(a, _m.radians(7.0))
            ts.append(time.perf_counter() - t0)
        out["warm equilibrium solve (" + ("compiled" if fast_path else "reference")
            + ")"] = 1e6 * statistics.median(ts)
    g = SimulatedGripper(scene)
    g.advance([0.0, 0.0], 1e-3)
    adv, cyc_min, cyc_all = [], [], []
    # a small squeeze held open loop (contact holds for ~0.7 s): restart every 0.5 s
    tau = [0.05, 0.05]
    for k in range(n):
        if k % 500 == 499:
            g.reset()
            g.advance([0.0, 0.0], 1e-3)
        t0 = time.perf_counter()
        g.advance(tau, 1e-3)
        t1 = time.perf_counter()
        g.joint_positions(), g.joint_velocities(), g.applied_torque()
        x, y, th = g.object_pose()
        t2 = time.perf_counter()
        g.contact_wrenches()
        g.full_coordinates()
        t3 = time.perf_counter()
        adv.append(t1 - t0)
        cyc_min.append(t2 - t0)
        cyc_all.append(t3 - t0)
    out["SimulatedGripper.advance, 1 ms period (compiled rosenbrock_w2)"] = 1e6 * statistics.median(adv)
    out["gripper_sim cycle: advance + joint states + pose"] = 1e6 * statistics.median(cyc_min)
    out["gripper_sim cycle: ... + contact wrenches + markers' coordinates (every topic)"] = \
        1e6 * statistics.median(cyc_all)
    return out


HEAD = ("scene", "method", "setting", "err_xy_m", "err_theta_obj_rad", "err_joints_rad",
        "traj_err_xy_m", "traj_err_theta_obj_rad",
        "max_constraint_m", "wall_s", "nfev", "njev", "nlu", "realtime_factor")
W = {k: i for i, k in enumerate(HEAD)}


def _e(v):
    return "—" if v != v else f"{v:.1e}"


def _write(out_dir, rows, agree, lam, hmax, wall_total, quick, effect_rows=(), timings=None,
           e_agree=None):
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
            pts = sorted((r[W["wall_s"]], max(r[4], 1e-16)) for r in rows if r[1] == meth)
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
             f"Command: `.venv/bin/python bench/work_precision.py{' --quick' if quick else ''}`"
             + (" (--quick drops the radau 1e-6, "
                "bdf 1e-6, lsoda rows of Table II and uses rtol 1e-9 for the external_force "
                "reference)" if quick else "")
             + ".  The 2-core machine was shared with other jobs; wall times are medians "
             "where stated, otherwise single runs.", "",
             f"Machine: {platform.machine()}, {os.cpu_count()} cores, "
             f"{platform.processor() or platform.platform()}, Python {sys.version.split()[0]}, "
             f"numpy {np.__version__}.", "",
             "Reference (Table II): compiled Rodas4 at rtol 1e-10 vs scipy Radau (analytic "
             f"Jacobian): they agree to {agree[0]:.1e} m in x, y, {agree[1]:.1e} rad in θ_obj, "
             f"{agree[2]:.1e} rad in the joints at the motion ends.", "",
             "Errors: at the motion ends (x, y; θ_obj; joints) and, where a run samples, the "
             "largest along the trajectory (x, y; θ_obj) over its samples against the "
             "reference's 1 kHz samples (compiled Rodas4 at rtol 1e-10 through `simulate()`).", "",
             "| scene | method | setting | err x,y (m) | err θ_obj (rad) | err joints (rad) | "
             "traj err x,y (m) | traj err θ_obj (rad) | "
             "max constraint (m) | wall (s) | nfev | njev | nlu | × real time |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r[0]} | {r[1]} | {r[2]} | {_e(r[3])} | {_e(r[4])} | {_e(r[5])} | "
                     f"{_e(r[6])} | {_e(r[7])} | {_e(r[8])} | {r[9]:.4f} | {r[10]} | {r[11]} | "
                     f"{r[12]} | {r[13]:.1f} |")
    lines += ["", "`rodas4 (kernel only)`: the compiled loop called directly, motion by motion, no "
              "samples; `rodas4 simulate() 1 kHz`: the named integrator through `simulate()` with "
              "the scene's 1 kHz samples (dense output, all 31 columns), validity checks and "
              "summaries included — what `soft-gripper simulate` costs.  Both medians of 5 runs; "
              "the others single runs of `simulate()` (sampling at 100 Hz).", ""]
    if e_agree is not None:
        (e_agree, e_rt) = e_agree
        lines += [f"external_force (3 s, prescribed joints, a 2 N push): reference scipy Radau "
                  f"at rtol {e_rt:g}, which BDF at the same rtol matches to {max(e_agree):.1e}; "
                  f"trajectory errors on the 100 Hz samples.  rodas4 holds the inputs per "
                  f"segment and needs dynamic fingers, so it does not run this scene.", ""]
    if effect_rows:
        lines += ["## What each effect costs (Table II, one effect off)", "",
                  "| scene variant | integrator | outcome | wall (s) | nfev | njev | nlu | "
                  "× real time |", "|---|---|---|---|---|---|---|---|"]
        for r in effect_rows:
            lines.append(f"| {r[0]} | {r[1]} | {r[2]} | {r[3]:.4f} | {r[4]} | {r[5]} | {r[6]} | "
                         f"{r[7]:.1f} |")
        lines += ["", "Single runs, 1 kHz samples.  Motion 7 lies beyond the fold of minima "
                  "(docs/model.md §8): with every effect on the grasp survives it; with one of them "
                  "off the object creeps out of the closed forms' validity during motion 7 and "
                  "the run stops with the diagnosis shown (docs/model.md §9) — that stop is the "
                  "outcome, not a failure of the integrator.", ""]
    if timings:
        lines += ["## Hot paths (medians)", "", "| what | µs |", "|---|---|"]
        lines += [f"| {k} | {v:.1f} |" for k, v in timings.items()]
        lines += [""]
    lines += ["## Compiled path", "",
              "numba (`cache=True`): the right-hand side and its Jacobian are straight-line "
              "scalar code generated with sympy (`tools/gen_dynamics.py`) that numba compiles "
              "unchanged; it is a plain PyPI wheel; the first compilation (~30–60 s) is paid "
              "once per checkout.  Kernels: `core/generated/fast_kernels.py` (generated by "
              "`tools/gen_fast_kernels.py`: ROS2, Rodas4 with dense output and validity checks), "
              "`core/generated/fast_equilibrium.py` (the equilibrium Newton).  The numpy/scalar code "
              "stays as the readable reference; tests check that both agree.", ""]
    lines += _targets(rows, timings or {})
    lines += ["", "## Left to do", "",
              "* rodas4 for prescribed joints (the external_force scene, `finger_dynamics: "
              "false`): the kernel holds the inputs per segment; the joint ramp needs them "
              "evaluated inside it.",
              "* rodas4 as a `SimulatedGripper`/`gripper_sim` integrator (it uses the compiled "
              "ROS2 at a fixed 1 ms period; `FastPinch.rodas4` over one period would do).",
              "* The gripper_sim cycle above is the model's share; contact wrenches still go "
              "through one Python `evaluate` (~70 µs) and could use `sample_block`."]
    lines += ["",
              f"Stability limits of the explicit methods at the end of motion 1: spectral radius "
              f"of the Jacobian {lam:.3e} s⁻¹, so h_max ≈ "
              + ", ".join(f"{k} {v:.2e} s" for k, v in hmax.items())
              + " (real-axis boundary / spectral radius).", ""]
    path = os.path.join(out_dir, "accuracy.md")
    # the stability-limits section (bench/stability_limits.py) is kept as it is
    kept = ""
    if os.path.exists(path):
        with open(path) as fh:
            old = fh.read()
        b, e = "<!-- stability-limits:begin -->", "<!-- stability-limits:end -->"
        if b in old and e in old:
            kept = old[old.index(b):old.index(e) + len(e)] + "\n"
    with open(path, "w") as fh:
        fh.write("\n".join(lines) + ("\n" + kept if kept else ""))


def _targets(rows, timings):
    """The issue's targets, each with its status, from this run's figures."""
    sim = [r for r in rows if r[1] == "rodas4 simulate() 1 kHz" and r[2] == "rtol=0.0001"]
    out = ["## Targets (issue 4)", ""]
    if sim:
        r = sim[0]
        ok = r[4] < 1e-6 and r[3] < 1e-7 and r[W["realtime_factor"]] >= 100
        out.append(f"* Default integrator (Table II scene: rodas4, rtol 1e-4) through `simulate()` "
                   f"with 1 kHz samples: {r[W['wall_s']] * 1e3:.1f} ms = "
                   f"{r[W['realtime_factor']]:.0f}× real time; motion ends within "
                   f"{r[3]:.1e} m / {r[4]:.1e} rad, whole trajectory within "
                   f"{r[6]:.1e} m / {r[7]:.1e} rad (target 1e-7 m, 1e-6 rad, ≥ 100×): "
                   f"**{'met' if ok else 'missed'}**.")
    eq = timings.get("warm equilibrium solve (compiled)")
    if eq is not None:
        out.append(f"* Warm-started equilibrium solve: {eq:.1f} µs (reference path "
                   f"{timings.get('warm equilibrium solve (reference)', float('nan')):.0f} µs; "
                   f"target < 50 µs): **{'met' if eq < 50 else 'missed'}**.")
    adv = timings.get("SimulatedGripper.advance, 1 ms period (compiled rosenbrock_w2)")
    if adv is not None:
        out.append(f"* One 1 ms control period: {adv:.1f} µs (target < 100 µs): "
                   f"**{'met' if adv < 100 else 'missed'}**.")
    cyc = [v for k, v in timings.items() if k.startswith("gripper_sim cycle: ...")]
    if cyc:
        out.append(f"* A gripper_sim-like cycle with every topic's numbers (advance, joint states, "
                   f"pose, contact wrenches from one Python `evaluate`, markers' coordinates): "
                   f"{cyc[0]:.1f} µs (target < 300 µs): **{'met' if cyc[0] < 300 else 'missed'}**"
                   f" — the model's share; ROS message building and publishing come on top "
                   f"and are measured by the node benchmarks.")
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--out", default="docs")
    ap.add_argument("--quick", action="store_true", help="fewer settings, looser radau check")
    a = ap.parse_args(argv)
    run(a.out, a.quick)
    return 0


if __name__ == "__main__":
    sys.exit(main())
