"""One batch of points -> rows: the same core calls ``predict`` and ``simulate`` make.

Rows are plain dicts of numbers and strings with a fixed set of columns
(:func:`columns`); nothing in a row depends on the machine or the worker (no
wall times), so the same spec gives the same table serially, over processes
and on a cluster.  A predict row depends on its point alone
(:meth:`~soft_gripper.core.equilibrium.EquilibriumSolver.solve_own`: no warm
start), a simulate row on its point's scene alone, so neither depends on the
batch, on which worker ran what before, or on the order of the points.

A worker keeps what is costly to build between batches (:data:`_CACHE`: the
scenes of the points and their compiled solvers, loaded once per process).
"""

from __future__ import annotations

import csv
import io
import math
from collections import OrderedDict

import numpy as np

from .spec import ANGLE_KEYS, build_scene, scene_overrides

#: class of a stationary point that Newton found, by its Hessian
_STABILITY_CLASS = {
    "minimum": "stable",
    "saddle": "saddle",
    "maximum": "maximum",
    "neutral": "neutral",
}
#: class of a refused prediction, by :attr:`NoEquilibrium.quantity`; a quantity not
#: listed is its own class (a new quantity of the core shows up in the table by name)
_QUANTITY_CLASS = {
    "fold": "beyond_fold",
    "cap_edge_angle": "cap_edge",
    "no_contact": "no_contact",
    "stability": "no_squeeze",
}

PREDICT_COLUMNS = (
    "class",
    "stability",
    "x_m",
    "y_m",
    "theta_obj_rad",
    "dn1_m",
    "dn2_m",
    "normal_force1_N",
    "normal_force2_N",
    "iterations",
    "method",
    "quantity",
    "diagnosis",
)
#: per motion of a simulate point (prefixed ``m<index>_``)
MOTION_COLUMNS = (
    "outcome",
    "theta1_deg",
    "theta2_deg",
    "offset1_deg",
    "offset2_deg",
    "x_m",
    "y_m",
    "theta_obj_rad",
    "dn1_m",
    "dn2_m",
    "min_normal_force_N",
    "max_friction_ratio",
    "tension",
)
SIMULATE_COLUMNS = ("status", "quantity", "stop_time_s", "diagnosis")


def classify_failure(exc) -> str:
    """The map class of a :class:`~soft_gripper.core.equilibrium.NoEquilibrium`."""
    q = str(exc.quantity)
    if q == "dn" and exc.limit is not None and exc.value is not None:
        # below the limit: contact lost, or a fingertip that only touches; at or above it:
        # the deformation reaches the fingertip's radius a
        return "no_contact" if exc.value < exc.limit else "dn_at_radius"
    return _QUANTITY_CLASS.get(q, q)


def columns(payload) -> list:
    """The table's columns: ``point``, the swept keys, then the results."""
    head = ["point"] + list(payload["keys"])
    if payload["compute"] == "predict":
        return head + list(PREDICT_COLUMNS)
    motion = [f"m{i}_{c}" for i in range(1, payload["n_motions"] + 1) for c in MOTION_COLUMNS]
    return head + list(SIMULATE_COLUMNS) + motion


