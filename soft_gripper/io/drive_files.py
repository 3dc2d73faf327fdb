"""The drive parameter files (``config/drives/*.yaml``): found by name or path, read and
validated into :class:`soft_gripper.drives.config.DriveConfig`, every error naming the
file, the key and the value (:class:`~soft_gripper.drives.config.DriveConfigError`).
"""

from __future__ import annotations

import math
import os
from pathlib import Path
from typing import Optional, Sequence, Union

import yaml

from ..drives.config import SYNC_MODES, VELOCITY_UNITS, BusConfig, DriveConfig, DriveConfigError
from ..drives.units import JointDrive

_JOINT_KEYS = {
    'node_id': (int, 1, 127),
    'gear_ratio': (float, 1e-6, 1e6),
    'counts_per_rev': (int, 1, 2**31 - 1),
    'torque_constant_nm_per_a': (float, 1e-9, 1e3),
    'rated_torque_nm': (float, 1e-9, 1e4),
    'direction': (int, -1, 1),
    'max_joint_torque_nm': (float, 1e-9, math.inf),
    'min_position_deg': (float, -36000.0, 36000.0),
    'max_position_deg': (float, -36000.0, 36000.0),
    'velocity_unit': (str, None, None),
}
_BUS_KEYS = {
    'interface': (str, None, None),
    'channel': (str, None, None),
    'bitrate': (int, 10_000, 8_000_000),
    'sync': (str, None, None),
    'heartbeat_period_ms': (int, 1, 65535),
    'heartbeat_timeout_s': (float, 1e-3, 60.0),
    'sync_timeout_periods': (float, 1.5, 1e6),
    'enable_timeout_s': (float, 1e-3, 60.0),
    'max_lag_s': (float, 1e-3, 60.0),
}
_REQUIRED_JOINT = (
    'node_id',
    'gear_ratio',
    'counts_per_rev',
    'torque_constant_nm_per_a',
    'rated_torque_nm',
)


def _value(source: str, key: str, raw, kind, lo, hi):
    if kind is str:
        if not isinstance(raw, str) or not raw:
            raise DriveConfigError(source, key, raw, 'must be a non-empty string')
        return raw
    if isinstance(raw, bool) or not isinstance(raw, (int, float)):
        raise DriveConfigError(source, key, raw, f'must be a number ({kind.__name__})')
    if kind is int and (isinstance(raw, float) and not raw.is_integer()):
        raise DriveConfigError(source, key, raw, 'must be an integer')
    v = kind(raw)
    if not math.isfinite(v) and not (hi == math.inf and v == math.inf):
        raise DriveConfigError(source, key, raw, 'must be finite')
    if not lo <= v <= hi:
        raise DriveConfigError(source, key, raw, f'must be within [{lo:g}, {hi:g}]')
    return v


def _section(source: str, prefix: str, raw: dict, keys: dict) -> dict:
    """Validate the values of one mapping of the file against ``keys``."""
    out = {}
    for k, v in raw.items():
        if k not in keys:
            raise DriveConfigError(
                source, f'{prefix}.{k}', v, f'unknown key (known: {", ".join(keys)})'
            )
        out[k] = _value(source, f'{prefix}.{k}', v, *keys[k])
    return out


