"""``soft-gripper``: the package's command line (no ROS needed for simulate/predict).

Subcommands::

    soft-gripper simulate SCENE.yaml [--out run.csv] [--integrator NAME] [--rtol X] [--step S]
                              [--jacobian analytic|finite-difference] [--json]
    soft-gripper predict --angles-deg A B [--scene SCENE] [--json]
    soft-gripper sweep SPEC.yaml [--workers N | --scheduler ADDRESS] --out DIR [--json] [--resume]
    soft-gripper demo | record | plot | bag-info | bench | urdf | identify   (registered by their modules)

``main()`` only parses arguments; the work is in the core and io modules.
Exit codes: 0 success, 1 the model left its validity (diagnosis printed),
2 bad input (a refused scene, an unknown integrator, ...).
"""

from __future__ import annotations

import argparse
import importlib
import json
import math
import os
import sys
import time

# Start-up matters here: a command imports only what it uses (scipy, numba,
# rclpy stay out of ``--help``, ``predict`` and ``simulate`` with the
# default integrator; docs/startup.md has the figures).

EXIT_OK, EXIT_INVALID, EXIT_USAGE = 0, 1, 2

#: modules that add subcommands with ``add_parser(s)(subparsers)``, if present
_PLUGINS = (
    ("soft_gripper.demo", "add_parser"),
    ("soft_gripper.bag_commands", "add_parsers"),
    ("soft_gripper.bench_commands", "add_parsers"),
    ("soft_gripper.description", "add_parser"),
    ("soft_gripper.identify.command", "add_parser"),
)


def _fmt_motion_table(result) -> str:
    head = (
        f"{'motion':>6} {'desired (deg)':>16} {'reached (deg)':>18} {'offset (deg)':>16} "
        f"{'x (mm)':>9} {'y (mm)':>9} {'theta (deg)':>11} {'settle (s)':>10} "
        f"{'max |C| (m)':>11} {'min lamH (N)':>12} {'tension':>13}"
    )
    lines = [head]
    for m in result.motions:
        d = [math.degrees(v) for v in m.desired]
        r = [math.degrees(v) for v in m.theta]
        lines.append(
            f"{m.index:>6} {d[0]:>7.2f} {d[1]:>8.2f} {r[0]:>8.3f} {r[1]:>9.3f} "
            f"{r[0] - d[0]:>7.3f} {r[1] - d[1]:>8.3f} {m.pose[0] * 1e3:>9.4f} "
            f"{m.pose[1] * 1e3:>9.4f} {math.degrees(m.pose[2]):>11.4f} "
            f"{_fmt_settle(m):>10} {m.max_constraint_residual:>11.2e} "
            f"{m.min_normal_force:>12.3f} {_fmt_tension(m):>13}"
        )
    return "\n".join(lines)


def _fmt_release(result) -> str:
    """The release line under the table (``on_grasp_loss: release``)."""
    from .core.validity import grasp_loss_cause

    r = result.release
    dropped = [m.index for m in result.motions if m.dropped]
    if r.landing_time_s <= result.sim_time_s + 1e-12:
        floor = f"on the floor (y = {r.floor_y_m * 1e3:.1f} mm) from t = {r.landing_time_s:.4f} s"
    elif math.isfinite(r.landing_time_s):
        floor = f"falling at the end (it would reach the floor at t = {r.landing_time_s:.4f} s)"
    else:
        floor = "never reaching the floor (no gravity, not moving down)"
    return (
        f"object released at t = {r.t_s:.6f} s in motion {r.motion}: "
        f"{grasp_loss_cause(r.cause)}; {floor}; motions after it report the fingers"
        + (f" (dropped at the end of motion {', '.join(map(str, dropped))})" if dropped else "")
    )


def _fmt_settle(m) -> str:
    return f"{m.settle_time_s:.3f}" if m.settled else "not settled"


def _fmt_tension(m) -> str:
    return f"{m.tension_fingertip} {m.tension_duration_s * 1e3:.3g} ms" if m.tension else "-"


