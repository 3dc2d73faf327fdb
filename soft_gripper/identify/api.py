"""One call from recordings to a fitted scene: :func:`identify` and :func:`write_fitted_scene`.

Which experiment a parameter comes from (docs/identification.md): the
static experiment (settled windows) is used whenever the bags have settled
windows and a requested parameter is excited by it (E, W_obj, the encoder
offsets); the replay whenever one is excited only by motion (c_n, c_t, I_f, the
joint friction b_joint and tau_c);
a press table whenever given; the actuator experiment (efforts against the
commanded torques) for a torque constant, from every bag with commands.  A
requested parameter that no available experiment excites is refused, saying
what to record.
"""

from __future__ import annotations

from pathlib import Path
from typing import Callable, List, Optional, Sequence

from .parameters import resolve

__all__ = ['IdentifyInputError', 'Identification', 'identify', 'write_fitted_scene']


class IdentifyInputError(ValueError):
    """The recordings cannot identify what was asked (which parameter, what to record)."""


class Identification:
    """A fit and what it was made from: ``fit`` (FitResult), ``experiments``, ``notes``."""

    def __init__(self, scene, fit, experiments, notes, series):
        self.scene, self.fit, self.experiments, self.notes, self.series = (
            scene,
            fit,
            experiments,
            notes,
            series,
        )

    def to_json(self) -> dict:
        out = self.fit.to_json()
        out['scene'] = str(self.scene.source)
        out['experiments'] = [e.name for e in self.experiments]
        out['notes'] = list(self.notes)
        out['skipped_samples'] = {s.path: dict(s.skipped) for s in self.series}
        out['truncated_bags'] = [s.path for s in self.series if s.truncated]
        return out


def identify(
    scene,
    bags: Sequence = (),
    fit: Sequence[str] = ('E',),
    *,
    pose_topic: str = '/object_pose/measured',
    press_tables: Sequence = (),
    starts: int = 1,
    replay_every: int = 10,
    prescribed: bool = False,
    progress: Optional[Callable[[str], None]] = None,
    series=None,
) -> Identification:
    """Fit ``fit`` (names, dotted or short) of ``scene`` to the recordings.

    Parameters
    ----------
    scene : Scene
        The base scene: start values, fixed parameters, and (for the replay) the
        schedule the bags recorded.
    bags : sequence of path-like
    fit : sequence of str
    pose_topic : str
    press_tables : sequence of path-like
        Fingertip-press CSVs (θ_p, d, force).
    starts : int
        Multi-start over local processes (:func:`~.estimate.fit`).
    prescribed : bool
        Fit the parameters excited by motion (c_n, c_t) to the object's motion
        with the recorded joint angles prescribed (:class:`~.replay.PrescribedReplay`,
        Python BDF: ~30x slower a run than the closed-loop replay) instead of the
        closed-loop replay of the scene's PID.
    series : sequence of RecordedSeries, optional
        Already-read recordings instead of ``bags``.

    Raises
    ------
    UnknownParameter
        A name is not fittable (the message lists the fittable ones).
    SeriesError
        A bag is refused (missing topic, joint names, frame ...).
    IdentifyInputError
        No experiment in the data excites a requested parameter.
    """
    from ..io.series import read_series
    from .actuator import ActuatorExperiment
    from .estimate import fit as run_fit
    from .press import PressExperiment, read_press_table
    from .replay import REPLAY_DIFF_STEP, PrescribedReplay, ReplayExperiment
    from .static import StaticExperiment, settled_windows

    params = resolve(fit)
    if series is None:
        series = [read_series(b, pose_topic=pose_topic) for b in bags]
    notes: List[str] = []
    for s in series:
        for topic, n in s.skipped.items():
            notes.append(f'{s.path}: {n} message(s) on {topic} skipped (non-finite values)')
        if s.truncated:
            notes.append(
                f'{s.path}: the bag ends inside a message (recorder killed?); read '
                f'to its last complete message'
            )
    wants = {e for p in params for e in p.experiments}
    experiments = []
    windows_per = [settled_windows(s) for s in series]
    #: per series, the windows the static experiment compares (the replay leaves them out)
    counted = [[] for _ in series]
    if 'static' in wants and series:
        for i, W in enumerate(windows_per):
            e = StaticExperiment(W, scene=scene)
            notes += e.excluded
            if e.windows:
                experiments.append(e)
                counted[i] = e.windows
    if any(set(p.experiments) <= {'replay', 'prescribed'} for p in params):
        run = PrescribedReplay if prescribed else ReplayExperiment
        for s, W, C in zip(series, windows_per, counted):
            experiments.append(run(scene, s, W, every=replay_every, exclude=C))
    if 'actuator' in wants:
        for s, W in zip(series, windows_per):
            if len(s.t_cmd):
                experiments.append(ActuatorExperiment(s, W))
    for path in press_tables:
        experiments.append(PressExperiment(read_press_table(path), str(path)))
    have = {e.name for e in experiments}
    for p in params:
        if prescribed and series and set(p.experiments) == {'replay'}:
            raise IdentifyInputError(
                f'{p.name}: the prescribed replay does not identify it (the joint angles '
                f'are given, so the fingers\' inertia and friction change no compared '
                f'channel); fit it without --prescribed (the closed-loop replay)'
            )
        if not have & set(p.experiments):
            what = (
                'settled windows'
                if 'static' in p.experiments
                else 'commanded torques'
                if 'actuator' in p.experiments
                else 'a recorded run'
            )
            raise IdentifyInputError(
                f'{p.name}: nothing in the data identifies it (no {what}: '
                f'{sum(len(W) for W in windows_per)} settled window(s) found); record '
                f'{p.excite}'
            )
    result = run_fit(
        scene,
        experiments,
        params,
        starts=starts,
        progress=progress,
        diff_step=REPLAY_DIFF_STEP if have & {'replay', 'prescribed'} else 1e-6,
    )
    return Identification(scene, result, experiments, notes, series)


def write_fitted_scene(base_path, ident: Identification, out_path) -> Path:
    """Write the base scene's YAML with the fitted scene parameters set, and check it loads.

    Only the fitted scene keys change; everything else of the base file is
    kept (comments are not).  Encoder offsets are not scene keys: they are
    listed in the header comment (subtract them from the encoder readings).
    """
    import yaml

    from ..io.scene_files import load_scene, load_yaml, resolve_scene_path

    base = resolve_scene_path(base_path)
    data = load_yaml(base)
    f = ident.fit
    header = [
        f'# fitted by soft-gripper identify from {base.name}',
        f'# {f.evaluations} model evaluations, residual variance {f.s2:.4g}',
    ]
    for p, v, (lo, hi), ok in zip(f.params, f.value, f.ci95, f.identifiable):
        line = (
            f'# {p.name} = {v:.6g} {p.unit} (95 %: {lo:.6g} .. {hi:.6g})'
            f'{"" if ok else " NOT identifiable from this data"}'
        )
        header.append(line)
        if p.scene_key is None:
            continue
        section, key = p.scene_key.split('.')
        data.setdefault(section, {})[key] = float(v)
    data['name'] = f"{data.get('name', base.stem)}_fitted"
    out = Path(out_path)
    out.write_text('\n'.join(header) + '\n' + yaml.safe_dump(data, sort_keys=False))
    load_scene(out)  # what simulate, predict and the nodes will do with it
    return out
