"""Per-period cost of the simulated hardware's model step on Table II: rosenbrock_w2 vs rodas4.

The simulated hardware (``core/hardware.SimulatedGripper``, ``nodes/gripper_sim.py``)
advances the pinch by one fixed control period (1 ms) under held torques inside a
real-time loop.  This measures, in one process and on the same states, what one period
costs with

* ``rosenbrock_w2``: one compiled Rosenbrock-W step of 1 ms (the hardware's default,
  Jacobian refreshed every 10 steps), and
* ``rodas4``: one call of the compiled adaptive Rodas4 kernel over the same 1 ms (its
  step size carried from period to period), at several rtol.

The states are the hardware's own trajectory, driven by the PID torques of
``simulate(table2)`` (sampled at 1 kHz) over the first ``--periods`` ms; both steppers
start every period from the same recorded state.  Run::

    .venv/bin/python bench/hardware_step.py [--periods 1500]

Prints medians and 99th percentiles (µs) and the ratio of medians.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from soft_gripper.core import fast
from soft_gripper.core.hardware import DEFAULT_SUBSTEP_S, SimulatedGripper
from soft_gripper.core.simulation import SAMPLE_COLUMNS, simulate
from soft_gripper.io.scene_files import load_scene


def recorded_periods(n: int):
    """(hardware, states (n, ny), torques (n, 2)) along Table II's first n periods."""
    scene = load_scene("table2")
    hw = SimulatedGripper(scene)
    ref = simulate(scene)
    u = ref.samples[:, [SAMPLE_COLUMNS.index("u1"), SAMPLE_COLUMNS.index("u2")]]
    states, torques = [], []
    for k in range(min(n, len(u))):
        states.append(hw.y.copy())
        torques.append(u[k].copy())
        hw.advance(u[k], DEFAULT_SUBSTEP_S)
    return hw, np.array(states), np.array(torques)


def time_rosenbrock_w2(hw, states, torques) -> np.ndarray:
    fp = hw._fast
    U, G = np.zeros(12), np.zeros(9)
    fp.reset_jacobian()
    out = np.empty(len(states))
    for k, (y, u) in enumerate(zip(states, torques)):
        U[0:2] = u
        t0 = time.perf_counter()
        fp.rosenbrock_w2(y, U, G, DEFAULT_SUBSTEP_S, 1)
        out[k] = time.perf_counter() - t0
    return out


def time_rodas4(hw, states, torques, rtol: float):
    system = hw.system
    fp = fast.fast_for(system)
    kern = getattr(fast.kernels(), f"rodas4s_{fp.variant}")
    U, G, Q, ts = np.zeros(12), np.zeros(9), np.zeros(7), np.zeros(0)
    V = np.array([system.params.delta_c, system.params.a])
    h, dt = 1e-5, DEFAULT_SUBSTEP_S
    out, steps = np.empty(len(states)), np.empty(len(states))
    for k, (y, u) in enumerate(zip(states, torques)):
        U[0:2] = u
        t0 = time.perf_counter()
        r = kern(k * dt, (k + 1) * dt, y, fp.P, U, G, Q, rtol, rtol * 1e-3, h, ts, 10**6, V)
        out[k] = time.perf_counter() - t0
        if r[6] != 0:
            raise RuntimeError(f"rodas4 status {r[6]} in period {k}")
        h, steps[k] = min(r[5], dt), r[4][0] + r[4][1]
    return out, steps


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument(
        "--periods",
        type=int,
        default=1500,
        help="1 ms periods of Table II (1500: motion 1 and half of motion 2)",
    )
    args = ap.parse_args(argv)
    hw, states, torques = recorded_periods(args.periods)
    time_rosenbrock_w2(hw, states[:50], torques[:50])  # kernel load, not timed
    time_rodas4(hw, states[:50], torques[:50], 1e-6)
    a = time_rosenbrock_w2(hw, states, torques)
    print(f"{len(states)} periods of 1 ms, Table II")
    print(
        f"rosenbrock_w2, one 1 ms step: median {np.median(a) * 1e6:.1f} µs, "
        f"p99 {np.percentile(a, 99) * 1e6:.1f} µs"
    )
    for rtol in (1e-3, 1e-4, 1e-6):
        b, s = time_rodas4(hw, states, torques, rtol)
        print(
            f"rodas4 rtol {rtol:g}, one kernel call over 1 ms: median {np.median(b) * 1e6:.1f} µs, "
            f"p99 {np.percentile(b, 99) * 1e6:.1f} µs, {np.median(b) / np.median(a):.1f}× "
            f"rosenbrock_w2; step attempts per period median {np.median(s):.0f}, max {s.max():.0f}"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