def _warn_tension(result) -> None:
    """One stderr line per motion whose fingertip pulled on the object (policy ``warn``)."""
    pol = result.scene.tension
    for m in result.motions:
        if m.tension:
            print(
                f"soft-gripper: warning: motion {m.index}: the {m.tension_fingertip} "
                f"fingertip pulls on the object (normal force down to "
                f"{m.min_normal_force:.3f} N, below -{pol.tolerance_N:g} N for "
                f"{m.tension_duration_s * 1e3:.3g} ms): a real fingertip would separate "
                f"(validity.tension.policy: stop ends the run here)",
                file=sys.stderr,
            )


def process_age_s():
    """Seconds since this process started (Linux ``/proc``, ±10 ms), or None elsewhere."""
    try:
        with open("/proc/self/stat") as fh:
            fields = fh.read().rsplit(")", 1)[1].split()
        start = int(fields[19]) / os.sysconf("SC_CLK_TCK")  # field 22: starttime
        return max(time.clock_gettime(time.CLOCK_BOOTTIME) - start, 0.0)
    except (OSError, ValueError, IndexError, AttributeError):
        return None


def _load_scene(name):
    """The scene, or None after printing why it was refused."""
    from .core.scene import SceneError
    from .io.scene_files import load_scene

    try:
        return load_scene(name)
    except (SceneError, FileNotFoundError) as e:
        print(f"soft-gripper: scene refused: {e}", file=sys.stderr)
        return None


def cmd_simulate(args) -> int:
    from .core.simulation import simulate
    from .core.validity import SimulationError
    from .io.results import press_table, write_csv

    scene = _load_scene(args.scene)
    if scene is None:
        return EXIT_USAGE
    if scene.kind == "fingertip_press":
        table = press_table(scene)
        print(json.dumps(table, indent=2) if args.json else table["text"])
        return EXIT_OK
    from .core import fast
    from .core.integrators import resolve_settings

    try:
        # the integrator settings, resolved once (scene, then these options) and passed on
        settings = resolve_settings(
            args.integrator,
            args.rtol,
            None,
            args.step,
            args.jacobian,
            scene=scene.integrator,
            where="--integrator",
        )
    except ValueError as e:
        print(f"soft-gripper: {e}", file=sys.stderr)
        return EXIT_USAGE
    # the kernels are loaded before the run, so that its wall time is the integration's
    kernel_load_s = fast.preload(scene.effects, settings)
    startup_s = process_age_s()
    try:
        result = simulate(scene, settings, on_grasp_loss=args.on_grasp_loss)
    except ValueError as e:
        print(f"soft-gripper: {e}", file=sys.stderr)
        return EXIT_USAGE
    except SimulationError as e:
        print(f"soft-gripper: {scene.source}: the run stopped: {e.diagnosis}", file=sys.stderr)
        if args.out and e.partial is not None:
            write_csv(e.partial, args.out)
            print(f"soft-gripper: samples up to the stop written to {args.out}", file=sys.stderr)
        if args.json:
            # the partial run's summary (integrator, Jacobian, counters up to the stop), if any
            out = e.partial.to_json() if e.partial is not None else {"scene": scene.name}
            out["diagnosis"] = e.diagnosis.to_json()
            print(json.dumps(out, indent=2))
        return EXIT_INVALID
    if args.out:
        write_csv(result, args.out)
    _warn_tension(result)
    if args.json:
        out = result.to_json()
        out["timing"] = {
            "startup_s": startup_s,
            "kernel_load_s": kernel_load_s,
            "integration_wall_s": result.wall_time_s,
            "process_s": process_age_s(),
        }
        print(json.dumps(out, indent=2))
    else:
        print(
            f"scene {scene.name} ({scene.source}); integrator {result.integrator}; "
            f"state size {result.system.ny} ({', '.join(result.system.coordinate_names)}); "
            f"{result.sim_time_s:.3f} s simulated in {result.wall_time_s:.3f} s wall"
        )
        print(_fmt_motion_table(result))
        if result.release is not None:
            print(_fmt_release(result))
        if args.out:
            print(f"samples written to {args.out}")
    return EXIT_OK


