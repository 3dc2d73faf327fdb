"""Run a scene: integrate the pinch motion by motion, watch validity, summarise.

The loop only.  The inputs are piecewise constant between the scene's
breakpoints (motion starts, force on/off), so each piece is integrated by a
fresh integrator: adaptive methods never step across a jump.  A prescribed
joint motion (``finger_dynamics: false``) is the exception: a continuous
function of time within a piece (:mod:`~soft_gripper.core.joint_motion`),
followed by every integrator.  After every accepted step the state is checked
against docs/model.md §9; leaving validity stops the run with a
:class:`~soft_gripper.core.validity.Diagnosis` (time, quantity, fingertip,
value, limit) carried by :class:`SimulationError` together with the partial
result.  Samples are taken on a uniform grid from the integrator's dense
output.

One loop in :func:`simulate` for every integrator: each is a *segment
stepper* (:class:`~soft_gripper.core.steppers.SegmentStepper`, made by
:func:`~soft_gripper.core.steppers.make_stepper`) that integrates one piece of
held input, checks validity, samples its dense output and reports its
counters.  What a run produces (the sample table, the summaries, the JSON
schema, the tension policy) is :mod:`~soft_gripper.core.results`.

An explicit fixed-step method (rk4) whose step is beyond its linear stability
limit at the start of a segment raises
:class:`~soft_gripper.core.validity.StepSizeRefused` (a ``SimulationError``
with diagnosis quantity ``"step_size"`` and the segment's start time, and a
``ValueError``: the CLI exits with 2, refused input) before that segment is
integrated.
"""

from __future__ import annotations

import dataclasses
import math
import time
from typing import Optional

import numpy as np

from . import release as rel
from .dynamics import Inputs, PinchSystem
from .integrators import Settings, resolve_settings

# the result types and the steppers lived here: importable from here as before (__all__)
from .results import (
    SAMPLE_COLUMNS,
    SETTLE_DWELL_S,
    SETTLE_TOL_RAD,
    MotionSummary,
    SimulationResult,
    apply_tension_policy,
    finish_result,
    summarise_motions,
)
from .scene import Scene
from .steppers import (
    RODAS4_H0_S,
    RODAS4_MAX_STEPS,
    STEP_FLOOR_REL,
    STEP_FLOOR_STEPS,
    OdeSolverSegments,
    Rodas4Segments,
    SegmentOutcome,
    SegmentStepper,
    StepperRefused,
    make_stepper,
    sample_block,
    state_names,
)
from .validity import SimulationError, StepSizeRefused, is_grasp_loss

__all__ = [
    "held_segments",
    "build_system",
    "simulate",
    # re-exported from results.py and steppers.py
    "SAMPLE_COLUMNS",
    "SETTLE_DWELL_S",
    "SETTLE_TOL_RAD",
    "MotionSummary",
    "SimulationResult",
    "apply_tension_policy",
    "finish_result",
    "summarise_motions",
    "RODAS4_H0_S",
    "RODAS4_MAX_STEPS",
    "STEP_FLOOR_REL",
    "STEP_FLOOR_STEPS",
    "OdeSolverSegments",
    "Rodas4Segments",
    "SegmentOutcome",
    "SegmentStepper",
    "StepperRefused",
    "make_stepper",
    "sample_block",
    "state_names",
    "SimulationError",
    "StepSizeRefused",
]


def held_segments(scene: Scene, inputs: Inputs):
    """Yield ``(t0, t1, held)``: the pieces of constant input and their inputs.

    The pieces run between the scene's breakpoints (motion starts, force
    on/off); over each, the set-point, the torque and the external force are
    held.  ``held`` is a new :class:`Inputs` per piece (``inputs`` supplies
    what does not change, the prescribed joint motion); ``inputs`` itself is
    not modified.
    """
    starts = scene.motion_starts()
    bps = scene.breakpoints()
    for t0, t1 in zip(bps[:-1], bps[1:]):
        motion = scene.motions[int(np.searchsorted(starts, t0, side="right") - 1)]
        force, point = scene.force_at(t0)
        yield (
            t0,
            t1,
            dataclasses.replace(
                inputs,
                theta_d=np.asarray(motion.theta_d, float),
                torque=np.asarray(motion.torque, float),
                force=force,
                force_point=point,
            ),
        )


def build_system(scene: Scene, solver: str = "structured") -> PinchSystem:
    """The :class:`PinchSystem` of a scene (its effects, gains and κ)."""
    return PinchSystem(scene.gripper, scene.effects, scene.pid, scene.kappa(), solver=solver)


