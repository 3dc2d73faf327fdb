"""Sweep specifications: YAML -> validated :class:`Spec` -> the table of points.

A spec (docs/sweeps.md)::

    scene: table2                  # name in config/scenes or a path (relative to the spec)
    compute: predict               # or simulate
    predict: {theta_deg: [6, 6]}   # predict's joint angles where they are no axis
    grid:                          # outer product, the last key varies fastest
      theta1_deg: {start: -30, stop: 30, num: 61}
      gripper.E: {values: [2.0e+5, 2.32e+5]}
    samples:                       # each grid point is run once per sample
      n: 200
      seed: 1
      method: random               # or lhs (Latin hypercube) for the uniform keys
      uniform: {pid.kp: [250, 350]}
      normal: {from: identify.json, scale: 1.0, keys: [gripper.E]}
    batch: 64                      # points per task (default: chosen from the work)

Keys are dotted paths into the scene's YAML (``gripper.E``, ``pid.<gain>``,
``initial_state.theta1_deg``, ``schedule.hold_s``, list entries by index:
``schedule.motions_deg.0.1``); ``theta1_deg`` / ``theta2_deg`` are predict's
joint angles.  Nothing here knows a parameter's name: a key is checked by
building the scene with it (:func:`soft_gripper.core.scene.scene_from_dict`,
whose dataclasses hold the names, units and bounds), so a renamed gain is
found where the scene finds it.
"""

from __future__ import annotations

import copy
import hashlib
import json
import math
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Mapping, Optional

import numpy as np

from ..core.scene import SceneError

#: predict's joint-angle keys (degrees, as every ``_deg`` key)
ANGLE_KEYS = ("theta1_deg", "theta2_deg")
COMPUTE = ("predict", "simulate")
_TOP = {"scene", "compute", "predict", "grid", "samples", "batch", "name"}


class SpecError(SceneError):
    """A spec refused before any work: ``source: key = value: reason`` (the scene's form)."""


@dataclass(frozen=True)
class Spec:
    """A validated sweep.

    Attributes
    ----------
    source : str
        The spec file.
    compute : {"predict", "simulate"}
    scene_data : dict
        The base scene's YAML mapping (overrides are applied to a copy).
    scene_source : str
        The base scene's file.
    keys : tuple of str
        The swept keys, in column order (grid keys, then sampled keys).
    points : ndarray, shape (n_points, len(keys))
        Every point's values; row ``i`` is point ``i``.
    fixed_angles_deg : (float, float) or None
        predict's joint angles when they are no axis.
    batch : int
        Points per task.
    grid_shape : tuple of int
        Lengths of the grid axes (``()`` without a grid); ``n_samples`` per grid point.
    """

    source: str
    compute: str
    scene_data: dict
    scene_source: str
    keys: tuple
    points: np.ndarray
    fixed_angles_deg: Optional[tuple]
    batch: int
    grid_keys: tuple = ()
    grid_shape: tuple = ()
    n_samples: int = 1
    name: str = "sweep"
    n_motions: int = 0
    description: dict = field(default_factory=dict)

    @property
    def n_points(self) -> int:
        return int(self.points.shape[0])

    def digest(self) -> str:
        """sha256 of what determines the table (the scene, the keys, every point, the
        computation): a resumed sweep must be this sweep."""
        h = hashlib.sha256()
        h.update(
            json.dumps(
                [self.compute, self.scene_data, list(self.keys), self.fixed_angles_deg, self.batch],
                sort_keys=True,
                default=str,
            ).encode()
        )
        h.update(np.ascontiguousarray(self.points, dtype=np.float64).tobytes())
        return h.hexdigest()

    def payload(self) -> dict:
        """What a worker needs to evaluate points (picklable, small)."""
        return {
            "compute": self.compute,
            "scene_data": self.scene_data,
            "scene_source": self.scene_source,
            "keys": list(self.keys),
            "fixed_angles_deg": self.fixed_angles_deg,
            "n_motions": self.n_motions,
            "digest": self.digest(),
        }


# ------------------------------------------------------------------ scene overrides
def _split(key: str) -> list:
    return [int(p) if p.isdigit() else p for p in key.split(".")]


