"""The Table II pinch on MuJoCo: the peer a user would pick instead (issue 10).

Optional: ``pip install -e '.[peers]'`` (PyPI ``mujoco``); importing this
module without it raises ImportError, and ``bench/work_precision.py`` skips
the peer with that reason.

The model is written the way a MuJoCo user would write a soft pad, from the
scene's own parameters (:func:`mjcf`, one source of numbers):

* the object: a box of width ``W_obj`` (mass ``m``, inertia ``I_obj`` about
  z) on planar joints (slide x, slide y, hinge z), gravity along −y;
* each finger: a hinge at (±W_fi, 0) with inertia ``I_f`` about its axis and
  its centre of mass on the axis, a sphere of radius ``a`` (the
  hemispherical pad) at (∓d_fi, L) from the joint;
* the controller: the paper's PID, as MuJoCo users write it: a ``position``
  actuator (kp, kv = kd, force limit u_max; its velocity term is implicit
  in ``implicitfast``) and the integral term ki·∫e applied once per 1 ms
  sample through ``qfrc_applied``;
* the contact: soft, ``solref = (timeconst, 1)``, ``solimp = (0.95, 0.99,
  0.01, 0.5, 2)`` (the impedance rising over the first 10 mm: a stiffening
  pad), elliptic friction cones (``condim 3``, μ = 1).  ``timeconst`` is
  tuned once (:func:`tune`) so that the pad's penetration at the end of
  motion 1 equals the model's normal deformation dn there.

On the whole Table II the object is lost at motion 2 (see :func:`sweep`); the
peer's curve is therefore measured on Table II's motion 1.

What it cannot represent: the pad is a point contact whose force grows with
penetration only.  The parallel distributed model's back-plate moment (the
elastic moment of the pad's deformation about the contact, which depends on
the finger–object angle θp and is what orients the object in the paper's
Fig. 14) and its tangential deformation dt (a tangential spring; MuJoCo's
friction is a velocity-level constraint that creeps under a sustained load)
have no counterpart.  So θ_obj is set by the contact points' geometry and
friction alone; its error against this package's reference is a modelling
error, not an integration error, and it does not shrink with the time step.
"""

from __future__ import annotations

import math
import time

import mujoco  # noqa: F401  (ImportError here: the extra is absent)
import numpy as np

#: the pad's impedance (MuJoCo ``solimp``): dmin, dmax, width (m), midpoint, power
SOLIMP = (0.95, 0.99, 0.01, 0.5, 2.0)
FRICTION = 1.0
#: friction rows' time constant (s): stiff, so that the grasp does not creep
#: (MuJoCo's friction is a velocity-level constraint); at least 2 dt (refsafe)
SOLREF_FRICTION = 0.002
#: frictional-to-normal impedance ratio: MuJoCo's advice against slip with elliptic cones
IMPRATIO = 10
#: samples per second (the reference's grid)
RATE_HZ = 1000
INTEGRATORS = {"euler": "Euler", "implicitfast": "implicitfast", "rk4": "RK4"}
#: the step of the whole-Table-II check (stable for every integrator)
LOSS_CHECK_DT = 6.25e-5


def mjcf(scene, timeconst: float, dt: float, integrator: str, dampratio: float = 1.0) -> str:
    """The MJCF of the pinch, every number from ``scene``."""
    p, g = scene.gripper, scene.pid
    w = 0.5 * p.W_obj
    umax = g.u_clamp if math.isfinite(g.u_clamp) else 1e6
    pad = f'type="sphere" size="{p.a}"'
    contact = (
        f'condim="3" friction="{FRICTION} {FRICTION} 0 0 0" solref="{timeconst} {dampratio}" '
        f'solreffriction="{SOLREF_FRICTION} 1" '
        f'solimp="{" ".join(str(v) for v in SOLIMP)}"'
    )
    fin = f'<inertial pos="0 0 0" mass="0.01" diaginertia="{p.I_f / 2} {p.I_f / 2} {p.I_f}"/>'
    return f"""<mujoco model="soft_gripper_pinch">
  <option timestep="{dt}" integrator="{INTEGRATORS[integrator]}" cone="elliptic" impratio="{IMPRATIO}"
          gravity="0 {-p.g} 0"/>
  <worldbody>
    <body name="object" pos="0 {scene.initial_pose[1]} 0">
      <joint name="ox" type="slide" axis="1 0 0"/>
      <joint name="oy" type="slide" axis="0 1 0"/>
      <joint name="oth" type="hinge" axis="0 0 1"/>
      <inertial pos="0 0 0" mass="{p.m}" diaginertia="{p.I_obj} {p.I_obj} {p.I_obj}"/>
      <geom name="box" type="box" size="{w} 0.03 0.02" contype="0" conaffinity="0"/>
    </body>
    <body name="finger1" pos="{p.W_fi} 0 0">
      <joint name="th1" type="hinge" axis="0 0 1"/>
      {fin}
      <geom name="pad1" pos="{-p.d_fi} {p.L} 0" {pad} contype="0" conaffinity="0"/>
    </body>
    <body name="finger2" pos="{-p.W_fi} 0 0">
      <joint name="th2" type="hinge" axis="0 0 -1"/>
      {fin}
      <geom name="pad2" pos="{p.d_fi} {p.L} 0" {pad} contype="0" conaffinity="0"/>
    </body>
  </worldbody>
  <contact>
    <pair geom1="pad1" geom2="box" {contact}/>
    <pair geom1="pad2" geom2="box" {contact}/>
  </contact>
  <actuator>
    <position name="u1" joint="th1" kp="{g.p}" kv="{g.d}" forcelimited="true"
              forcerange="{-umax} {umax}"/>
    <position name="u2" joint="th2" kp="{g.p}" kv="{g.d}" forcelimited="true"
              forcerange="{-umax} {umax}"/>
  </actuator>
</mujoco>
"""