def simulate(
    scene: Scene,
    settings: Optional[Settings] = None,
    *,
    integrator: Optional[str] = None,
    rtol: Optional[float] = None,
    atol=None,
    step_s: Optional[float] = None,
    sample_rate_hz: Optional[float] = None,
    solver: str = "structured",
    jacobian=None,
    on_grasp_loss: Optional[str] = None,
    joint_motion=None,
) -> SimulationResult:
    """Integrate a pinch scene from its initial state through its schedule.

    Parameters
    ----------
    scene : Scene
    settings : Settings, optional
        Integrator settings already resolved
        (:func:`~soft_gripper.core.integrators.resolve_settings`, as the CLI
        does); then ``integrator``, ``rtol``, ``atol``, ``step_s`` and
        ``jacobian`` must be None.
    integrator, rtol, atol, step_s
        Override the scene's integrator settings.
    sample_rate_hz : float, optional
        Override the output sampling rate.
    solver : {"structured", "augmented"}
        How (M13) is solved (see :class:`PinchSystem`).
    jacobian : {"analytic", "finite-difference"} or bool, optional
        Default: the system's analytic Jacobian for every method that takes
        one; ``"finite-difference"`` (or False) lets the method differentiate
        numerically (the bench's opt-out).  ``result.settings["jacobian"]``
        says which ran (``"none"`` for a method that takes none).
    on_grasp_loss : {"stop", "release"}, optional
        Override the scene's ``validity.on_grasp_loss``: at a grasp loss
        (:func:`~soft_gripper.core.validity.is_grasp_loss`) stop with the
        diagnosis, or release the object (:mod:`~soft_gripper.core.release`) and
        go on (``result.release`` says when and why).
    joint_motion : callable, optional
        Prescribed fingers (``finger_dynamics: false``) only: ``t -> (θ1, θ2, θ̇1, θ̇2,
        θ̈1, θ̈2)`` (rad, rad/s, rad/s²) instead of the scene's schedule, e.g. recorded
        angles interpolated (the replay of soft_gripper.identify).  The compiled rodas4
        evaluates the schedule's ramps inside its kernel and refuses another motion: run
        it with ``bdf`` or ``radau``.

    Returns
    -------
    SimulationResult

    Raises
    ------
    ValueError
        An unknown integrator, or a tolerance or step that is not positive.
    SimulationError
        The run left the model's validity or the integrator failed; its
        ``diagnosis`` says when and why, ``partial`` holds the samples so far.
    StepSizeRefused
        (a SimulationError and a ValueError) rk4's step is beyond the
        stability limit at the start of a segment: diagnosis quantity
        ``"step_size"``, value the step, limit the largest stable step.
    """
    if scene.kind != "pinch":
        raise ValueError(
            f"scene {scene.name!r} is of kind {scene.kind!r}: only 'pinch' scenes are integrated"
        )
    if on_grasp_loss is not None:
        scene = dataclasses.replace(
            scene, grasp_loss=dataclasses.replace(scene.grasp_loss, on_grasp_loss=on_grasp_loss)
        )
    if settings is None:
        settings = resolve_settings(
            integrator, rtol, atol, step_s, jacobian, scene=scene.integrator
        )
    elif any(v is not None for v in (integrator, rtol, atol, step_s, jacobian)):
        raise ValueError("simulate(): give either resolved settings or overrides, not both")
    name = settings.name
    rate = sample_rate_hz or scene.sample_rate_hz
    system = build_system(scene, solver)
    if joint_motion is not None and scene.effects.finger_dynamics:
        raise ValueError(
            f"simulate(): joint_motion prescribes the fingers; scene {scene.name!r} has "
            f"effects.finger_dynamics: true (set it false, controller: none)"
        )
    base_inputs = Inputs(
        joint_motion=None
        if scene.effects.finger_dynamics
        else (joint_motion if joint_motion is not None else scene.joint_schedule)
    )
    y = system.state_from_full(scene.initial_q())
    blocks: list = []
    counters = {"nfev": 0, "njev": 0, "nlu": 0, "steps": 0}
    t_wall = time.perf_counter()

    released, record = None, None  # the run after a release (on_grasp_loss: release)

    def finish(diag=None):
        return finish_result(
            scene, system, name, blocks, y, counters, t_wall, diag, settings.to_json(), record
        )

    try:
        stepper = make_stepper(settings, system)
    except StepperRefused as e:
        raise SimulationError(e.diagnosis, finish(e.diagnosis)) from None
    # the one loop: every integrator behind the segment-stepper contract
    dt_sample = 1.0 / rate
    n_total = int(round(scene.duration_s * rate))
    next_k = 0  # index of the next sample time
    for t0, t1, inputs in held_segments(scene, base_inputs):
        first = None
        if next_k == 0:
            first = stepper.sample(np.array([t0]), y[None, :], inputs)
            next_k = 1
        k_end = min(n_total, int(math.floor((t1 + 1e-12) / dt_sample)))
        ts = np.arange(next_k, k_end + 1) * dt_sample
        if released is not None:  # the fingers alone, the object free
            blocks.append(released.run(t1, inputs, ts, SAMPLE_COLUMNS))
            next_k += len(ts)
            continue
        out = stepper.run(t0, t1, y, inputs, ts)
        if first is not None and not out.refused:  # a refused run has no samples at all
            blocks.append(first)
        for key in counters:
            counters[key] += int(out.counters.get(key, 0))
        out = _sample_loss(scene, stepper, out, t0, y, inputs, ts, blocks, counters, dt_sample)
        if _releases(scene, out.diagnosis):
            out = _held_to_release(stepper, out, t0, y, inputs, ts, counters)
        blocks.append(out.samples)
        next_k += len(out.samples)
        y = out.y
        diag = out.diagnosis
        if _releases(scene, diag):
            released = rel.ReleasedRun(
                system,
                diag.time_s,
                *rel.release_state(
                    system, diag.time_s, out.y if out.y_stop is None else out.y_stop, inputs
                ),
                rel.floor_height(scene),
                settings.rtol if settings.rtol is not None else 1e-6,
            )
            record = released.record(diag, rel.motion_at(scene, diag.time_s))
            rest = ts[len(out.samples) :]
            blocks.append(released.run(t1, inputs, rest, SAMPLE_COLUMNS))
            next_k += len(rest)
        elif diag is not None:
            raise (StepSizeRefused if out.refused else SimulationError)(diag, finish(diag))
    return finish() if record is not None else apply_tension_policy(finish())


