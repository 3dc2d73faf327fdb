"""``soft-gripper record | plot | bag-info``: bags from offline runs, figures from bags.

::

    soft-gripper record SCENE --out DIR [--overwrite] [--integrator NAME] [--step S]
                        [--rtol X] [--predict-rate HZ]
    soft-gripper plot BAG --out DIR              # Fig. 14 a-e, Fig. 10/11 from a bag
    soft-gripper plot --model fingertip --out DIR  # Fig. 7 from the model
    soft-gripper bag-info BAG [--json]

``soft_gripper.cli`` registers these through :func:`add_parsers`; the module
also runs on its own (``python -m soft_gripper.bag_commands ...``).
Exit codes as the CLI's: 0 success, 1 the run left the model's validity,
2 bad input (unknown scene, existing output, unreadable bag, ...).
"""

from __future__ import annotations

import argparse
import json
import sys

EXIT_OK, EXIT_INVALID, EXIT_USAGE = 0, 1, 2

__all__ = ['add_parsers', 'main', 'cmd_record', 'cmd_plot', 'cmd_bag_info']


def _err(msg: str) -> None:
    print(f'soft-gripper: {msg}', file=sys.stderr)


def cmd_record(args) -> int:
    """Offline run of a scene → rosbag2 bag (no DDS)."""
    from .core.scene import SceneError
    from .core.validity import SimulationError
    from .io import bags, offline_record
    from .io.scene_files import load_scene

    try:
        scene = load_scene(args.scene)
    except (SceneError, FileNotFoundError) as e:
        _err(f'scene refused: {e}')
        return EXIT_USAGE
    kwargs = {
        k: v
        for k, v in (('integrator', args.integrator), ('step_s', args.step), ('rtol', args.rtol))
        if v is not None
    }
    try:
        counts = offline_record.record_offline(
            scene, args.out, overwrite=args.overwrite, predict_rate_hz=args.predict_rate, **kwargs
        )
    except bags.BagError as e:
        _err(str(e))
        return EXIT_USAGE
    except SimulationError as e:
        _err(f'the run left the model\'s validity, no bag written: {e}')
        return EXIT_INVALID
    except ValueError as e:
        _err(str(e))
        return EXIT_USAGE
    total = sum(counts.values())
    print(f'wrote {args.out}: {total} messages on {len(counts)} topics')
    for t, n in counts.items():
        print(f'  {t}: {n}')
    return EXIT_OK


def cmd_plot(args) -> int:
    """Figures from a bag and/or from the fingertip model."""
    try:
        import matplotlib  # noqa: F401  (the plot extra; io.plots imports it lazily)
    except ModuleNotFoundError:
        _err(
            "plot needs matplotlib, which is not installed: install the `plot` extra "
            "(pip install 'soft_gripper[plot]', or pip install -e '.[plot]' in a checkout)"
        )
        return EXIT_USAGE
    from .io import bags, plots

    if args.bag is None and args.model is None:
        _err('plot: give a BAG, or --model fingertip, or both')
        return EXIT_USAGE
    written = []
    if args.bag is not None:
        try:
            written += list(plots.plot_bag(args.bag, args.out))
        except (bags.BagError, ValueError) as e:
            _err(f'plot: {e}')
            return EXIT_USAGE
    if args.model == 'fingertip':
        written += list(plots.plot_fingertip_model(args.out))
    for name in written:
        print(f'{args.out}/{name}')
    return EXIT_OK


def cmd_bag_info(args) -> int:
    """``ros2 bag info`` for a bag."""
    from .io import bags

    try:
        info = bags.bag_info(args.bag)
    except bags.BagError as e:
        _err(str(e))
        return EXIT_USAGE
    print(json.dumps(info, indent=2) if args.json else bags.format_bag_info(info))
    return EXIT_OK


def add_parsers(subparsers) -> None:
    """Register ``record``, ``plot`` and ``bag-info`` on an argparse subparsers object."""
    r = subparsers.add_parser(
        'record',
        help='offline run of a scene written as a rosbag2 bag',
        description='Simulate SCENE without DDS and write the bag a live '
        'demo recording would give (same topics and types, '
        'stamps in simulated time).',
    )
    r.add_argument('scene', help='scene YAML file or name in config/scenes (e.g. table2)')
    r.add_argument('--out', required=True, metavar='DIR', help='bag directory to create')
    r.add_argument('--overwrite', action='store_true', help='replace an existing bag at DIR')
    r.add_argument('--integrator', help="override the scene's integrator")
    r.add_argument('--step', type=float, help='step in s (fixed-step integrators)')
    r.add_argument('--rtol', type=float, help='relative tolerance (adaptive integrators)')
    r.add_argument(
        '--predict-rate',
        type=float,
        default=25.0,
        metavar='HZ',
        help='rate of /object_pose/predicted (static equilibrium), default 25 Hz',
    )
    r.set_defaults(func=cmd_record)

    p = subparsers.add_parser(
        'plot',
        help="PNG figures of the paper from a bag or the model",
        description='Fig. 14 (a-e) and Fig. 10/11 from BAG; Fig. 7 with --model fingertip.',
    )
    p.add_argument('bag', nargs='?', help='bag directory (rosbag2, mcap or sqlite3)')
    p.add_argument('--model', choices=['fingertip'], help='plot a model figure instead (Fig. 7)')
    p.add_argument('--out', required=True, metavar='DIR', help='directory for the PNG files')
    p.set_defaults(func=cmd_plot)

    b = subparsers.add_parser('bag-info', help='topics, types, counts and duration of a bag')
    b.add_argument('bag', help='bag directory')
    b.add_argument('--json', action='store_true', help='print the summary as JSON')
    b.set_defaults(func=cmd_bag_info)


def main(argv=None) -> int:
    """Stand-alone entry: ``python -m soft_gripper.bag_commands record|plot|bag-info ...``."""
    ap = argparse.ArgumentParser(prog='soft-gripper', description=__doc__.split('\n')[0])
    add_parsers(ap.add_subparsers(dest='command', required=True))
    args = ap.parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except KeyboardInterrupt:
        return 130


if __name__ == '__main__':
    sys.exit(main())
