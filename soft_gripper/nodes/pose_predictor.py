"""``pose_predictor``: the open-loop static pose from joint angles (docs/model.md §8).

Subscribes ``/joint_states`` (angles only, never ground truth) and publishes
``/object_pose/predicted`` (frame ``gripper_base``, stamped with the joint
state's stamp) from the core's warm-started
:class:`soft_gripper.core.equilibrium.EquilibriumSolver`.

It runs at its own rate and never slows the loop it observes: its
``/joint_states`` subscription (raw, depth 1) belongs to a hidden helper node
(``_pose_predictor_input``) that no executor spins, so the 1 kHz stream wakes
nothing in this process — the middleware just keeps the latest sample — and a
timer at ``rate_hz`` (wall time) takes that sample, decodes it and solves. Repeated angles (a synchronous simulator offering the same
state again, a held grasp) reuse the last answer. Before it subscribes it
solves once (loading the compiled kernels) and logs ``pose_predictor: ready``,
which ``soft-gripper demo`` waits for.

The solver is warm-started: Newton from the last answer, and where that does
not end on a minimum (near the fold it can land on the saddle) the branch of
minima is continued with step control from the last grasp this node
published, then from the symmetric grasp (docs/model.md §8), so a grasp just
below the fold is still published and "no grasp" means beyond the bisected
fold.

When there is no grasp — :class:`NoEquilibrium` (no contact, contact lost,
cap edge, beyond the fold of minima; its ``quantity`` says which), or a
stationary point that is a saddle — it publishes nothing for that input and
logs why (throttled), and recovers by itself on the next valid input. On
Table II this happens in motion 7 (-15°, 25°), which is beyond the fold
(docs/model.md §8).
"""

from __future__ import annotations

import math
import time
from typing import Optional

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseStamped
from rclpy.node import Node
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import JointState

from . import messages as m
from .contract import LATEST_ONLY_QOS  # noqa: E402  (the contract's profile)
from .node_support import (
    DEFAULT_JOINT_NAMES,
    ParamSpec,
    Throttle,
    declare,
    hidden_node,
    run,
    steady_clock,
)

SPECS = (
    ParamSpec(
        'scene',
        'table2',
        'Scene (name or YAML path) whose physics and contact constants are used',
        read_only=True,
    ),
    ParamSpec(
        'joint_names', list(DEFAULT_JOINT_NAMES), 'Joint names, right finger first', read_only=True
    ),
    ParamSpec('frame_id', 'gripper_base', 'Frame of the published pose', read_only=True),
    ParamSpec(
        'log_throttle_s', 1.0, 'Least wall time between two "no grasp" lines, s', 0.0, 3600.0
    ),
    ParamSpec(
        'rate_hz',
        100.0,
        'Most solves per wall second (the latest joint state each time)',
        0.1,
        10000.0,
        read_only=True,
    ),
)