class _Worker:
    """What one process keeps warm for a spec: scenes and solvers by overrides."""

    def __init__(self, payload):
        self.payload = payload
        self.keys = list(payload["keys"])
        self.scenes: OrderedDict = OrderedDict()
        self.solvers: dict = {}

    def scene(self, ov):
        k = tuple(sorted(ov.items()))
        if k not in self.scenes:
            self.scenes[k] = build_scene(
                self.payload["scene_data"], self.payload["scene_source"], ov
            )
            if len(self.scenes) > 256:
                old, _ = self.scenes.popitem(last=False)
                self.solvers.pop(old, None)
        return k, self.scenes[k]

    def solver(self, k, scene):
        if k not in self.solvers:
            from ..core.equilibrium import EquilibriumSolver

            # used through solve_own: the branch of minima from the symmetric grasp, never
            # the warm start or the last grasp (a point's class and pose are its own)
            self.solvers[k] = EquilibriumSolver(
                scene.gripper, scene.effects, scene.kappa(), initial_pose=scene.initial_pose
            )
        return self.solvers[k]

    def run(self, ids, values) -> list:
        if self.payload["compute"] == "predict":
            return self._predict(ids, values)
        return [self._simulate(i, v) for i, v in zip(ids, values)]

    def _head(self, i, v) -> dict:
        return {"point": int(i), **{k: float(x) for k, x in zip(self.keys, v)}}

    def _predict(self, ids, values) -> list:
        from ..core.equilibrium import NoEquilibrium
        from ..core.scene import SceneError

        rows, last = [], None
        fixed = self.payload["fixed_angles_deg"]
        ia = [self.keys.index(k) if k in self.keys else None for k in ANGLE_KEYS]
        # a map over the joint angles alone has one scene: looked up once, not per point
        angles_only = all(k in ANGLE_KEYS for k in self.keys)
        for i, v in zip(ids, values.tolist()):
            row = {"point": int(i), **dict(zip(self.keys, v))}
            deg = [v[j] if j is not None else fixed[n] for n, j in enumerate(ia)]
            try:
                if not angles_only or last is None:
                    k, scene = self.scene(scene_overrides(self.keys, v))
            except (KeyError, SceneError) as e:
                rows.append(_refused(row, e, PREDICT_COLUMNS))
                continue
            solver = self.solver(k, scene)
            last = k
            try:
                # the point's own answer, not the path's (a warm start from the row's
                # last point finds, where two branches coexist, what the mirrored
                # column's does not)
                r = solver.solve_own(math.radians(deg[0]), math.radians(deg[1]))
            except NoEquilibrium as e:
                row.update(_BLANK_PREDICT)
                row.update(
                    {
                        "class": classify_failure(e),
                        "quantity": str(e.quantity),
                        "diagnosis": e.reason,
                    }
                )
                rows.append(row)
                continue
            except Exception as e:  # noqa: BLE001 - recorded, never a lost row
                rows.append(_raised(row, e, PREDICT_COLUMNS))
                continue
            row.update(
                {
                    "class": _STABILITY_CLASS.get(r.stability, r.stability),
                    "stability": r.stability,
                    "x_m": r.x,
                    "y_m": r.y,
                    "theta_obj_rad": r.theta,
                    "dn1_m": float(r.dn[0]),
                    "dn2_m": float(r.dn[1]),
                    "normal_force1_N": float(r.normal_force[0]),
                    "normal_force2_N": float(r.normal_force[1]),
                    "iterations": int(r.iterations),
                    "method": r.method,
                    "quantity": "",
                    "diagnosis": "",
                }
            )
            rows.append(row)
        return rows

    def _simulate(self, i, v) -> dict:
        from ..core.scene import SceneError
        from ..core.simulation import simulate
        from ..core.validity import SimulationError

        row = self._head(i, v)
        cols = columns(self.payload)[len(self.keys) + 1 :]
        try:
            _, scene = self.scene(scene_overrides(self.keys, v))
        except (KeyError, SceneError) as e:
            return _refused(row, e, cols)
        diagnosis = None
        try:
            result = simulate(scene)
        except SimulationError as e:
            diagnosis, result = e.diagnosis, e.partial
        except Exception as e:  # noqa: BLE001 - recorded, never a lost row
            return _raised(row, e, cols)
        row.update(_blank(cols))
        if diagnosis is None:
            row.update({"status": "completed"})
        else:
            row.update(
                {
                    "status": "stopped",
                    "quantity": diagnosis.quantity,
                    "stop_time_s": float(diagnosis.time_s),
                    "diagnosis": diagnosis.message,
                }
            )
        motions = [] if result is None else list(result.motions)
        n = self.payload["n_motions"]
        for j in range(1, n + 1):
            row[f"m{j}_outcome"] = "not_reached"
        for m in motions[:n]:
            p = f"m{m.index}_"
            stopped_here = diagnosis is not None and m.t_start_s <= diagnosis.time_s <= m.t_end_s
            row[p + "outcome"] = "stopped" if stopped_here else "tension" if m.tension else "held"
            th = [math.degrees(x) for x in m.theta]
            de = [math.degrees(x) for x in m.desired]
            row.update(
                {
                    p + "theta1_deg": th[0],
                    p + "theta2_deg": th[1],
                    p + "offset1_deg": th[0] - de[0],
                    p + "offset2_deg": th[1] - de[1],
                    p + "x_m": float(m.pose[0]),
                    p + "y_m": float(m.pose[1]),
                    p + "theta_obj_rad": float(m.pose[2]),
                    p + "dn1_m": float(m.dn[0]),
                    p + "dn2_m": float(m.dn[1]),
                    p + "min_normal_force_N": float(m.min_normal_force),
                    p + "max_friction_ratio": float(m.max_friction_ratio),
                    p + "tension": bool(m.tension),
                }
            )
        return row