def run(scene, timeconst, dt, integrator, t_end=None, dampratio=1.0):
    """Integrate the schedule; samples (n, 6): t, x, y, θ_obj, penetration 1, 2; wall (s)."""
    import mujoco

    m = mujoco.MjModel.from_xml_string(mjcf(scene, timeconst, dt, integrator, dampratio))
    d = mujoco.MjData(m)
    g = scene.pid
    per = int(round(1.0 / (RATE_HZ * dt)))
    if abs(per * dt * RATE_HZ - 1.0) > 1e-9:
        raise ValueError(f"dt = {dt:g} s must divide the 1 ms sample period")
    T = scene.duration_s if t_end is None else t_end
    n = int(round(T * RATE_HZ))
    # the set-point of every sample period, looked up once
    starts = scene.motion_starts()
    tk = np.arange(n) / RATE_HZ
    mi = np.clip(np.searchsorted(starts, tk + 1e-12, side="right") - 1, 0, len(starts) - 1)
    thd = np.array([scene.motions[i].theta_d for i in mi], float)
    pad1, pad2 = (mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, f"pad{i}") for i in (1, 2))
    out = np.empty((n + 1, 6))
    z = np.zeros(2)
    imax = g.i_clamp if math.isfinite(g.i_clamp) else math.inf
    y0 = scene.initial_pose[1]

    def record(k):
        nc = d.ncon
        pen1 = pen2 = 0.0
        if nc:
            dist, geom = d.contact.dist[:nc], d.contact.geom[:nc]
            for j in range(nc):
                if geom[j, 0] == pad1 or geom[j, 1] == pad1:
                    pen1 = max(pen1, -dist[j])
                elif geom[j, 0] == pad2 or geom[j, 1] == pad2:
                    pen2 = max(pen2, -dist[j])
        q = d.qpos
        out[k] = (d.time, q[0], y0 + q[1], q[2], pen1, pen2)

    mujoco.mj_forward(m, d)
    record(0)
    t_w = time.perf_counter()
    for k in range(n):
        d.ctrl[:] = thd[k]
        e = d.qpos[3:5] - thd[k]
        d.qfrc_applied[3:5] = -g.i * z
        mujoco.mj_step(m, d, nstep=per)
        z = np.clip(z + e / RATE_HZ, -imax, imax)
        record(k + 1)
    if not np.all(np.isfinite(out)):
        raise FloatingPointError("the state became non-finite")
    return out, time.perf_counter() - t_w


def tune(scene, target_dn, dt=2.5e-4, log=print):
    """``timeconst`` whose penetration at the end of motion 1 equals ``target_dn`` (bisection)."""
    t1 = scene.motions[0].duration_s
    lo, hi = math.log(0.005), math.log(0.3)
    pen = None
    for _ in range(10):
        mid = 0.5 * (lo + hi)
        S, _ = run(scene, math.exp(mid), dt, "implicitfast", t_end=t1)
        pen = 0.5 * (S[-1, 4] + S[-1, 5])
        if pen > target_dn:  # too soft
            hi = mid
        else:
            lo = mid
    tc = math.exp(0.5 * (lo + hi))
    log(
        f"  mujoco: timeconst {tc:.4g} s gives a penetration of {pen * 1e3:.3f} mm at "
        f"t = {t1:g} s (model dn {target_dn * 1e3:.3f} mm)"
    )
    return tc, pen


def grasp_lost_at(S, t_min=0.05):
    """The first sample time after ``t_min`` at which a pad has no contact, or None."""
    k = np.nonzero((S[:, 0] > t_min) & ((S[:, 4] <= 0.0) | (S[:, 5] <= 0.0)))[0]
    return float(S[k[0], 0]) if len(k) else None


