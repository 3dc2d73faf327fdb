"""Identification bench: E, c_n, c_t from one 8 s Table II bag; the static fit; coverage.

    .venv/bin/python bench/identification.py [--draws 20] [--out docs/figures/identification.png]

1. Records the 8 s Table II run of a perturbed scene (E × 1.3, c_n × 0.6, c_t × 1.5)
   with seeded realistic noise (soft_gripper.identify.synthetic) into a bag.
2. Cold: ``soft-gripper identify BAG --fit E,c_n,c_t`` in a fresh process (imports,
   kernel load, bag read and fit), wall time from outside.
3. Warm: the same fit in this process, a second time (bag read included).
4. The static fit alone (E only; E and the encoder offsets), windows already read.
5. Coverage: the static fit (E and offsets, truth with a 0.3° / −0.2° offset) over
   ``--draws`` noise draws of one run: how often each 95 % interval holds the truth.
6. A figure of measured against fitted (and Table I) trajectories.

Prints a Markdown summary (docs/identification.md quotes it).  Timings on a shared
machine are noisy: one run, wall and CPU time (this process's ``time.process_time``, the
cold child's user + sys) beside the load average, said so in the docs.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from soft_gripper.core.simulation import simulate  # noqa: E402
from soft_gripper.identify import estimate, parameters, static, synthetic  # noqa: E402
from soft_gripper.identify.api import identify  # noqa: E402
from soft_gripper.io.scene_files import load_scene  # noqa: E402
from soft_gripper.io.series import RecordedSeries, read_series  # noqa: E402

FACTORS = {'E': 1.3, 'c_n': 0.6, 'c_t': 1.5}
POSE_TOPIC = '/object_pose/simulated'


def perturbed(scene, factors):
    g = scene.gripper
    return dataclasses.replace(
        scene, gripper=dataclasses.replace(g, **{k: getattr(g, k) * f for k, f in factors.items()})
    )


def table(names, truth, fit):
    lines = [
        '| parameter | Table I start | truth | estimate | 95 % interval | error / stderr |',
        '|---|---|---|---|---|---|',
    ]
    for i, p in enumerate(fit.params):
        k = p.display_scale
        lo, hi = fit.ci95[i]
        lines.append(
            f'| {p.name} | {fit.start[i] * k:.5g} {p.display_unit} | '
            f'{truth[i] * k:.5g} | {fit.value[i] * k:.5g} | '
            f'[{lo * k:.5g}, {hi * k:.5g}] | '
            f'{(fit.value[i] - truth[i]) / fit.stderr[i]:+.2f} |'
        )
    return '\n'.join(lines)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    ap.add_argument('--draws', type=int, default=20)
    ap.add_argument('--out', default=str(ROOT / 'docs' / 'figures' / 'identification.png'))
    args = ap.parse_args(argv)
    base = load_scene('table2')
    truth = perturbed(base, FACTORS)
    tmp = Path(tempfile.mkdtemp(prefix='identify_bench_'))
    bag = tmp / 'table2_perturbed'
    synthetic.record_synthetic(truth, bag, seed=2026, pose_topic=POSE_TOPIC)
    report = {}

    # cold: a fresh process, as a user runs it
    t0 = time.perf_counter()
    ru0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    p = subprocess.run(
        [
            sys.executable,
            '-m',
            'soft_gripper.cli',
            'identify',
            str(bag),
            '--fit',
            'E,c_n,c_t',
            '--pose-topic',
            POSE_TOPIC,
            '--json',
        ],
        capture_output=True,
        text=True,
        cwd=ROOT,
    )
    cold_s = time.perf_counter() - t0
    ru1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    cold_cpu_s = (ru1.ru_utime - ru0.ru_utime) + (ru1.ru_stime - ru0.ru_stime)
    if p.returncode not in (0, 1):
        raise SystemExit(p.stderr)
    cold = json.loads(p.stdout)
    # warm: this process, twice (the first loads the kernels)
    identify(base, [bag], ['E', 'c_n', 'c_t'], pose_topic=POSE_TOPIC)
    t0, c0 = time.perf_counter(), time.process_time()
    ident = identify(base, [bag], ['E', 'c_n', 'c_t'], pose_topic=POSE_TOPIC)
    warm_s, warm_cpu_s = time.perf_counter() - t0, time.process_time() - c0
    fit = ident.fit
    rep = [e for e in ident.experiments if e.name == 'replay'][0]
    t0 = time.perf_counter()
    series = read_series(bag, pose_topic=POSE_TOPIC)
    read_s = time.perf_counter() - t0
    tv = [getattr(truth.gripper, k) for k in FACTORS]
    report['dynamic'] = {
        'cold_s': cold_s,
        'cold_cpu_s': cold_cpu_s,
        'warm_s': warm_s,
        'warm_cpu_s': warm_cpu_s,
        'load_average': os.getloadavg(),
        'rtol': rep.rtol,
        'read_s': read_s,
        'evaluations': fit.evaluations,
        'forward_runs': rep.evaluations,
        'forward_run_s': rep.wall_s / max(rep.evaluations, 1),
        'cold_evaluations': cold['evaluations'],
        'cold_fit_s': cold['wall_s'],
    }
    dyn_table = table(list(FACTORS), tv, fit)

    # the static fit alone
    W = static.settled_windows(series)
    exp = static.StaticExperiment(W, scene=base)
    estimate.fit(base, [exp], parameters.resolve(['E']))  # load the compiled Newton
    exp._sig = None
    t0, c0 = time.perf_counter(), time.process_time()
    fE = estimate.fit(base, [exp], parameters.resolve(['E']))
    static_s, static_cpu_s = time.perf_counter() - t0, time.process_time() - c0
    report['static_E'] = {
        'wall_s': static_s,
        'cpu_s': static_cpu_s,
        'evaluations': fE.evaluations,
        'windows': len(exp.windows),
        'value': fE.value[0],
        'stderr': fE.stderr[0],
        'truth': truth.gripper.E,
    }

    # coverage of the static fit with encoder offsets
    off = np.radians([0.3, -0.2])
    g = dataclasses.replace(base.gripper, E=base.gripper.E * FACTORS['E'])
    t_off = dataclasses.replace(base, gripper=g)
    run = simulate(synthetic.with_offsets(t_off, off))
    want = np.array([g.E, *off])
    hits = np.zeros(3)
    z = []
    t0 = time.perf_counter()
    for seed in range(args.draws):
        ch = synthetic.noisy_channels(run, seed=1000 + seed, offsets=off)
        s = RecordedSeries.from_channels('<draw>', ch)
        e = static.StaticExperiment(static.settled_windows(s), scene=base)
        f = estimate.fit(base, [e], parameters.resolve(['E', 'offsets']))
        lo, hi = f.ci95.T
        hits += (lo <= want) & (want <= hi)
        z.append((f.value - want) / f.stderr)
    cov_s = (time.perf_counter() - t0) / args.draws
    report['coverage'] = {
        'draws': args.draws,
        'hits': hits.tolist(),
        'z_rms': np.sqrt(np.mean(np.array(z) ** 2, 0)).tolist(),
        'fit_s': cov_s,
    }
    static_table = table(['E', 'offsets'], want, f)

    # figure: measured vs fitted vs Table I
    try:
        import matplotlib

        matplotlib.use('Agg')
        import matplotlib.pyplot as plt
    except ImportError:
        print('matplotlib missing (pip install .[plot]): no figure', file=sys.stderr)
    else:
        fitted_scene, _ = estimate.apply(base, fit.params, fit.value)
        r_fit, r_tab = simulate(fitted_scene), simulate(base)
        fig, axes = plt.subplots(3, 1, figsize=(9, 8), sharex=True)
        for ax, (col, k, unit) in zip(
            axes, (('x', 1e3, 'mm'), ('y', 1e3, 'mm'), ('theta1', 180 / math.pi, 'deg'))
        ):
            if col in ('x', 'y'):
                meas = series.pose[:, 'xy'.index(col)] * k
                ax.plot(series.t_pose, meas, '.', ms=1, color='0.6', label='measured (noisy bag)')
            else:
                ax.plot(
                    series.t,
                    series.position[:, 0] * k,
                    '.',
                    ms=1,
                    color='0.6',
                    label='measured (noisy bag)',
                )
            ax.plot(r_fit.column('t'), r_fit.column(col) * k, '-', lw=1, label='fitted scene')
            ax.plot(r_tab.column('t'), r_tab.column(col) * k, '--', lw=1, label='Table I scene')
            ax.set_ylabel(f'{col} ({unit})')
        axes[0].legend(loc='upper right', fontsize=8)
        axes[-1].set_xlabel('t (s)')
        fig.suptitle(
            'Table II run of a perturbed gripper (E x1.3, c_n x0.6, c_t x1.5): measured vs fitted'
        )
        fig.tight_layout()
        fig.savefig(args.out, dpi=110)
        print(f'figure written to {args.out}')
    d = report['dynamic']
    print('## E, c_n, c_t from one 8 s Table II bag (replay + static)\n')
    print(dyn_table)
    print(
        f"\ncold (fresh process, from outside): {d['cold_s']:.2f} s wall, "
        f"{d['cold_cpu_s']:.2f} s CPU ({d['cold_evaluations']} evaluations, fit "
        f"{d['cold_fit_s']:.2f} s); warm: {d['warm_s']:.2f} s wall, {d['warm_cpu_s']:.2f} s "
        f"CPU ({d['evaluations']} evaluations, {d['forward_runs']} forward runs of "
        f"{d['forward_run_s'] * 1e3:.0f} ms wall at rtol {d['rtol']:g}); bag read "
        f"{d['read_s']:.2f} s; load average {np.round(d['load_average'], 2).tolist()}"
    )
    s = report['static_E']
    print(
        f"\n## static fit, E only: {s['wall_s']:.3f} s wall, {s['cpu_s']:.3f} s CPU, "
        f"{s['evaluations']} evaluations, "
        f"{s['windows']} windows; E = {s['value']:.6g} ± {s['stderr']:.3g} Pa "
        f"(truth {s['truth']:.6g})"
    )
    c = report['coverage']
    print(
        f"\n## coverage of the static fit (E, offsets) over {c['draws']} draws: "
        f"95 % intervals hold the truth {c['hits']} times; rms z {np.round(c['z_rms'], 2)}; "
        f"{c['fit_s']:.2f} s a fit\n"
    )
    print(static_table)
    print('\n' + json.dumps(report, indent=1, default=float))


if __name__ == '__main__':
    main()