def _blank(cols) -> dict:
    return {c: "" for c in cols}


_BLANK_PREDICT = _blank(PREDICT_COLUMNS)


def _refused(row, exc, cols) -> dict:
    """A point whose scene the scene loader refuses (a cross-check of two axes)."""
    row.update(_blank(cols))
    first = "class" if "class" in cols else "status"
    row.update(
        {
            first: "refused",
            "quantity": "scene",
            "diagnosis": f"the point's scene is refused: "
            f"{exc.args[0] if isinstance(exc, KeyError) else exc}",
        }
    )
    return row


def _raised(row, exc, cols) -> dict:
    """A point whose run raised something the core does not diagnose."""
    row.update(_blank(cols))
    first = "class" if "class" in cols else "status"
    row.update(
        {
            first: "error",
            "quantity": type(exc).__name__,
            "diagnosis": f"the run raised {type(exc).__name__}: {exc} (rerun this point "
            f"alone with soft-gripper predict/simulate to see where)",
        }
    )
    return row


#: per process: the worker of the last spec (a worker process serves one sweep at a time)
_CACHE: dict = {}


def run_batch(payload, ids, values) -> list:
    """Rows of the points ``ids`` (values ``(len(ids), len(keys))``), in that order."""
    w = _CACHE.get(payload["digest"])
    if w is None:
        _CACHE.clear()
        w = _CACHE[payload["digest"]] = _Worker(payload)
    return w.run(list(ids), np.asarray(values, float).reshape(len(ids), -1))


def _format(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        # shortest round-trip: the same float, the same text (a numpy float as the
        # float it is, not numpy's repr "np.float64(...)")
        return repr(float(v))
    return str(v)


def rows_text(cols, rows) -> str:
    """The CSV lines of ``rows`` in the order ``cols`` (the table's one text form)."""
    blanks = [""] * len(cols)

    def cells(r):
        # a float and a str are written as they are (csv writes a float as its repr);
        # _format for the rest (bools, ints, numpy scalars)
        return [
            v if type(v) is float or type(v) is str else _format(v)
            for v in map(r.get, cols, blanks)
        ]

    buf = io.StringIO()
    csv.writer(buf, lineterminator="\n").writerows(map(cells, rows))
    return buf.getvalue()


def batch_text(payload, ids, values) -> tuple:
    """``(len(ids), CSV lines as UTF-8 bytes)`` of :func:`run_batch`: the worker formats
    and encodes its rows (the writing process only appends the bytes; at ~8 µs a row the
    formatting is a tenth of a predict point's cost, and would otherwise queue in the one
    process that writes)."""
    rows = run_batch(payload, ids, values)
    return len(rows), rows_text(columns(payload), rows).encode()


def batches_text(payload, batches) -> list:
    """``[(k, batch_text(...)), ...]`` of several batches ``[(k, ids, values), ...]`` in one
    call (one Dask task): each batch's rows as alone."""
    return [(k, batch_text(payload, ids, values)) for k, ids, values in batches]
