"""Replay fits over noise draws of one run: how far the estimates scatter, against their intervals.

    .venv/bin/python bench/replay_draws.py --fit E,b_joint,tau_c \\
        --truth '{"E": 301600.0, "b_joint": 0.1, "tau_c": 0.05}' [--draws 10]

Table II's first two motions (2 s) of the scene with ``--truth`` (gripper fields, SI)
are simulated once; each draw adds seeded sensor noise
(:func:`soft_gripper.identify.synthetic.noisy_channels`, seeds 0 … draws − 1) and fits
``--fit`` from Table I (``identify``: the static and the replay experiments).  Prints per
draw the relative error and error / stderr (z) of each parameter, then the RMS of z
(1 for exact intervals) and how many 95 % intervals held the truth
(docs/identification.md quotes it).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from soft_gripper.core.simulation import simulate  # noqa: E402
from soft_gripper.identify import synthetic  # noqa: E402
from soft_gripper.identify.api import identify  # noqa: E402
from soft_gripper.io.scene_files import load_scene  # noqa: E402
from soft_gripper.io.series import RecordedSeries  # noqa: E402


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--fit', required=True, help='comma-separated parameters (as identify --fit)')
    ap.add_argument('--truth', required=True, help='JSON object of gripper fields (SI)')
    ap.add_argument('--draws', type=int, default=10)
    a = ap.parse_args(argv)
    truth_values = json.loads(a.truth)
    base = load_scene('table2')
    base = dataclasses.replace(base, motions=base.motions[:2])
    g = dataclasses.replace(base.gripper, **truth_values)
    run = simulate(dataclasses.replace(base, gripper=g))
    z, rel = [], []
    for seed in range(a.draws):
        ch = synthetic.noisy_channels(run, seed=seed)
        s = RecordedSeries.from_channels(f'<seed {seed}>', ch)
        f = identify(base, fit=a.fit.split(','), series=[s]).fit
        want = np.array([getattr(g, p.name.split('.')[1]) for p in f.params])
        z.append((f.value - want) / f.stderr)
        rel.append(f.value / want - 1)
        print(f'seed {seed}: relative error {np.round(rel[-1], 4)}, z {np.round(z[-1], 2)}')
    z = np.array(z)
    names = [p.name for p in f.params]
    print('parameters:', ', '.join(names))
    print('RMS of z:', np.round(np.sqrt(np.mean(z**2, 0)), 2))
    print('max |relative error|:', np.round(np.abs(np.array(rel)).max(0), 4))
    print(f'truth inside the 95 % interval (of {a.draws}):', np.sum(np.abs(z) < 1.96, 0))
    return 0


if __name__ == '__main__':
    sys.exit(main())
