"""The actuator experiment: the measured joint efforts against the commanded torques.

A motor drive turns a torque command into a current and the current into a torque
through its torque constant; the encoder side measures the torque delivered (the
effort on ``/joint_states``).  With ``k`` per joint, the law is::

    effort_i(t) = k_i · command_i(t)

the command held from its stamp to the next (zero-order hold, as a drive applies
it).  Every sample with a command carries k, holds and motions alike; nothing of
the grasp model enters, so this fits alongside any other experiment.

Noise: the effort's relative scatter within the settled windows (a torque sensor's
or current loop's noise grows with the torque: 1 % in the synthetic recordings),
floored by :data:`~.static.FLOOR` ``['effort']``; taken as white (no reweighting by
correlation time here).
"""

from __future__ import annotations

import numpy as np

from .static import FLOOR, relative_effort_noise

__all__ = ['ActuatorExperiment', 'ActuatorRefused', 'held_command']


class ActuatorRefused(ValueError):
    """The series cannot give a torque constant (which topic is missing)."""


def held_command(t: np.ndarray, t_cmd: np.ndarray, command: np.ndarray) -> np.ndarray:
    """The command in force at each stamp ``t`` (n, 2): the last one at or before it
    (nan before the first command)."""
    i = np.searchsorted(t_cmd, t, side='right') - 1
    out = np.full((len(t), command.shape[1]), np.nan)
    ok = i >= 0
    out[ok] = command[i[ok]]
    return out


class ActuatorExperiment:
    """Residuals ``k · command − effort`` over the joint-state samples with a command.

    Parameters
    ----------
    series : RecordedSeries
        With ``/effort_controller/commands`` (``t_cmd``, ``command``).
    windows : list of Window
        Its settled windows (for the effort's relative noise).
    """

    name = 'actuator'
    #: residuals need the torque constants (:func:`~.estimate.measurement`)
    takes_measurement = True

    def __init__(self, series, windows):
        if not len(series.t_cmd):
            from ..io.series import COMMAND_TOPIC

            raise ActuatorRefused(
                f'{series.path}: the torque constant needs the commanded torques '
                f'({COMMAND_TOPIC}); the bag has none'
            )
        cmd = held_command(series.t, series.t_cmd, series.command)
        ok = np.all(np.isfinite(cmd), axis=1) & np.all(np.isfinite(series.effort), axis=1)
        self.command = cmd[ok]
        self.effort = series.effort[ok]
        self.rel_noise = relative_effort_noise(series, windows)  # (2,)
        if self.rel_noise is None:
            raise ActuatorRefused(
                f'{series.path}: no settled window with a holding torque to estimate the '
                f'effort noise from; record >= 0.3 s at rest under load'
            )
        # each sample's standard deviation, (n, 2), scaled from the noise-free command by a
        # robust first k (median effort/command), not from the sample's own effort: a weight
        # set by the measured value down-weights the samples whose noise is positive, a bias
        # of ~rel² (half a standard error of k here; coverage 16 of 20)
        big = np.abs(self.command) > 0.1 * np.max(np.abs(self.command), axis=0)
        k0 = np.array(
            [
                np.median(self.effort[big[:, j], j] / self.command[big[:, j], j])
                if big[:, j].any()
                else 1.0
                for j in range(2)
            ]
        )
        self.sigma = np.sqrt(
            (self.rel_noise * np.abs(k0 * self.command)) ** 2 + FLOOR['effort'] ** 2
        )
        self.channels = np.full(self.effort.size, 'k_effort')

    @staticmethod
    def gains(measurement) -> np.ndarray:
        """(k_right, k_left) from :func:`~.estimate.measurement` (1 where not fitted)."""
        return np.array([measurement.get(f'actuator.k_{s}', 1.0) for s in ('right', 'left')])

    def raw_residuals(self, scene, offsets, measurement) -> np.ndarray:
        return (self.command * self.gains(measurement) - self.effort).ravel()

    def residuals(self, scene, offsets, measurement) -> np.ndarray:
        return ((self.command * self.gains(measurement) - self.effort) / self.sigma).ravel()