def cmd_predict(args) -> int:
    from .core.equilibrium import EquilibriumSolver, NoEquilibrium

    scene = _load_scene(args.scene)
    if scene is None:
        return EXIT_USAGE
    a, b = args.angles_deg
    lo, hi = (math.degrees(v) for v in scene.joint_limits)
    for name, v in (("theta1", a), ("theta2", b)):
        if not (math.isfinite(v) and lo <= v <= hi):
            print(
                f"soft-gripper: --angles-deg {name} = {v}: outside the joint limits "
                f"[{lo:g}, {hi:g}] deg of {scene.source}",
                file=sys.stderr,
            )
            return EXIT_USAGE
    # one solve: the reference (numpy) Newton takes ~0.3 ms, loading the compiled
    # one (numba) ~0.3-0.5 s; both agree to rounding (test/core/test_equilibrium_fast.py)
    solver = EquilibriumSolver(
        scene.gripper, scene.effects, scene.kappa(), initial_pose=scene.initial_pose, fast=False
    )
    try:
        r = solver.solve(math.radians(a), math.radians(b))
    except NoEquilibrium as e:
        if args.json:
            out = {
                "converged": False,
                "error": str(e),
                "quantity": e.quantity,
                "fingertip": e.fingertip,
            }
            out.update(_refusal_details(e))
            print(json.dumps(out, indent=2))
        print(f"soft-gripper: {e}", file=sys.stderr)
        return EXIT_INVALID
    if args.json:
        print(json.dumps(r.to_json(), indent=2))
    else:
        print(
            f"joint angles {a:g}, {b:g} deg ({scene.name}): {r.stability}"
            f"{'' if r.is_grasp else ' -- NOT a grasp (the joints cannot hold it)'}"
        )
        print(
            f"  x = {r.x * 1e3:.6f} mm, y = {r.y * 1e3:.6f} mm, "
            f"theta_obj = {math.degrees(r.theta):.6f} deg"
        )
        print(
            f"  dn = {r.dn[0] * 1e3:.5f}, {r.dn[1] * 1e3:.5f} mm; "
            f"dt = {r.dt[0] * 1e3:.5f}, {r.dt[1] * 1e3:.5f} mm; "
            f"normal force {r.normal_force[0]:.4f}, {r.normal_force[1]:.4f} N"
        )
        print(f"  {r.iterations} iterations ({r.method}), residual {r.residual:.2e}")
    return EXIT_OK if r.is_grasp else EXIT_INVALID


def _refusal_details(e) -> dict:
    """The fold bracket or the no-contact gaps of a ``NoEquilibrium``, for ``predict --json``."""
    if e.quantity == "fold" and e.bracket is not None:
        return {"fold_bracket_deg": [[math.degrees(v) for v in end] for end in e.bracket]}
    if e.quantity == "no_contact":
        D = 0.5 * (e.theta2 - e.theta1)
        onset = None if e.limit is None else [math.degrees(e.limit - D), math.degrees(e.limit + D)]
        return {"gap_m": list(e.gap), "contact_begins_deg": onset}
    return {}


