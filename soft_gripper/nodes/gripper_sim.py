"""``gripper_sim``: the simulated hardware (docs/interfaces.md, hardware side + sim-only rows).

Integrates the core's pinch dynamics (:class:`soft_gripper.core.hardware.SimulatedGripper`)
for a scene under the joint torques it receives, held over each period
(zero-order hold), and publishes ``/joint_states``, the ground truth
``/object_pose/simulated``, the fingertip wrenches ``/fingertip/right/wrench``
and ``/fingertip/left/wrench``, an RViz ``MarkerArray`` on ``~/markers``, and
``/clock`` in lockstep. Pacing, watchdogs, ``~/reset`` and ``/diagnostics``
are those of :class:`~soft_gripper.nodes.hardware_node.HardwareNode`.

Actuator inertia
----------------
The paper's finger inertia (I_f = 125e-6 kg·m²) with its derivative gain
(K_D = 14 N·m·s/rad) is a continuous-time design: closed over a sampled
torque interface with period T it is unstable unless K_D·T/I < 2, i.e.
T < 18 µs (measured with the core: at T = 20 µs contact is lost after 1.5 ms;
at T = 1 ms after 2 ms). A real joint driven through a motor also has the
motor's rotor inertia reflected through its gearbox, which the paper's model
leaves out. ``actuator_inertia`` (default 0.05 kg·m², e.g. a 5 g·cm² rotor
behind a 100:1 gearbox) is added to each finger's inertia so that the 1 kHz
loop is stable (K_D·T/I = 0.28). Its margin for transport delay is a few
periods: Table II from the held start runs with the torque delayed by up to 4
periods and faults at 5 (the cap edge of the right fingertip passes 90° in
motion 2), measured with ``transport_delay_periods`` over ROS and offline with
:func:`soft_gripper.core.hardware.sampled_loop` (docs/performance.md, "Delay
margin"). So ``free_run`` pacing on a loaded machine, where answers come
several periods late, can fault (it is reported), and the synchronous modes,
where the delay is exactly ``transport_delay_periods``, are the ones for runs
that must not. The inertia changes only the fingers' transient: the settled
grasp is static and does not depend on inertia, and the joints still settle
on the paper's time scale K_D/K_P ≈ 47 ms (Table II: every motion within
0.17 s to 2°, offsets 0.4°–1.4°, equal to the equilibrium to < 1e-6 m).
"""

from __future__ import annotations

import dataclasses
import math

from geometry_msgs.msg import PoseStamped, WrenchStamped
from visualization_msgs.msg import MarkerArray

from . import messages as m
from .hardware_node import PUBLISH_DEPTH, HardwareNode
from .node_support import ParamSpec, run

INITIAL_STATES = ('grasp', 'scene')

SIM_SPECS = (
    ParamSpec(
        'scene',
        'table2',
        'Scene name (config/scenes/<name>.yaml) or YAML path: physics, initial state',
        read_only=True,
    ),
    ParamSpec(
        'initial_state',
        'grasp',
        "'grasp' (start and reset holding the object at initial_grasp_deg) or "
        "'scene' (the scene's own initial state)",
        read_only=True,
        additional='one of: grasp, scene',
    ),
    ParamSpec(
        'initial_grasp_deg',
        [6.0, 6.0],
        'Joint angles of the held start (initial_state: grasp), deg',
        read_only=True,
    ),
    ParamSpec(
        'actuator_inertia',
        0.05,
        'Reflected motor inertia added to each finger joint, kg·m² (see the module '
        'docstring: needed for a stable sampled torque loop)',
        0.0,
        100.0,
        read_only=True,
    ),
    ParamSpec(
        'integrator',
        'rosenbrock_w2',
        'Core integrator name (fixed-step Rosenbrock-W by default)',
        read_only=True,
    ),
    ParamSpec('frame_id', 'gripper_base', 'Frame of poses, wrenches and markers', read_only=True),
    ParamSpec(
        'wrench_rate_hz',
        100.0,
        'Rate of the fingertip wrench topics, Hz of simulated time (0: off)',
        0.0,
        100000.0,
    ),
    ParamSpec(
        'marker_rate_hz', 30.0, 'Rate of ~/markers, Hz of simulated time (0: off)', 0.0, 1000.0
    ),
    ParamSpec(
        'on_grasp_loss',
        'release',
        "At a grasp loss (a pad's contact opening, the cap edge, friction beyond the "
        "scene's mu): 'release' (the object falls to the floor, the fingers go on; "
        "/diagnostics WARN) or 'stop' (fault: frozen until ~/reset)",
        read_only=True,
        additional='one of: release, stop',
    ),
)