def apply_overrides(data: Mapping, overrides: Mapping[str, float]) -> dict:
    """A deep copy of the scene mapping ``data`` with the dotted keys set.

    Missing intermediate mappings are created (``gripper.E`` in a scene without
    ``gripper:``); a list index must exist.

    Raises
    ------
    KeyError
        A path runs through a value that is no mapping or list, or past a list's end
        (the message says where).
    """
    out = copy.deepcopy(dict(data))
    for key, value in overrides.items():
        parts = _split(key)
        node = out
        for i, p in enumerate(parts[:-1]):
            if isinstance(node, dict):
                nxt = node.get(p)
                if nxt is None:
                    nxt = node[p] = {}
            elif isinstance(node, list) and isinstance(p, int) and p < len(node):
                nxt = node[p]
            else:
                raise KeyError(
                    f"{'.'.join(map(str, parts[: i + 1]))} is not a mapping or "
                    f"a list entry of the scene"
                )
            if not isinstance(nxt, (dict, list)):
                raise KeyError(
                    f"{'.'.join(map(str, parts[: i + 1]))} holds {nxt!r}, not a mapping or list"
                )
            if isinstance(nxt, list):
                nxt = node[p] = list(nxt)
            node = nxt
        last = parts[-1]
        if isinstance(node, list):
            if not (isinstance(last, int) and last < len(node)):
                raise KeyError(f"{key}: index {last} is beyond the list's {len(node)} entries")
        node[last] = float(value)
    return out


def scene_overrides(keys, values) -> dict:
    """The scene keys of one point (predict's joint angles left out)."""
    return {k: float(v) for k, v in zip(keys, values) if k not in ANGLE_KEYS}


# ------------------------------------------------------------------ loading
def _load_yaml(path: Path) -> dict:
    import yaml

    try:
        data = yaml.safe_load(path.read_text())
    except OSError as e:
        raise SpecError(str(path), "<file>", None, f"cannot be read: {e.strerror}") from None
    except yaml.YAMLError as e:
        raise SpecError(str(path), "<yaml>", None, f"is not valid YAML: {e}") from None
    if not isinstance(data, dict) or not data:
        raise SpecError(str(path), "<top>", data, "a spec must be a non-empty mapping")
    return data


def _number(src, key, v) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        raise SpecError(src, key, v, "must be a finite number")
    return float(v)


def _refuse_unknown(src, prefix: str, mapping: Mapping, known) -> None:
    """Refuse the first key of ``mapping`` not in ``known`` (alphabetically), naming it
    as ``prefix + key`` with its value and the known keys."""
    bad = sorted(set(mapping) - set(known))
    if bad:
        raise SpecError(
            src,
            prefix + str(bad[0]),
            mapping[bad[0]],
            f"unknown key (known: {', '.join(sorted(known))})",
        )


def _axis_values(src, key, ax) -> np.ndarray:
    """The values of one grid axis: ``{values: [...]}`` or ``{start, stop, num}``."""
    where = f"grid.{key}"
    if isinstance(ax, list):
        ax = {"values": ax}
    if not isinstance(ax, Mapping):
        raise SpecError(src, where, ax, "must be {values: [...]} or {start, stop, num}")
    if "values" in ax:
        if set(ax) - {"values"}:
            raise SpecError(src, where, dict(ax), "values takes no start/stop/num beside it")
        vals = ax["values"]
        if not isinstance(vals, list) or not vals:
            raise SpecError(src, f"{where}.values", vals, "empty axis: give at least one value")
        return np.array([_number(src, f"{where}.values[{i}]", v) for i, v in enumerate(vals)])
    unknown = set(ax) - {"start", "stop", "num"}
    if unknown or len(ax) != 3:
        raise SpecError(
            src, where, dict(ax), "needs exactly start, stop and num (or values: [...])"
        )
    num = ax["num"]
    if isinstance(num, bool) or not isinstance(num, int) or num < 1:
        raise SpecError(src, f"{where}.num", num, "empty axis: num must be an integer >= 1")
    lo, hi = _number(src, f"{where}.start", ax["start"]), _number(src, f"{where}.stop", ax["stop"])
    return np.linspace(lo, hi, num)