def sweep(scene, ref, full_scene, problem, quick=False, log=print):
    """Time step × integrator sweep on ``scene`` (Table II's motion 1): (Runs, info).

    Also runs the whole Table II (``full_scene``) once per integrator and
    reports when the grasp is lost.
    """
    from work_precision import Run  # the bench's record type

    k1 = int(round(scene.motions[0].duration_s * RATE_HZ))
    if len(ref.samples) <= k1:
        raise ValueError("the reference does not reach the end of motion 1")
    # the reference's normal deformation at the end of motion 1 (columns dn1, dn2: 6, 7)
    target = 0.5 * (ref.samples[k1, 6] + ref.samples[k1, 7]) if ref.samples.shape[1] > 7 else None
    if target is None:
        raise ValueError("the reference run needs its dn columns")
    tc, pen = tune(scene, target, log=log)
    steps = (1e-3, 2.5e-4, 6.25e-5) if quick else (1e-3, 5e-4, 2.5e-4, 1.25e-4, 6.25e-5)
    runs = []
    starts = scene.motion_starts()
    ends_idx = [int(round((s + mo.duration_s) * RATE_HZ)) for s, mo in zip(starts, scene.motions)]
    for integ in ("euler", "implicitfast", "rk4"):
        for dt in steps:
            name, setting = f"mujoco {integ}", f"dt={dt:g}"
            walls, S = [], None
            try:
                for _ in range(1 if quick else 3):
                    S, w = run(scene, tc, max(dt, 0), integ)
                    walls.append(w)
            except (FloatingPointError, ValueError) as e:
                log(f"  {name} {setting}: {e}")
                runs.append(Run(problem, name, setting, [], status=f"failed: {e}"))
                continue
            t_lost = grasp_lost_at(S)
            if t_lost is not None:
                why = f"lost the object at t = {t_lost:.3f} s"
                log(f"  {name} {setting}: {why}")
                runs.append(Run(problem, name, setting, walls, status=why))
                continue
            # motion-end pose; the joints are not compared (θ1, θ2 in MuJoCo are
            # positions of the actuated hinges too, but kept out: NaN)
            ends = np.column_stack([S[ends_idx, 1:4], np.full((len(ends_idx), 2), np.nan)])
            runs.append(
                Run(
                    problem,
                    name,
                    setting,
                    walls,
                    ends,
                    S[:, :4],
                    (0, 0, 0, int(round(scene.duration_s / dt))),
                    "ok",
                    scene.duration_s,
                )
            )
            log(f"  {name} {setting}: {statistics_median(walls):.3f} s")
    lost = {}
    for integ in ("euler", "implicitfast", "rk4"):
        try:
            S, _ = run(full_scene, tc, LOSS_CHECK_DT, integ)
            lost[integ] = grasp_lost_at(S)
        except FloatingPointError as e:
            lost[integ] = f"failed: {e}"
    log(f"  mujoco on the whole Table II (dt {LOSS_CHECK_DT:g}): grasp lost at {lost}")
    ok = [r for r in runs if r.status == "ok" and r.method == "mujoco implicitfast"]
    best = ok[-1] if ok else None
    compare = (
        None
        if best is None
        else dict(
            setting=best.setting, mujoco=best.ends[:, :3].copy(), reference=ref.ends[:, :3].copy()
        )
    )
    lost_txt = "; ".join(
        f"{k}: " + (f"t = {v:.3f} s" if isinstance(v, float) else "never" if v is None else v)
        for k, v in lost.items()
    )
    note = (
        f"**On the whole Table II MuJoCo loses the object** (a pad leaves contact; dt "
        f"{LOSS_CHECK_DT:g} s, where all three integrators are stable; {lost_txt}): at the "
        f"step to (20, −10)° of motion 2 the retracting finger separates from the box and "
        f"the object falls — the model's contact "
        f"is bilateral (dn is a coordinate; opening is a validity stop, docs/model.md §9) and "
        f"its pads carry a moment, a point contact neither.  So the peer runs on Table "
        f"II's motion 1 (panel d), the step to 6° and the settling of the grasp that it "
        f"is tuned to.  Euler and RK4 lose it already in motion 1 at the larger steps "
        f"(rows 'lost the object'): the position actuator's velocity feedback kv = kd = "
        f"{scene.pid.d:g} N·m·s/rad on the small finger inertia is explicit in them and "
        f"unstable there; implicitfast integrates it implicitly.  "
        f"MuJoCo {mujoco.__version__} (`bench/peers/mujoco_pinch.py`; MJCF from the scene's "
        f"parameters): the pads are spheres with soft contacts (solref = ({tc:.4g} s, 1), "
        f"timeconst tuned once so that the penetration at the end of motion 1 is "
        f"{pen * 1e3:.3f} mm against the model's dn = {target * 1e3:.3f} mm; solimp "
        f"{SOLIMP}; elliptic cones, μ = {FRICTION}); PID as a position actuator (kp, kv = "
        f"kd) plus ki·∫e through qfrc_applied per 1 ms.  Its errors are against this "
        f"package's reference and are *model* errors: a point contact has no back-plate "
        f"moment and no tangential deformation, so θ_obj follows the contact geometry and "
        f"friction only, and the gap does not close with the step; in x, y it is the "
        f"linear soft contact against the pad's F ∝ dn² law.  The MuJoCo joints are not "
        f"compared (—)."
    )
    return runs, dict(
        note=note, timeconst=tc, penetration=pen, target=target, compare=compare, lost=lost
    )


def statistics_median(v):
    return float(np.median(v))
