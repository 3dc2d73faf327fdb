"""Sequence YAML files (``config/sequences/*.yaml``) → a list of set-points.

Format (angles in degrees in ``_deg`` keys, as everywhere in ``config/``)::

    name: table2
    hold_s: 1.0                 # default hold of every motion, s
    motions_deg:
      - [6, 6]                  # [theta1, theta2], deg
      - {deg: [20, -10], hold_s: 2.0}   # a motion with its own hold

Errors name the file, the key and the value.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Tuple

import yaml

from .scene_files import config_dir

DEFAULT_SEQUENCE = 'table2'


class SequenceError(ValueError):
    """A sequence file is malformed; the message names file, key and value."""


@dataclass(frozen=True)
class Sequence:
    name: str
    source: str
    motions_rad: Tuple[Tuple[float, float], ...]
    holds_s: Tuple[float, ...]

    @property
    def duration_s(self) -> float:
        return float(sum(self.holds_s))


def resolve_sequence_path(name_or_path: str | os.PathLike | None) -> Path:
    """A file path, or a bare name in ``config/sequences`` (default ``table2``)."""
    p = Path(name_or_path or DEFAULT_SEQUENCE)
    if p.suffix in ('.yaml', '.yml') or p.exists():
        if not p.is_file():
            raise FileNotFoundError(f'sequence file {str(p)!r} does not exist')
        return p
    base = config_dir() / 'sequences'
    cand = base / f'{p}.yaml'
    if cand.is_file():
        return cand
    known = sorted(x.stem for x in base.glob('*.yaml'))
    raise FileNotFoundError(
        f'sequence {str(p)!r} is neither a file nor one of {base} (known: {", ".join(known)})'
    )


def _number(src, key, v, positive=False):
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        raise SequenceError(f'{src}: {key} = {v!r}: must be a finite number')
    if positive and v <= 0:
        raise SequenceError(f'{src}: {key} = {v!r}: must be > 0')
    return float(v)


def load_sequence(
    name_or_path: str | os.PathLike | None = None, hold_s: float | None = None
) -> Sequence:
    """Load and validate a sequence; ``hold_s`` overrides every motion's hold."""
    path = resolve_sequence_path(name_or_path)
    src = str(path)
    try:
        data = yaml.safe_load(path.read_text())
    except yaml.YAMLError as e:
        raise SequenceError(f'{src}: not valid YAML: {e}') from None
    if not isinstance(data, dict):
        raise SequenceError(f'{src}: top level must be a mapping')
    unknown = set(data) - {'name', 'hold_s', 'motions_deg', 'description'}
    if unknown:
        raise SequenceError(f'{src}: unknown key(s) {sorted(unknown)}')
    default_hold = _number(src, 'hold_s', data.get('hold_s', 1.0), positive=True)
    motions = data.get('motions_deg')
    if not isinstance(motions, list) or not motions:
        raise SequenceError(f'{src}: motions_deg = {motions!r}: must be a non-empty list')
    rad, holds = [], []
    for i, mo in enumerate(motions):
        key = f'motions_deg[{i}]'
        h = default_hold
        if isinstance(mo, dict):
            h = _number(src, key + '.hold_s', mo.get('hold_s', default_hold), positive=True)
            mo = mo.get('deg')
        if not isinstance(mo, (list, tuple)) or len(mo) != 2:
            raise SequenceError(
                f'{src}: {key} = {mo!r}: must be a pair [theta1, theta2] of degrees'
            )
        a, b = (_number(src, key, v) for v in mo)
        rad.append((math.radians(a), math.radians(b)))
        holds.append(float(hold_s) if hold_s else h)
    return Sequence(str(data.get('name', path.stem)), src, tuple(rad), tuple(holds))
