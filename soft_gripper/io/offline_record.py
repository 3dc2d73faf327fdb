"""The bag of an offline run: simulate a scene, predict, write the contract topics.

:func:`record_offline` writes the bag of an offline :func:`simulate` run with
the same topics and types as a live recording (docs/interfaces.md), stamped
in simulated time, through the format module :mod:`soft_gripper.io.bags`.
The wrenches are :func:`soft_gripper.core.kinematics.contact_wrenches` of the
samples, the predicted poses the equilibrium solver's, as ``pose_predictor``
computes them.
"""

from __future__ import annotations

import os
from typing import Dict, Iterable, List, Optional, Tuple, Union

import numpy as np

from .bags import (
    _NS,
    CONTRACT_TOPICS,
    DEFAULT_TOPICS,
    BagError,
    BagWriter,
    clock_cdr,
    default_qos,
    float64_array_cdr,
    joint_state_cdr,
    pose_cdr,
    prepare_output,
    wrench_cdr,
)

__all__ = ['record_offline', 'contact_wrenches', 'wrench_indices', 'predicted_poses']


def contact_wrenches(result) -> np.ndarray:
    """Force (N) and torque about G (N·m) of each fingertip on the object, per sample.

    :func:`soft_gripper.core.kinematics.contact_wrenches` (the pose part of
    Φᵀλ of each fingertip's two constraints) on a :class:`SimulationResult`'s
    samples, all at once.

    Returns
    -------
    ndarray, shape (n_samples, 2, 3)
        ``[:, tip, :] = (F_x, F_y, tau_z)``, tips right, left.
    """
    from ..core.kinematics import COORDINATE_NAMES
    from ..core.kinematics import contact_wrenches as wrenches

    q = np.stack([result.column(n) for n in COORDINATE_NAMES], -1)
    lam = np.stack([result.column(n) for n in ('lam1H', 'lam2H', 'lam1N', 'lam2N')], -1)
    return wrenches(result.scene.gripper, q, lam, result.system.kappa)


def wrench_indices(result, rate_hz: float) -> np.ndarray:
    """Sample indices at which :func:`record_offline` writes the wrenches."""
    n = len(result.samples)
    if rate_hz <= 0 or n == 0:
        return np.zeros(0, int)
    every = max(1, int(round(result.scene.sample_rate_hz / rate_hz)))
    return np.arange(0, n, every)


def predicted_poses(result, rate_hz: float) -> Tuple[np.ndarray, np.ndarray]:
    """Static-equilibrium pose for the joint angles of the samples, at ``rate_hz``.

    As ``pose_predictor`` does: an input without a valid grasp gives no output.

    Returns
    -------
    t : ndarray, shape (n,)
        Sample times, s.
    pose : ndarray, shape (n, 3)
        ``(x, y, theta)``.
    """
    from ..core.equilibrium import EquilibriumSolver, NoEquilibrium

    scene = result.scene
    solver = EquilibriumSolver(
        scene.gripper, scene.effects, result.system.kappa, initial_pose=scene.initial_pose
    )
    t_all = result.column('t')
    th1, th2 = result.column('theta1'), result.column('theta2')
    if rate_hz <= 0 or len(t_all) == 0:
        return np.zeros(0), np.zeros((0, 3))
    period = 1.0 / rate_hz
    ts, poses = [], []
    next_t = t_all[0]
    for k, t in enumerate(t_all):
        if t + 1e-9 < next_t:
            continue
        next_t += period
        try:
            r = solver.solve(float(th1[k]), float(th2[k]))
        except (NoEquilibrium, ValueError, FloatingPointError, np.linalg.LinAlgError):
            continue
        if not r.is_grasp:
            continue
        ts.append(t)
        poses.append((r.x, r.y, r.theta))
    return np.asarray(ts, float), np.asarray(poses, float).reshape(-1, 3)