def read_identification(path: Path, src: str, keys=None):
    """Mean and covariance of an identification result (``soft-gripper identify --json``).

    The mean is ``parameters[].value``; the covariance ``covariance.matrix`` in the order
    of ``covariance.names``.  ``keys`` selects a subset (default: every name of the
    covariance).

    Returns
    -------
    names : list of str
    mean : ndarray, shape (k,)
    cov : ndarray, shape (k, k)
    """
    where = "samples.normal.from"
    try:
        doc = json.loads(path.read_text())
    except OSError as e:
        raise SpecError(src, where, str(path), f"cannot be read: {e.strerror}") from None
    except json.JSONDecodeError as e:
        raise SpecError(src, where, str(path), f"is not valid JSON: {e}") from None
    try:
        params = {p["name"]: p for p in doc["parameters"]}
        names = list(doc["covariance"]["names"])
        matrix = np.array(doc["covariance"]["matrix"], dtype=float)
    except (KeyError, TypeError, ValueError) as e:
        raise SpecError(
            src,
            where,
            str(path),
            f"not an identification result: needs "
            f"parameters[].name/value and covariance.names/matrix ({e!r})",
        ) from None
    if matrix.shape != (len(names), len(names)):
        raise SpecError(
            src,
            where,
            str(path),
            f"covariance.matrix is {matrix.shape}, names has {len(names)} entries",
        )
    keys = names if keys is None else list(keys)
    idx = []
    for k in keys:
        if k not in names or k not in params:
            raise SpecError(
                src,
                "samples.normal.keys",
                k,
                f"not in {path.name}'s covariance and parameters (has: {', '.join(names)})",
            )
        idx.append(names.index(k))
    mean = np.array(
        [_number(src, f"{path.name}: parameters[{k}].value", params[k]["value"]) for k in keys]
    )
    cov = matrix[np.ix_(idx, idx)]
    if not np.all(np.isfinite(cov)) or not np.allclose(cov, cov.T, rtol=1e-9, atol=0):
        raise SpecError(src, where, str(path), "covariance.matrix must be finite and symmetric")
    if np.min(np.linalg.eigvalsh(0.5 * (cov + cov.T))) < -1e-12 * max(np.max(np.abs(cov)), 1e-300):
        raise SpecError(src, where, str(path), "covariance.matrix is not positive semidefinite")
    return keys, mean, cov


def _samples(src, base: Path, s: Mapping):
    """Sampled keys and an (n, k) array of their values (seeded)."""
    _refuse_unknown(src, "samples.", s, {"n", "seed", "method", "uniform", "normal"})
    n = s.get("n")
    if isinstance(n, bool) or not isinstance(n, int) or n < 1:
        raise SpecError(src, "samples.n", n, "must be an integer >= 1")
    seed = s.get("seed", 0)
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise SpecError(src, "samples.seed", seed, "must be an integer >= 0")
    method = s.get("method", "random")
    if method not in ("random", "lhs"):
        raise SpecError(src, "samples.method", method, "must be random or lhs")
    rng = np.random.default_rng(seed)
    keys, cols = [], []
    uni = s.get("uniform") or {}
    if not isinstance(uni, Mapping):
        raise SpecError(src, "samples.uniform", uni, "must map keys to [lo, hi]")
    if uni:
        lo, hi = [], []
        for k, r in uni.items():
            if not (isinstance(r, list) and len(r) == 2):
                raise SpecError(src, f"samples.uniform.{k}", r, "must be [lo, hi]")
            a, b = (_number(src, f"samples.uniform.{k}", v) for v in r)
            if not a <= b:
                raise SpecError(src, f"samples.uniform.{k}", r, "needs lo <= hi")
            keys.append(str(k))
            lo.append(a)
            hi.append(b)
        if method == "lhs":
            # one stratum per sample and key, strata shuffled independently per key
            u = (
                rng.permuted(np.tile(np.arange(n), (len(lo), 1)), axis=1).T
                + rng.random((n, len(lo)))
            ) / n
        else:
            u = rng.random((n, len(lo)))
        cols.append(np.asarray(lo) + u * (np.asarray(hi) - np.asarray(lo)))
    norm = s.get("normal")
    if norm is not None:
        if not isinstance(norm, Mapping) or "from" not in norm:
            raise SpecError(
                src, "samples.normal", norm, "must be {from: RESULT.json, scale: 1.0, keys: [...]}"
            )
        _refuse_unknown(src, "samples.normal.", norm, {"from", "scale", "keys"})
        scale = _number(src, "samples.normal.scale", norm.get("scale", 1.0))
        if scale < 0:
            raise SpecError(src, "samples.normal.scale", scale, "must be >= 0")
        path = Path(norm["from"])
        if not path.is_absolute():
            path = base / path
        nkeys, mean, cov = read_identification(path, src, norm.get("keys"))
        dup = set(nkeys) & set(keys)
        if dup:
            raise SpecError(
                src, "samples.normal.keys", sorted(dup)[0], "is sampled uniformly as well"
            )
        # scale multiplies the standard deviations: scale 0 gives the mean exactly
        # (z * 0 = 0), so every sample is the nominal run
        w, v = np.linalg.eigh(0.5 * (cov + cov.T))
        root = v * np.sqrt(np.clip(w, 0.0, None))
        z = rng.standard_normal((n, len(nkeys)))
        cols.append(mean + scale * (z @ root.T))
        keys += nkeys
    if not keys:
        raise SpecError(src, "samples", dict(s), "names no key: give uniform: and/or normal:")
    return keys, np.hstack(cols)