def _releases(scene, diag) -> bool:
    """Whether the run lets go of the object at ``diag`` (a grasp loss under ``release``)."""
    return diag is not None and scene.grasp_loss.on_grasp_loss == "release" and is_grasp_loss(diag)


def _held_to_release(stepper, out, t0, y0, inputs, ts, counters):
    """``out`` with the held grasp's samples up to its grasp loss.

    A validity exit is seen at the end of the accepted step that left the region, and a
    stepper samples only the steps before it: the sample times inside that step, up to
    the loss, still belong to the held grasp (the released run must not extrapolate its
    free flight back to them).  The piece is integrated again to the last of them: the
    model holds there (those samples join the held ones; the loss stays where it was
    seen), or the run leaves the region before it, and that earlier exit is the loss.
    """
    while True:
        inside = ts[len(out.samples) :]
        inside = inside[inside <= out.diagnosis.time_s + 1e-12]
        if not len(inside):
            return out
        t_k = float(inside[-1])
        again = stepper.run(t0, t_k, y0, inputs, ts[ts <= t_k + 1e-12])
        for key in counters:
            counters[key] += int(again.counters.get(key, 0))
        if again.diagnosis is None:
            return dataclasses.replace(out, samples=again.samples)
        out = again


def _sample_loss(scene, stepper, out, t0, y0, inputs, ts, blocks, counters, dt_sample):
    """``out``, or the piece run again up to a grasp loss its samples show.

    A friction demand beyond ``mu`` or (with ``on_grasp_loss: release``) a
    tension beyond a ``stop`` policy is seen on the samples
    (:func:`~soft_gripper.core.release.sample_loss`); the piece is integrated
    again from its start to that sample (the steps before it are the same),
    so that the outcome's state is the state there, and its diagnosis is the
    loss.
    """
    loss = rel.sample_loss(scene, SAMPLE_COLUMNS, out.samples, blocks, dt_sample)
    if loss is None or (out.diagnosis is not None and out.diagnosis.time_s < loss.time_s):
        return out
    again = stepper.run(t0, loss.time_s, y0, inputs, ts[ts <= loss.time_s + 1e-12])
    for key in counters:
        counters[key] += int(again.counters.get(key, 0))
    return dataclasses.replace(again, diagnosis=again.diagnosis or loss)