class GripperSim(HardwareNode):
    """The simulated gripper node; see the module docstring."""

    def __init__(self, **kwargs):
        super().__init__('gripper_sim', SIM_SPECS, **kwargs)
        self._pose_pub = self.create_publisher(PoseStamped, '/object_pose/simulated', PUBLISH_DEPTH)
        self._pose_msg = m.pose_stamped(0.0, self.frame_id, 0.0, 0.0, 0.0)  # refilled
        self._wrench_pubs = (
            self.create_publisher(WrenchStamped, '/fingertip/right/wrench', PUBLISH_DEPTH),
            self.create_publisher(WrenchStamped, '/fingertip/left/wrench', PUBLISH_DEPTH),
        )
        self._marker_pub = self.create_publisher(MarkerArray, '~/markers', 1)
        self._extras_step = -1

    # ------------------------------------------------------------ model
    def build_model(self, p: dict) -> None:
        from ..core.hardware import SimulatedGripper
        from ..io.scene_files import load_scene

        scene = load_scene(p['scene'])
        g = dataclasses.replace(scene.gripper, I_f=scene.gripper.I_f + p['actuator_inertia'])
        scene = dataclasses.replace(scene, gripper=g)
        if p['initial_state'] == 'grasp':
            scene = dataclasses.replace(scene, initial_grasp=self._grasp_angles(scene, p))
        self.scene = scene
        self.sim = SimulatedGripper(
            self.scene, integrator=p['integrator'], on_grasp_loss=p['on_grasp_loss']
        )
        # warm up (first-call costs: caches, compiled kernels) so that the first real
        # period is not late; then back to the initial state
        self.sim.advance([0.0, 0.0], self.period_s)
        self.sim.reset()
        self.frame_id = p['frame_id']
        self._rates = (p['wrench_rate_hz'], p['marker_rate_hz'])

    @staticmethod
    def _grasp_angles(scene, p) -> tuple:
        """initial_grasp_deg in rad, checked: two angles within the limits, a stable grasp."""
        from ..core.equilibrium import NoEquilibrium

        deg = list(p['initial_grasp_deg'])
        lo, hi = (math.degrees(v) for v in scene.joint_limits)
        if len(deg) != 2 or not all(isinstance(v, (int, float)) and lo <= v <= hi for v in deg):
            raise ValueError(
                f'initial_grasp_deg = {deg!r}: need two angles within the '
                f'joint limits [{lo:g}, {hi:g}] deg'
            )
        angles = tuple(math.radians(v) for v in deg)
        try:
            dataclasses.replace(scene, initial_grasp=angles).initial_q()
        except NoEquilibrium as exc:
            raise ValueError(
                f'initial_grasp_deg = {deg!r}: no stable grasp to start from '
                f'({exc}); choose other angles or initial_state: scene'
            ) from None
        return angles

    def check_model_values(self, values: dict):
        from ..core.validity import GRASP_LOSS_POLICIES

        if values['initial_state'] not in INITIAL_STATES:
            return (
                f"initial_state = {values['initial_state']!r}: must be one of "
                f"{', '.join(INITIAL_STATES)}"
            )
        if values['on_grasp_loss'] not in GRASP_LOSS_POLICIES:
            return (
                f"on_grasp_loss = {values['on_grasp_loss']!r}: must be one of "
                f"{', '.join(GRASP_LOSS_POLICIES)}"
            )
        return None

    def describe_model(self) -> str:
        start = (
            'undeformed contact'
            if self.scene.initial_grasp is None
            else 'grasp at '
            + str([round(math.degrees(v), 3) for v in self.scene.initial_grasp])
            + ' deg'
        )
        return (
            f"gripper_sim: scene {self.scene.name!r} ({self.scene.source}), "
            f"integrator {self.sim.integrator_name}, finger inertia "
            f"{self.scene.gripper.I_f:g} kg·m², initial state: {start}, "
            f"on grasp loss: {self.sim.on_grasp_loss}"
        )

    def apply_model_values(self, values: dict) -> None:
        self._rates = (values['wrench_rate_hz'], values['marker_rate_hz'])

    def model_advance(self, torque, dt_s):
        held = not self.sim.released
        self.sim.advance(torque, dt_s)
        if held and self.sim.released:
            self.get_logger().warn(f'{self.sim.release_text()} ({self.sim.release.message})')

    def model_warning(self):
        return self.sim.release_text() or None

    def model_reset(self):
        self.sim.reset()
        self._extras_step = -1

    def model_positions(self):
        return self.sim.joint_positions()

    def model_velocities(self):
        return self.sim.joint_velocities()

    def _every(self, rate_hz: float) -> int:
        return 0 if rate_hz <= 0 else max(1, int(round(1.0 / (rate_hz * self.period_s))))

    def publish_extras(self, stamp, step: int) -> None:
        if self._pose_pub.get_subscription_count():  # see _publish_state: no reader,
            x, y, th = self.sim.object_pose()  # no cost
            self._pose_pub.publish(m.refill_pose_stamped(self._pose_msg, stamp, x, y, th))
        if step == self._extras_step:
            return  # the state was published before (held or offered again)
        self._extras_step = step
        every_w, every_m = self._every(self._rates[0]), self._every(self._rates[1])
        if (
            every_w
            and step % every_w == 0
            and any(pub.get_subscription_count() for pub in self._wrench_pubs)
        ):
            w = self.sim.contact_wrenches()
            for pub, row in zip(self._wrench_pubs, w):
                pub.publish(m.wrench_stamped(stamp, self.frame_id, *row))
        if every_m and step % every_m == 0 and self._marker_pub.get_subscription_count():
            self._marker_pub.publish(
                m.gripper_markers(
                    stamp, self.frame_id, self.scene.gripper, self.sim.full_coordinates()
                )
            )


def main(args=None) -> int:
    """Console script ``gripper_sim``."""
    return run(GripperSim, args=args)


if __name__ == '__main__':
    raise SystemExit(main())