def load_spec(path: str | os.PathLike) -> Spec:
    """Read and validate a sweep spec; every point's scene is checked here.

    Raises
    ------
    SpecError
        Naming the file, the key and the value: an unknown key, a value outside the
        parameter's bounds, an empty axis, a scene that does not load.
    """
    path = Path(path)
    if not path.is_file():
        raise SpecError(str(path), "<file>", None, "does not exist")
    src = str(path)
    data = _load_yaml(path)
    _refuse_unknown(src, "", data, _TOP)
    compute = data.get("compute", "predict")
    if compute not in COMPUTE:
        raise SpecError(src, "compute", compute, f"must be one of {', '.join(COMPUTE)}")
    scene_data, scene_source = _base_scene(src, path.parent, data.get("scene", "table2"))

    grid = data.get("grid") or {}
    if not isinstance(grid, Mapping):
        raise SpecError(src, "grid", grid, "must map keys to axes")
    grid_keys = [str(k) for k in grid]
    axes = [_axis_values(src, k, grid[k]) for k in grid_keys]
    s_keys, s_vals = ([], np.zeros((1, 0)))
    if data.get("samples") is not None:
        if not isinstance(data["samples"], Mapping):
            raise SpecError(src, "samples", data["samples"], "must be a mapping")
        s_keys, s_vals = _samples(src, path.parent, data["samples"])
    dup = set(grid_keys) & set(s_keys)
    if dup:
        raise SpecError(src, sorted(dup)[0], None, "is both a grid axis and sampled")
    keys = grid_keys + list(s_keys)
    if not keys:
        raise SpecError(src, "grid", None, "the spec names no axis: give grid: and/or samples:")
    if axes:
        mesh = np.stack([m.ravel() for m in np.meshgrid(*axes, indexing="ij")], axis=1)
    else:
        mesh = np.zeros((1, 0))
    points = np.hstack(
        [np.repeat(mesh, s_vals.shape[0], axis=0), np.tile(s_vals, (mesh.shape[0], 1))]
    )

    fixed = None
    pred = data.get("predict")
    if compute == "predict":
        missing = [k for k in ANGLE_KEYS if k not in keys]
        if missing:
            if not isinstance(pred, Mapping) or "theta_deg" not in pred:
                raise SpecError(
                    src,
                    "predict.theta_deg",
                    None,
                    f"{' and '.join(missing)} is no axis: give predict: "
                    f"{{theta_deg: [THETA1, THETA2]}}",
                )
            th = pred["theta_deg"]
            if not (isinstance(th, list) and len(th) == 2):
                raise SpecError(src, "predict.theta_deg", th, "must be [THETA1, THETA2]")
            fixed = tuple(_number(src, f"predict.theta_deg[{i}]", v) for i, v in enumerate(th))
    else:
        for k in ANGLE_KEYS:
            if k in keys:
                raise SpecError(
                    src,
                    k,
                    None,
                    "is predict's joint angle; a simulate sweep "
                    "names scene keys (initial_state.theta1_deg, "
                    "schedule.motions_deg.0.0, ...)",
                )
        if pred is not None:
            raise SpecError(src, "predict", pred, "only for compute: predict")
    batch = data.get("batch")
    if batch is None:
        batch = default_batch(compute, grid_keys, axes, points.shape[0])
    if isinstance(batch, bool) or not isinstance(batch, int) or batch < 1:
        raise SpecError(src, "batch", batch, "must be an integer >= 1")
    name = str(data.get("name", path.stem))
    spec = Spec(
        src,
        compute,
        scene_data,
        scene_source,
        tuple(keys),
        points,
        fixed,
        batch,
        tuple(grid_keys),
        tuple(len(a) for a in axes),
        int(s_vals.shape[0]),
        name,
        description={
            "grid": {k: [float(a[0]), float(a[-1]), len(a)] for k, a in zip(grid_keys, axes)},
            "samples": data.get("samples"),
        },
    )
    n_motions = check_points(spec, axes)
    return _replace(spec, n_motions=n_motions)


def _replace(spec, **kw):
    import dataclasses

    return dataclasses.replace(spec, **kw)