class PosePredictor(Node):
    """The predictor node; see the module docstring."""

    #: works from the joint states' stamps alone (watchdogs on the steady clock): no
    #: /clock subscription unless use_sim_time is set (node_support.follow_sim_clock)
    follows_clock = False

    def __init__(self, **kwargs):
        super().__init__('pose_predictor', **kwargs)
        p = declare(self, SPECS)
        from ..core.equilibrium import EquilibriumSolver
        from ..io.scene_files import load_scene

        self.scene = load_scene(p['scene'])
        self.solver = EquilibriumSolver(
            params=self.scene.gripper, effects=self.scene.effects, kappa=self.scene.kappa()
        )
        self.joint_names = list(p['joint_names'])
        self.frame_id = p['frame_id']
        self._log = Throttle(p['log_throttle_s'])
        self._last_q: Optional[np.ndarray] = None
        self._last_pose = None
        self.solved = self.published = self.refused = 0
        self._solve_times: list = []
        t0 = time.perf_counter()
        from ..core.equilibrium import NoEquilibrium

        q0 = self.scene.initial_joint_angles()
        try:  # loads the compiled kernels before the first state: a refusal
            self.solver.solve(*q0)  # (the undeformed contact holds nothing) loads them too
        except NoEquilibrium:
            pass
        self.solver.reset()
        warm = time.perf_counter() - t0
        self._pub = self.create_publisher(PoseStamped, '/object_pose/predicted', 10)
        self._diag_pub = self.create_publisher(DiagnosticArray, '/diagnostics', 10)
        # polled, not spun: the stream costs this process nothing between two solves
        # (a node of its own name: the launch's __node:= remap is this node's alone)
        self._input = hidden_node(self, '_pose_predictor_input')
        self._sub = self._input.create_subscription(
            JointState, '/joint_states', self._on_raw_state, LATEST_ONLY_QOS, raw=True
        )
        self.create_timer(1.0 / p['rate_hz'], self._on_timer, clock=steady_clock())
        self.create_timer(1.0, self._on_diagnostics, clock=steady_clock())
        self.get_logger().info(
            f"pose_predictor: ready (first solve {warm:.3f} s); scene {self.scene.name!r}, "
            f"joints {self.joint_names}, at most {p['rate_hz']:g} solves/s"
        )

    def _no_grasp(self, text: str) -> None:
        self.refused += 1
        self._log(self.get_logger().warn, 'no-grasp', f'no pose published: {text}')

    def _on_raw_state(self, data: bytes) -> None:  # pragma: no cover - never spun
        """Not called: the input node is polled by :meth:`_on_timer`."""

    def _on_timer(self) -> None:
        with self._sub.handle:  # rclpy's own take (what an executor does before a callback)
            taken = self._sub.handle.take_message(self._sub.msg_type, True)
        if taken is not None:
            self._on_joint_state(deserialize_message(taken[0], JointState))

    def destroy_node(self):
        self._input.destroy_node()
        return super().destroy_node()

    def _on_diagnostics(self) -> None:
        st, self._solve_times = self._solve_times, []
        values = {
            'solved_total': self.solved,
            'published_total': self.published,
            'no_grasp_total': self.refused,
            'solves_window': len(st),
            'solve_mean_us': float(np.mean(st) * 1e6) if st else 0.0,
        }
        self._diag_pub.publish(
            m.diagnostic_array(
                self.get_clock().now(), 'pose_predictor: solver', 'pose_predictor', 0, 'ok', values
            )
        )

    def _on_joint_state(self, msg: JointState) -> None:
        try:
            q, _, _ = m.joint_state_to_arrays(msg, self.joint_names, require=('position',))
        except ValueError as exc:
            self._log(self.get_logger().warn, 'bad-input', f'dropped a joint state: {exc}')
            return
        if self._last_q is not None and np.array_equal(q, self._last_q):
            pose = self._last_pose
        else:
            pose = self._solve(q)
            self._last_q, self._last_pose = q, pose
        if pose is not None:
            self._pub.publish(m.pose_stamped(msg.header.stamp, self.frame_id, *pose))
            self.published += 1

    def _solve(self, q):
        from ..core.equilibrium import NoEquilibrium

        self.solved += 1
        t0 = time.perf_counter()
        try:
            r = self.solver.solve(float(q[0]), float(q[1]))
        except NoEquilibrium as exc:
            self._no_grasp(str(exc))
            return None
        finally:
            self._solve_times.append(time.perf_counter() - t0)
        if not r.is_grasp:
            ev = np.array2string(r.hessian_eigenvalues, precision=3)
            self._no_grasp(
                f'the equilibrium at ({math.degrees(q[0]):.3f}, {math.degrees(q[1]):.3f}) deg '
                f'is a {r.stability} (Hessian eigenvalues {ev}), not a grasp'
            )
            return None
        return (r.x, r.y, r.theta)


def main(args=None) -> int:
    """Console script ``pose_predictor``."""
    return run(PosePredictor, args=args)


if __name__ == '__main__':
    raise SystemExit(main())
