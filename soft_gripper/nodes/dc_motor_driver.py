"""``dc_motor_driver``: a stand-in for the real hardware, to show the swap.

A plant of a different kind from ``gripper_sim``: per joint a DC motor with
its gearbox and load lumped into an inertia J and a viscous friction b,
first order in speed, with no fingertip or object physics at all::

    J dω/dt = τ − b ω,      dθ/dt = ω

integrated exactly over each period with the torque held (zero-order hold;
the law is :func:`soft_gripper.core.dc_motor.dc_motor_step`, shared with the
CiA 402 drive emulator).

It speaks only the hardware rows of the contract (``/joint_states``,
``/effort_controller/commands``, ``/joint_commands``; ``/clock`` in
lockstep), with the same pacing modes, watchdogs, ``~/reset`` and
``/diagnostics`` as ``gripper_sim`` (:class:`HardwareNode`); no ground truth,
no wrenches, no markers. The PID and the predictor run against it unchanged.
"""

from __future__ import annotations

import numpy as np

from ..core.dc_motor import dc_motor_step
from .hardware_node import HardwareNode
from .node_support import ParamSpec, run

DC_SPECS = (
    ParamSpec(
        'inertia',
        0.05,
        'Joint-side inertia J of motor + gearbox + finger, kg·m²',
        1e-9,
        1e3,
        read_only=True,
    ),
    ParamSpec(
        'damping', 0.05, 'Viscous friction b (incl. back-EMF), N·m·s/rad', 1e-9, 1e3, read_only=True
    ),
    ParamSpec(
        'initial_positions', [0.0, 0.0], 'Joint angles at start and reset, rad', read_only=True
    ),
)


class DcMotorDriver(HardwareNode):
    """The DC-motor stand-in; see the module docstring."""

    def __init__(self, **kwargs):
        super().__init__('dc_motor_driver', DC_SPECS, **kwargs)

    def build_model(self, p: dict) -> None:
        self.J, self.b = float(p['inertia']), float(p['damping'])
        self.q0 = np.asarray(p['initial_positions'], dtype=np.float64)
        if self.q0.shape != (2,) or not np.all(np.isfinite(self.q0)):
            raise ValueError(
                f"initial_positions = {list(p['initial_positions'])!r}: need two finite angles"
            )
        self.model_reset()

    def describe_model(self) -> str:
        return f'dc_motor_driver: J = {self.J:g} kg·m², b = {self.b:g} N·m·s/rad'

    def model_reset(self) -> None:
        self.q = self.q0.copy()
        self.w = np.zeros(2)

    def model_advance(self, torque, dt_s):
        self.q, self.w = dc_motor_step(self.q, self.w, torque, dt_s, self.J, self.b)

    def model_positions(self):
        return self.q.copy()

    def model_velocities(self):
        return self.w.copy()


def main(args=None) -> int:
    """Console script ``dc_motor_driver``."""
    return run(DcMotorDriver, args=args)


if __name__ == '__main__':
    raise SystemExit(main())