def cmd_sweep(args) -> int:
    """A sweep or Monte Carlo study (soft_gripper/sweep, docs/sweeps.md)."""
    from .sweep import SpecError, SweepError, load_spec, run
    from .sweep.report import plot, read_table, summarise

    if args.workers is not None and args.workers < 1:
        print(f"soft-gripper: --workers {args.workers}: must be >= 1", file=sys.stderr)
        return EXIT_USAGE
    try:
        spec = load_spec(args.spec)
    except SpecError as e:
        print(f"soft-gripper: sweep refused: {e}", file=sys.stderr)
        return EXIT_USAGE
    try:
        info = run(
            spec, args.out, workers=args.workers, scheduler=args.scheduler, resume=args.resume
        )
    except SweepError as e:
        print(f"soft-gripper: {e}", file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:
        print(
            f"soft-gripper: sweep interrupted; the finished batches are in {args.out}: "
            f"rerun with --resume to finish",
            file=sys.stderr,
        )
        return 130
    summary = {**summarise(spec, read_table(info["table"])), **info}
    try:
        summary["figures"] = [str(p) for p in plot(spec, read_table(info["table"]), args.out)]
    except ImportError:
        summary["figures"] = []  # the plot extra is not installed: the table is the result
    with open(os.path.join(args.out, "summary.json"), "w") as fh:
        json.dump(summary, fh, indent=2)
    if args.json:
        print(json.dumps(summary, indent=2))
    else:
        print(
            f"sweep {spec.name}: {info['points']} points ({info['computed']} run now, "
            f"{info['backend']}, {info['wall_s']:.2f} s) -> {info['table']}"
        )
        for k, v in summary.get("classes", {}).items():
            print(f"  {k:>12}: {v}")
        for m in summary.get("motions", []):
            lo, hi = m["wilson95"]
            print(
                f"  motion {m['motion']}: held {m['held']}/{m['points']} "
                f"(P = {m['hold_probability']:.3f}, 95 % {lo:.3f}-{hi:.3f})"
            )
    return EXIT_OK


def build_parser() -> argparse.ArgumentParser:
    from .core.integrators import INTEGRATORS, JACOBIAN_CHOICES

    ap = argparse.ArgumentParser(prog="soft-gripper", description=__doc__.split("\n")[0])
    sub = ap.add_subparsers(dest="command", required=True)
    s = sub.add_parser("simulate", help="integrate a scene and summarise each motion")
    s.add_argument("scene", help="scene YAML file or name in config/scenes (e.g. table2)")
    s.add_argument("--out", help="write the samples to this CSV file")
    s.add_argument(
        "--integrator",
        metavar="{" + ",".join(sorted(INTEGRATORS)) + "}",
        help="override the scene's (a scene that names none uses rodas4)",
    )
    s.add_argument("--rtol", type=float, help="relative tolerance (adaptive integrators)")
    s.add_argument("--step", type=float, help="step in s (fixed-step integrators)")
    s.add_argument(
        "--jacobian",
        choices=JACOBIAN_CHOICES,
        default=None,
        help="of an integrator that takes one: the model's analytic Jacobian "
        "(default) or the integrator's own finite differences",
    )
    s.add_argument(
        "--on-grasp-loss",
        choices=("stop", "release"),
        default=None,
        help="at a grasp loss stop with the diagnosis or release the object and "
        "go on (default: the scene's validity.on_grasp_loss, else stop)",
    )
    s.add_argument("--json", action="store_true", help="print the documented JSON summary")
    s.set_defaults(func=cmd_simulate)
    p = sub.add_parser("predict", help="open-loop equilibrium pose for two joint angles")
    p.add_argument("--angles-deg", nargs=2, type=float, required=True, metavar=("THETA1", "THETA2"))
    p.add_argument("--scene", default=None, help="scene whose physics to use (default table2)")
    p.add_argument("--json", action="store_true", help="print the documented JSON result")
    p.set_defaults(func=cmd_predict)
    w = sub.add_parser("sweep", help="a grid / Monte Carlo study of predict or simulate")
    w.add_argument("spec", help="sweep spec YAML (docs/sweeps.md)")
    w.add_argument("--out", required=True, help="output directory (results.csv, summary.json)")
    g = w.add_mutually_exclusive_group()
    g.add_argument("--workers", type=int, help="local processes (1: serial; default: one per core)")
    g.add_argument(
        "--scheduler",
        metavar="ADDRESS",
        help="Dask: 'local' (a LocalCluster) or tcp://HOST:8786 (the cluster extra)",
    )
    w.add_argument("--resume", action="store_true", help="finish the sweep already in --out")
    w.add_argument("--json", action="store_true", help="print the summary as JSON")
    w.set_defaults(func=cmd_sweep)
    for mod, fn in _PLUGINS:
        try:
            m = importlib.import_module(mod)
        except ModuleNotFoundError as e:
            if e.name != mod:
                raise
            continue
        getattr(m, fn)(sub)
    for parser in [ap, *sub.choices.values()]:  # descriptions come from docstrings
        if parser.description:
            parser.description = _plain(parser.description)
    return ap


def _plain(text: str) -> str:
    """``text`` without reST markup (literals, roles), as ``--help`` prints it."""
    import re

    return re.sub(r":[a-z]+:`~?([^`]*)`", r"\1", text).replace("``", "")


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except KeyboardInterrupt:
        return 130


if __name__ == "__main__":
    sys.exit(main())
