"""``soft-gripper identify``: fit a scene's parameters to recorded bags (docs/cli.md).

Only argparse at import: the fit's modules (numpy, scipy, rosbags) load when
the command runs, so ``soft-gripper --help`` stays as fast as before.
"""

from __future__ import annotations

import json
import sys

EXIT_OK, EXIT_DIAGNOSIS, EXIT_USAGE = 0, 1, 2


def add_parser(sub) -> None:
    p = sub.add_parser('identify', help='fit scene parameters (E, c_n, c_t, ...) to recorded bags')
    p.add_argument('bags', nargs='*', metavar='BAG', help='rosbag2 (MCAP) bag directories')
    p.add_argument(
        '--scene',
        default=None,
        help='base scene (start values, fixed parameters, the recorded schedule; default table2)',
    )
    p.add_argument(
        '--fit',
        default='E',
        help='comma-separated parameters: E, c_n, c_t, W_obj, I_f, b_joint, tau_c, '
        'offset_right, offset_left, offsets, k_right, k_left, torque_constants '
        '(or dotted: gripper.E, ...)',
    )
    p.add_argument(
        '--pose-topic',
        default='/object_pose/measured',
        help='measured pose topic (/object_pose/simulated for a simulated bag)',
    )
    p.add_argument(
        '--press',
        action='append',
        default=[],
        metavar='CSV',
        help='fingertip-press table (theta_p_deg, d_m, force_N) for E',
    )
    p.add_argument(
        '--prescribed',
        action='store_true',
        help='fit the motion-excited parameters (c_n, c_t) with the recorded joint angles '
        'prescribed (the object alone; Python BDF, ~30x slower) instead of the closed-loop '
        'replay under the scene\'s PID',
    )
    p.add_argument('--out-scene', help='write the fitted scene YAML here')
    p.add_argument('--starts', type=int, default=1, help='multi-start over local processes')
    p.add_argument('--json', action='store_true', help='print the documented JSON result')
    p.set_defaults(func=cmd_identify)


def _err(msg) -> None:
    print(f'soft-gripper identify: {msg}', file=sys.stderr)


def format_table(ident) -> str:
    """The human table: parameters, correlations, residuals, cost, diagnoses."""
    f = ident.fit
    lines = [
        f"scene {ident.scene.name} ({ident.scene.source}); experiments: "
        f"{', '.join(sorted({e.name for e in ident.experiments}))}",
        f"{'parameter':<20} {'start':>12} {'fitted':>12} {'stderr':>10} "
        f"{'95 % interval':>27} {'unit':>8}  identifiable",
    ]
    for p, s0, v, se, (lo, hi), ok in zip(
        f.params, f.start, f.value, f.stderr, f.ci95, f.identifiable
    ):
        k = p.display_scale
        lines.append(
            f"{p.name:<20} {s0 * k:>12.5g} {v * k:>12.5g} {se * k:>10.3g} "
            f"{lo * k:>13.5g} {hi * k:>13.5g} {p.display_unit:>8}  "
            f"{'yes' if ok else 'NO'}"
        )
    if len(f.params) > 1:
        lines.append('correlation:')
        for i, p in enumerate(f.params):
            lines.append(
                f"  {p.name:<20}"
                + ''.join(f"{f.correlation[i, j]:>+8.3f}" for j in range(len(f.params)))
            )
    lines.append(
        'residual RMS: '
        + ', '.join(
            f"{ch} {v:.4g} {f.residual_units[ch]}" for ch, v in sorted(f.residual_rms.items())
        )
    )
    lines.append(
        f"residual variance {f.s2:.4g} (about 1: residuals at the noise level), "
        f"{f.evaluations} evaluations, {f.wall_s:.2f} s wall, "
        f"{'converged' if f.converged else 'NOT converged'}"
    )
    for n in ident.notes:
        lines.append(f'note: {n}')
    for d in f.diagnoses:
        lines.append(f'diagnosis: {d}')
    return '\n'.join(lines)


def cmd_identify(args) -> int:
    from ..core.scene import SceneError
    from ..io.bags import BagError
    from ..io.scene_files import load_scene, resolve_scene_path
    from .actuator import ActuatorRefused
    from .api import IdentifyInputError, identify, write_fitted_scene
    from .parameters import UnknownParameter
    from .press import PressTableError
    from .replay import ReplayRefused

    if not args.bags and not args.press:
        _err('give at least one BAG or --press CSV')
        return EXIT_USAGE
    if args.starts < 1:
        _err(f'--starts {args.starts}: must be >= 1')
        return EXIT_USAGE
    try:
        scene = load_scene(args.scene)
    except (SceneError, FileNotFoundError) as e:
        _err(f'scene refused: {e}')
        return EXIT_USAGE
    try:
        ident = identify(
            scene,
            args.bags,
            args.fit.split(','),
            pose_topic=args.pose_topic,
            press_tables=args.press,
            starts=args.starts,
            prescribed=args.prescribed,
            progress=lambda s: print(f'identify: {s}', file=sys.stderr, flush=True),
        )
    except (
        UnknownParameter,
        BagError,
        IdentifyInputError,
        PressTableError,
        ReplayRefused,
        ActuatorRefused,
    ) as e:
        _err(str(e))
        return EXIT_USAGE
    if args.out_scene:
        try:
            write_fitted_scene(resolve_scene_path(args.scene), ident, args.out_scene)
        except (OSError, SceneError) as e:
            _err(f'--out-scene {args.out_scene}: {e}')
            return EXIT_USAGE
    if args.json:
        print(json.dumps(ident.to_json(), indent=2))
    else:
        print(format_table(ident))
        if args.out_scene:
            print(f'fitted scene written to {args.out_scene}')
    return EXIT_DIAGNOSIS if ident.fit.diagnoses else EXIT_OK