def record_offline(
    scene,
    out_dir: Union[str, os.PathLike],
    *,
    overwrite: bool = False,
    topics: Optional[Iterable[str]] = None,
    predict_rate_hz: float = 25.0,
    wrench_rate_hz: float = 100.0,
    result=None,
    **simulate_kwargs,
) -> Dict[str, int]:
    """Write the bag of an offline :func:`simulate` run, without DDS.

    Same topics and types as a live recording of the demo; every message is
    stamped (header and bag timestamp) in simulated time:

    * ``/clock``, ``/joint_states`` (position, velocity, applied torque),
      ``/effort_controller/commands`` (u) and ``/object_pose/simulated`` at
      every sample (``scene.sample_rate_hz``, 1 kHz for Table II, the rate of
      ``gripper_sim``'s state loop);
    * the two fingertip wrenches at ``wrench_rate_hz`` (every
      :func:`wrench_indices` sample; 100 Hz as ``gripper_sim``'s default);
    * ``/pid_controller/reference`` once at the start of each motion, as the
      sequencer publishes it;
    * ``/object_pose/predicted`` at ``predict_rate_hz`` from the static
      equilibrium of the sampled joint angles (nothing where none exists).

    Parameters
    ----------
    scene : Scene
    out_dir : path-like
        Bag directory to create.
    overwrite : bool
        Replace an existing bag.
    topics : iterable of str, optional
        Subset of :data:`DEFAULT_TOPICS` to write.
    predict_rate_hz : float
        Rate of the predicted pose; 0 leaves the topic empty.
    wrench_rate_hz : float
        Rate of the wrenches; 0 leaves the topics empty.
    result : SimulationResult, optional
        Use this run instead of simulating.
    **simulate_kwargs
        Passed to :func:`simulate` (``integrator``, ``step_s``, ``rtol`` ...).

    Returns
    -------
    dict of str to int
        Messages written per topic.

    Raises
    ------
    BagError
        The output exists (without ``overwrite``), or a topic is unknown.
    SimulationError
        The run left the model's validity (nothing is written).
    """
    from ..core.simulation import simulate

    topics = list(DEFAULT_TOPICS if topics is None else topics)
    unknown = [t for t in topics if t not in CONTRACT_TOPICS]
    if unknown:
        raise BagError(f'unknown topic(s) {unknown}; known: {list(CONTRACT_TOPICS)}')
    prepare_output(out_dir, overwrite)  # refuse before spending time simulating
    if result is None:
        result = simulate(scene, **simulate_kwargs)
    c = result.column
    t = c('t')
    msgs: List[Tuple[float, int, str, memoryview]] = []  # (t, order, topic, data)
    order = {tp: i for i, tp in enumerate(DEFAULT_TOPICS)}

    def add(tt, topic, data):
        msgs.append((float(tt), order[topic], topic, data))

    want = set(topics)
    if '/clock' in want:
        for tt in t:
            add(tt, '/clock', clock_cdr(tt))
    if '/joint_states' in want:
        pos = np.column_stack([c('theta1'), c('theta2')])
        vel = np.column_stack([c('theta1d'), c('theta2d')])
        eff = np.column_stack([c('u1'), c('u2')])
        for k, tt in enumerate(t):
            add(tt, '/joint_states', joint_state_cdr(tt, pos[k], vel[k], eff[k]))
    if '/effort_controller/commands' in want:
        for tt, u1, u2 in zip(t, c('u1'), c('u2')):
            add(tt, '/effort_controller/commands', float64_array_cdr([u1, u2]))
    if '/pid_controller/reference' in want:
        for t0, m in zip(scene.motion_starts(), scene.motions):
            add(t0, '/pid_controller/reference', float64_array_cdr(m.theta_d))
    if '/object_pose/simulated' in want:
        for tt, x, y, th in zip(t, c('x'), c('y'), c('theta')):
            add(tt, '/object_pose/simulated', pose_cdr(tt, x, y, th))
    if want & {'/fingertip/right/wrench', '/fingertip/left/wrench'}:
        idx = wrench_indices(result, wrench_rate_hz)
        W = contact_wrenches(result)
        for tip, topic in enumerate(('/fingertip/right/wrench', '/fingertip/left/wrench')):
            if topic in want:
                for k in idx:
                    add(t[k], topic, wrench_cdr(t[k], *W[k, tip]))
    if '/object_pose/predicted' in want:
        tp, P = predicted_poses(result, predict_rate_hz)
        for tt, (x, y, th) in zip(tp, P):
            add(tt, '/object_pose/predicted', pose_cdr(tt, x, y, th))
    msgs.sort(key=lambda m: (m[0], m[1]))

    custom = {
        'soft_gripper.source': 'record_offline',
        'soft_gripper.scene': str(scene.name),
        'soft_gripper.integrator': str(result.integrator),
    }
    with BagWriter(
        out_dir, overwrite=overwrite, custom_data=custom, chunk_bytes=1024 * 1024
    ) as bag:
        for topic in DEFAULT_TOPICS:
            if topic in want:
                bag.add_topic(topic, CONTRACT_TOPICS[topic], [default_qos(topic)])
        for tt, _, topic, data in msgs:
            bag.write(topic, int(round(tt * _NS)), data)
        counts = bag.counts()
    return counts
