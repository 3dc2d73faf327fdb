"""The joint friction of the fingers (docs/model.md M10′), written once.

Per joint, with joint rate ``w`` (rad/s), the friction torque acting on the
joint (N·m, opposing the motion)::

    tau_f = -b_joint w - tau_c tanh(w / v_eps)

``b_joint`` is viscous friction (N·m·s/rad), ``tau_c`` the Coulomb (dry)
friction level (N·m).  The tanh is a model choice, not a physical law: the
exact Coulomb term ``-tau_c sign(w)`` is discontinuous at rest, which the
error-controlled stiff integrators (Rodas4, Radau, BDF: Newton iterations on
the Jacobian) cannot step through without a switching-event logic, and its
derivative is a Dirac.  The tanh reaches 96 % of ``tau_c`` at ``|w| = 2 v_eps``
and is a steep viscous term ``tau_c / v_eps`` below; it has no stiction (a
joint at rest carries no friction, so the static holding torques of
docs/model.md §8 are unchanged).  ``v_eps`` is a scene parameter
(``gripper.v_eps``, default 0.01 rad/s, a hundredth of the joint rates of a
Table II ramp); its stiffness ``tau_c / (v_eps I_f)`` joins ``K_D / I_f`` in the
Jacobian's spectrum (docs/model.md §5).

:func:`joint_friction` is arithmetic only: the reference right-hand side
(:meth:`~soft_gripper.core.dynamics.PinchSystem.generalized_forces`, on floats
and on arrays) and the compiled kernels (``tools/gen_fast_kernels.py`` copies
:data:`COMPILED_LAW` into ``core/generated/fast_kernels.py``) run the same source.
"""

from __future__ import annotations

import numpy as np


def joint_friction(b_joint, tau_c, v_eps, rate):
    """Friction torque on a joint and its derivative in the joint rate.

    Parameters
    ----------
    b_joint, tau_c, v_eps : float
        Viscous coefficient (N·m·s/rad), Coulomb level (N·m), regularisation rate (rad/s).
    rate : float or ndarray, shape (N,)
        Joint rate θ̇, rad/s.

    Returns
    -------
    tau_f, dtau_f : float or ndarray, shape (N,)
        ``-b_joint w - tau_c tanh(w / v_eps)`` (N·m) and its derivative in ``w``
        (N·m·s/rad, always <= 0: friction only dissipates).
    """
    th = np.tanh(rate / v_eps)
    return -b_joint * rate - tau_c * th, -b_joint - tau_c * (1.0 - th * th) / v_eps


#: The functions that ``tools/gen_fast_kernels.py`` copies into the compiled kernels.
COMPILED_LAW = (joint_friction,)

__all__ = ["COMPILED_LAW", "joint_friction"]
