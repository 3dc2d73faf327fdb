"""Synthetic recordings with a known truth: a scene's run with seeded, realistic sensor noise.

What the tests and the bench identify from (ground truth by construction).
The noise model (issue 20): joint encoders of 2¹⁶ counts per revolution
(the angle quantised), 1 % torque noise on the measured effort, pose noise
0.1 mm / 0.1°, joint rates with white noise of ``velocity_rad_s``.  An
encoder zero offset ``offsets`` (rad) is what the encoder adds to the true
angle: the controller sees the measured angle, so the true set-points are
the scene's minus the offset (:func:`with_offsets`).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

__all__ = ['Noise', 'NOISE', 'with_offsets', 'noisy_channels', 'record_synthetic']


@dataclass(frozen=True)
class Noise:
    """Sensor noise of a synthetic recording (one standard deviation per sample)."""

    encoder_counts: int = 2**16
    torque_rel: float = 0.01
    pose_m: float = 1e-4
    pose_rad: float = math.radians(0.1)
    velocity_rad_s: float = 1e-3
    #: each draw puts the encoders' count boundaries at a random sub-count phase.  A
    #: settled angle's quantisation error is one constant per hold, set by where the true
    #: angle falls between two counts; with the grid fixed, noise draws of one run all
    #: share that error, and their estimates one bias (measured: a mean z of 0.4-0.85 of
    #: the offsets over 30 draws of Table II, spread 1.0), which is no property of the
    #: intervals.  On a real gripper that phase differs from run to run.
    encoder_phase: bool = True


NOISE = Noise()


def with_offsets(scene, offsets):
    """The scene whose true set-points a controller reaches when its encoders add ``offsets``."""
    off = np.asarray(offsets, float)
    if not np.any(off):
        return scene
    motions = tuple(
        dataclasses.replace(m, theta_d=tuple(np.asarray(m.theta_d) - off)) for m in scene.motions
    )
    return dataclasses.replace(scene, motions=motions)


def noisy_channels(
    result, *, noise: Noise = NOISE, seed: int = 0, offsets=(0.0, 0.0), torque_constant=(1.0, 1.0)
) -> dict:
    """The measured channels of a run: dict of ``t``, ``position``, ``velocity``, ``effort``,
    ``command`` ((n, 2) each), ``t_pose``, ``pose`` ((n, 3)).

    The run's joint torque is what the actuators delivered; with ``torque_constant`` k
    (per joint) the drive was commanded ``torque / k`` (effort = k · command)."""
    rng = np.random.default_rng(seed)
    c = result.column
    t = c('t')
    q = 2.0 * math.pi / noise.encoder_counts
    th = np.column_stack([c('theta1'), c('theta2')]) + np.asarray(offsets, float)
    vel = np.column_stack([c('theta1d'), c('theta2d')])
    vel = vel + rng.normal(0.0, noise.velocity_rad_s, vel.shape)
    u = np.column_stack([c('u1'), c('u2')])
    eff = u * (1.0 + rng.normal(0.0, noise.torque_rel, u.shape))
    pose = np.column_stack([c('x'), c('y'), c('theta')])
    pose = pose + rng.normal(0.0, 1.0, pose.shape) * np.array(
        [noise.pose_m, noise.pose_m, noise.pose_rad]
    )
    # drawn last, so the other channels' noise of a seed is what it was without the phase
    phase = rng.uniform(0.0, q, 2) if noise.encoder_phase else np.zeros(2)
    pos = np.round((th + phase) / q) * q - phase
    return {
        't': t,
        'position': pos,
        'velocity': vel,
        'effort': eff,
        'command': u / np.asarray(torque_constant, float),
        't_pose': t,
        'pose': pose,
    }


def record_synthetic(
    scene,
    path,
    *,
    noise: Noise = NOISE,
    seed: int = 0,
    offsets=(0.0, 0.0),
    pose_topic: str = '/object_pose/simulated',
    overwrite: bool = False,
    result=None,
    torque_constant=(1.0, 1.0),
    **simulate_kwargs,
):
    """Simulate ``scene`` (with encoder ``offsets``) and write its noisy recording as a bag.

    Returns
    -------
    SimulationResult
        The noise-free run (the truth).
    """
    from ..core.simulation import simulate
    from ..io.series import write_series

    if result is None:
        result = simulate(with_offsets(scene, offsets), **simulate_kwargs)
    ch = noisy_channels(
        result, noise=noise, seed=seed, offsets=offsets, torque_constant=torque_constant
    )
    write_series(
        path,
        ch['t'],
        ch['position'],
        ch['velocity'],
        ch['effort'],
        t_pose=ch['t_pose'],
        pose=ch['pose'],
        command=ch['command'],
        pose_topic=pose_topic,
        overwrite=overwrite,
    )
    return result
