"""Sweeps and Monte Carlo over scenes: spec -> points -> backend -> resumable table.

ROS-free (``test/test_core_is_ros_free.py``): imports the core, io and an
identification result's JSON, never the nodes.  The core does not know it is
being swept: every point is one ordinary ``EquilibriumSolver.solve`` or
``simulate`` call (docs/sweeps.md).

    spec = load_spec("grasp_map.yaml")
    info = run(spec, "out/", workers=2)        # or scheduler="local" / "tcp://host:8786"
"""

from .run import Progress, SweepError, run
from .spec import Spec, SpecError, load_spec

__all__ = ["Progress", "Spec", "SpecError", "SweepError", "load_spec", "run"]