def drive_config_from_dict(
    data, source: str = '<dict>', joint_names: Optional[Sequence[str]] = None
) -> DriveConfig:
    """Validate a parsed parameter file; see ``config/drives/*.yaml`` for the layout.

    Parameters
    ----------
    data : dict
        ``{'bus': {...}, 'joints': {<joint name>: {...}, ...}}``.
    source : str
        File name for the error messages.
    joint_names : sequence of str, optional
        The joints the node drives, in contract order; each must be in the file.
    """
    if not isinstance(data, dict):
        raise DriveConfigError(source, '<top>', type(data).__name__, 'must be a mapping')
    unknown = set(data) - {'bus', 'joints'}
    if unknown:
        raise DriveConfigError(
            source,
            sorted(unknown)[0],
            data[sorted(unknown)[0]],
            'unknown key (expected bus, joints)',
        )
    bus_raw = data.get('bus') or {}
    if not isinstance(bus_raw, dict):
        raise DriveConfigError(source, 'bus', bus_raw, 'must be a mapping')
    bus_kw = _section(source, 'bus', bus_raw, _BUS_KEYS)
    if bus_kw.get('sync', 'producer') not in SYNC_MODES:
        raise DriveConfigError(source, 'bus.sync', bus_kw['sync'], f'must be one of {SYNC_MODES}')
    bus = BusConfig(**bus_kw)
    if bus.heartbeat_timeout_s * 1000.0 <= bus.heartbeat_period_ms:
        raise DriveConfigError(
            source,
            'bus.heartbeat_timeout_s',
            bus.heartbeat_timeout_s,
            f'must exceed the heartbeat period ({bus.heartbeat_period_ms} ms)',
        )

    joints_raw = data.get('joints')
    if not isinstance(joints_raw, dict) or not joints_raw:
        raise DriveConfigError(
            source, 'joints', joints_raw, 'must map each joint name to its drive'
        )
    names = list(joint_names) if joint_names is not None else list(joints_raw)
    joints = []
    for name in names:
        if name not in joints_raw:
            raise DriveConfigError(
                source,
                f'joints.{name}',
                None,
                f'missing (the file has {", ".join(map(str, joints_raw))})',
            )
        j = joints_raw[name]
        if not isinstance(j, dict):
            raise DriveConfigError(source, f'joints.{name}', j, 'must be a mapping')
        kw = _section(source, f'joints.{name}', j, _JOINT_KEYS)
        for k in _REQUIRED_JOINT:
            if k not in kw:
                raise DriveConfigError(source, f'joints.{name}.{k}', None, 'missing')
        if kw.get('direction', 1) not in (-1, 1):
            raise DriveConfigError(
                source, f'joints.{name}.direction', kw['direction'], 'must be +1 or -1'
            )
        if kw.get('velocity_unit', VELOCITY_UNITS[0]) not in VELOCITY_UNITS:
            raise DriveConfigError(
                source,
                f'joints.{name}.velocity_unit',
                kw['velocity_unit'],
                f'must be one of {VELOCITY_UNITS}',
            )
        lo = math.radians(kw.pop('min_position_deg', -180.0))
        hi = math.radians(kw.pop('max_position_deg', 180.0))
        if not lo < hi:
            raise DriveConfigError(
                source,
                f'joints.{name}.max_position_deg',
                math.degrees(hi),
                'must exceed min_position_deg',
            )
        joints.append(JointDrive(joint=name, min_position_rad=lo, max_position_rad=hi, **kw))
    ids = [j.node_id for j in joints]
    if len(set(ids)) != len(ids):
        raise DriveConfigError(source, 'joints.*.node_id', ids, 'node ids must be distinct')
    return DriveConfig(bus=bus, joints=tuple(joints), source=source)


def resolve_drive_config(name_or_path: Union[str, os.PathLike]) -> Path:
    """A parameter file by path, or by bare name in the package's ``config/drives/``."""
    p = Path(name_or_path)
    if p.suffix in ('.yaml', '.yml') or p.exists():
        if not p.is_file():
            raise FileNotFoundError(f'drive parameter file {str(p)!r} does not exist')
        return p
    from .scene_files import config_dir

    cand = config_dir() / 'drives' / f'{p}.yaml'
    if not cand.is_file():
        known = sorted(x.stem for x in (config_dir() / 'drives').glob('*.yaml'))
        raise FileNotFoundError(
            f'drive parameter file {str(name_or_path)!r} is neither a file '
            f'nor one of config/drives/ (known: {", ".join(known)})'
        )
    return cand


def load_drive_config(name_or_path, joint_names: Optional[Sequence[str]] = None) -> DriveConfig:
    """Read and validate a drive parameter file (see :func:`drive_config_from_dict`)."""
    path = resolve_drive_config(name_or_path)
    try:
        data = yaml.safe_load(path.read_text())
    except yaml.YAMLError as exc:
        raise DriveConfigError(str(path), '<file>', None, f'is not valid YAML: {exc}') from None
    return drive_config_from_dict(data, str(path), joint_names)