def default_batch(compute, grid_keys, axes, n_points) -> int:
    """Points per task: a grid row for predict maps (the symmetric grasps of a row's
    mean angles are remembered by the worker), else enough work per task to hide a
    scheduler's ~1 ms per task."""
    if compute == "predict":
        return int(min(max(len(axes[-1]) if axes else 256, 16), 4096)) if grid_keys else 256
    return 4


def _base_scene(src, base: Path, name):
    from ..io.scene_files import load_scene, load_yaml, resolve_scene_path

    if not isinstance(name, str) or not name:
        raise SpecError(src, "scene", name, "must be a scene name or YAML path")
    cand = base / name
    ref = str(cand) if (name.endswith((".yaml", ".yml")) and cand.is_file()) else name
    try:
        p = resolve_scene_path(ref)
        load_scene(p)  # the base scene itself must load
        return load_yaml(p), str(p)
    except (SceneError, FileNotFoundError) as e:
        raise SpecError(src, "scene", name, f"the scene does not load: {e}") from None


def build_scene(scene_data, scene_source, overrides):
    """The scene of one point (raises KeyError / SceneError on a refused key)."""
    from ..core.scene import scene_from_dict

    return scene_from_dict(
        apply_overrides(scene_data, overrides),
        source=f"{scene_source} with {overrides}" if overrides else scene_source,
    )


def check_points(spec: Spec, axes) -> int:
    """Refuse a spec whose keys or values the scene refuses, before any work.

    A grid axis is checked value by value with the other keys at the base scene
    (the product of two admissible values can still be refused by a cross-check of
    the scene, e.g. ``a < W_obj``: such a point is a row with its diagnosis); every
    sampled point is checked whole.  predict's joint angles are checked against the
    scene's joint limits.

    Returns
    -------
    int
        The base scene's number of motions (the per-motion columns of simulate).
    """
    src = spec.source

    def refuse(key, value, overrides):
        try:
            return build_scene(spec.scene_data, spec.scene_source, overrides)
        except KeyError as e:
            raise SpecError(src, key, value, f"not a key of the scene: {e.args[0]}") from None
        except SceneError as e:
            raise SpecError(src, key, value, f"refused by the scene: {e}") from None

    base = refuse("scene", spec.scene_source, {})
    # the limits are stored in rad: their degrees again carry ~1e-14 deg of rounding
    lo, hi = (round(math.degrees(v), 9) for v in base.joint_limits)
    for j, key in enumerate(spec.keys):
        col = spec.points[:, j]
        if key in ANGLE_KEYS:
            bad = col[(col < lo) | (col > hi)]
            if bad.size:
                raise SpecError(
                    src,
                    key,
                    float(bad[0]),
                    f"outside the joint limits [{lo:g}, {hi:g}] deg of {spec.scene_source}",
                )
            continue
        if key in spec.grid_keys:
            for v in axes[spec.grid_keys.index(key)]:
                refuse(key, float(v), {key: float(v)})
    if spec.fixed_angles_deg is not None:
        for k, v in zip(ANGLE_KEYS, spec.fixed_angles_deg):
            if not lo <= v <= hi:
                raise SpecError(
                    src,
                    "predict.theta_deg",
                    v,
                    f"{k} outside the joint limits [{lo:g}, {hi:g}] deg",
                )
    s_idx = [j for j, k in enumerate(spec.keys) if k not in spec.grid_keys and k not in ANGLE_KEYS]
    if s_idx:
        s_keys = [spec.keys[j] for j in s_idx]
        for i in range(spec.n_samples):  # the samples repeat for every grid point
            vals = spec.points[i, s_idx]
            ov = dict(zip(s_keys, (float(v) for v in vals)))
            try:
                build_scene(spec.scene_data, spec.scene_source, ov)
            except (KeyError, SceneError) as e:
                k, v = _culprit(spec, ov, e)
                raise SpecError(
                    src,
                    k,
                    v,
                    f"sample {i}: refused by the scene: "
                    f"{e.args[0] if isinstance(e, KeyError) else e}",
                ) from None
    return len(base.motions)


def _culprit(spec, ov, exc):
    """The sampled key a scene error is about (its dotted key), else the first."""
    key = getattr(exc, "key", None)
    for k, v in ov.items():
        if key == k or (isinstance(exc, KeyError) and k in str(exc.args[0])):
            return k, v
    # a cross-check about another key (e.g. the initial contact): the whole sample is the value
    return (key or "samples"), ov
