"""In-process composition: gripper_sim, pid_controller and pose_predictor in one executor.

Every node class of this package only wires its interfaces in ``__init__``,
so any of them can share a process (and a single-threaded executor) with the
others, which saves the middleware's inter-process hops::

    python -m soft_gripper.nodes.composed --ros-args -p pacing:=lockstep -p use_sim_time:=true

Global ``-p`` parameters go to every node that declares them.
"""

from __future__ import annotations

import sys

from .gripper_sim import GripperSim
from .node_support import run
from .pid_controller import PidControllerNode
from .pose_predictor import PosePredictor


def main(args=None) -> int:
    return run(
        GripperSim, PidControllerNode, PosePredictor, args=sys.argv if args is None else args
    )


if __name__ == '__main__':
    raise SystemExit(main())
