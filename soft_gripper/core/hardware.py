"""The simulated hardware: the pinch under externally commanded joint torques.

This is what ``gripper_sim`` wraps.  A :class:`SimulatedGripper` owns the
state ``y`` of a :class:`PinchSystem` built with ``controller: none`` (the
torques come from outside, as from a motor driver) and advances it one
control period at a time with the torques held constant (zero-order hold)::

    sim = SimulatedGripper(scene)
    sim.advance(torques, 1e-3)        # one 1 ms period
    sim.joint_positions(), sim.object_pose()

Leaving the model's validity raises :class:`SimulationError` and leaves the
state at the last valid step -- except a grasp loss
(:func:`~soft_gripper.core.validity.is_grasp_loss`) with ``on_grasp_loss:
release``: then the object is let go and falls (:mod:`~soft_gripper.core.release`),
the fingers go on under the torques without its load, and :attr:`SimulatedGripper.release`
says when and why, until :meth:`SimulatedGripper.reset`.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from .dynamics import Inputs, PinchSystem
from .integrators import make_integrator, resolve_settings
from .kinematics import DN1, DN2, TH, TH1, TH2, X, Y, coordinates
from .release import FreeBody, ballistic, floor_height, held_torque_step
from .scene import Scene
from .validity import (
    GRASP_LOSS_POLICIES,
    Diagnosis,
    SimulationError,
    check_state,
    friction_diagnosis,
    grasp_loss_cause,
    is_grasp_loss,
    releasing_fingertip,
)

#: Default integrator of the simulated hardware and its internal step: the
#: L-stable Rosenbrock-W method, one step per 1 ms control period.  Not the
#: default of simulate() (rodas4): one rodas4 kernel call over 1 ms costs 5-35x
#: more per period at rtol 1e-3-1e-6 with a p99 beyond the loop's budget
#: (bench/hardware_step.py; docs/architecture.md, "One control period").
DEFAULT_INTEGRATOR = "rosenbrock_w2"
DEFAULT_SUBSTEP_S = 1e-3
#: The hardware loop stabilises the rolling constraints at position level
#: (docs/model.md M14).  With the paper's velocity-level form, the truncation error
#: of a fixed 1 ms step integrates into a permanent drift of R₁, R₂ and so of
#: the pose (measured on Table II motions 1–3: 2.7e-3 pose error against a
#: tight BDF reference); at position level the same step leaves 4e-10, and the
#: two exact solutions agree to 3e-11 (both satisfy R = 0).
DEFAULT_ROLLING_STABILISATION = "position"


class SimulatedGripper:
    """Pinch dynamics advanced by control periods under held torques.

    Parameters
    ----------
    scene : Scene
        Physics, initial state and effects; its controller is replaced by
        external torques, and its fingers must be dynamic.
    integrator : str
        A name of :data:`~soft_gripper.core.integrators.INTEGRATORS` (not a
        compiled one, which runs inside ``simulate()`` only).
    step_s : float, optional
        Internal step of fixed-step integrators (default
        :data:`DEFAULT_SUBSTEP_S`, cut to the period if longer).
    rtol : float, optional
        Tolerance of adaptive integrators.
    rolling_stabilisation : {"position", "velocity"} or None
        Overrides the scene's choice (None keeps it); see
        :data:`DEFAULT_ROLLING_STABILISATION`.
    fast : bool
        Where the integrator's record has a compiled period loop
        (``rosenbrock_w2``), step by it when numba is installed (~15 µs per
        1 ms period instead of ~280 µs).
    jacobian : {"analytic", "finite-difference"}, optional
        Of a method that takes one (default the analytic Jacobian; the
        compiled loop always uses it).
    on_grasp_loss : {"stop", "release"}, optional
        At a grasp loss raise (``stop``) or let go of the object (``release``);
        default: the scene's ``validity.on_grasp_loss``.
    """

    def __init__(
        self,
        scene: Scene = Scene(),
        *,
        integrator: str = DEFAULT_INTEGRATOR,
        step_s: float | None = None,
        rtol: float | None = None,
        rolling_stabilisation: str | None = DEFAULT_ROLLING_STABILISATION,
        fast: bool = True,
        jacobian: str | None = None,
        on_grasp_loss: str | None = None,
    ):
        if not scene.effects.finger_dynamics:
            raise ValueError(
                f"scene {scene.name!r}: simulated hardware takes torques, so it "
                f"needs effects.finger_dynamics: true"
            )
        self.settings = resolve_settings(
            integrator, rtol, None, DEFAULT_SUBSTEP_S if step_s is None else step_s, jacobian
        )
        if self.settings.record.compiled:
            raise ValueError(
                f"integrator {integrator!r} runs inside simulate() only; the "
                f"simulated hardware steps with rosenbrock_w2 (compiled) or an "
                f"OdeSolver"
            )
        self.scene = scene
        self.on_grasp_loss = (
            scene.grasp_loss.on_grasp_loss if on_grasp_loss is None else on_grasp_loss
        )
        if self.on_grasp_loss not in GRASP_LOSS_POLICIES:
            raise ValueError(
                f"on_grasp_loss = {self.on_grasp_loss!r}: must be one of "
                f"{', '.join(GRASP_LOSS_POLICIES)}"
            )
        effects = dataclasses.replace(scene.effects, controller="none")
        if rolling_stabilisation is not None:
            effects = dataclasses.replace(effects, rolling_stabilisation=rolling_stabilisation)
        self.system = PinchSystem(scene.gripper, effects, scene.pid, scene.kappa())
        self.integrator_name = self.settings.name
        self.step_s = DEFAULT_SUBSTEP_S if step_s is None else float(step_s)
        self.inputs = Inputs()
        self.nfev = 0
        # the compiled period loop of the method (Rosenbrock-W), when numba is there
        self._fast = None
        if fast and self.settings.record.period_kernel is not None:
            from . import fast as _fast

            self._fast = _fast.fast_for(self.system)
        self.reset()

    def reset(self) -> None:
        """Back to the scene's initial state, zero torque, t = 0."""
        self.t = 0.0
        self.y = self.system.state_from_full(self.scene.initial_q())
        self.inputs.torque = np.zeros(2)
        self.inputs.force = np.zeros(2)
        self._solver = None
        self._last_eval = None
        if self._fast is not None:
            self._fast.reset_jacobian()
        #: the grasp loss that released the object (None: held); its time is ``time_s``
        self.release = None
        self._body = None  # the released object (FreeBody)
        self._fingers = None  # (θ1, θ2, θ̇1, θ̇2) of the released fingers

    def _fun(self, t, y):
        return self.system.rhs(t, y, self.inputs)

    def _jac(self, t, y):
        return self.system.jacobian(t, y, self.inputs)

    def advance(self, torque, dt_s: float, force=None, force_point=None) -> None:
        """Integrate one period with the torques (and external force) held.

        Parameters
        ----------
        torque : array_like, shape (2,)
            Joint torques, N·m, positive inward.
        dt_s : float
            Period, s.
        force, force_point : array_like, shape (2,), optional
            External force on the object (N) at a body point (m), if the
            scene's effects include ``external_force``.

        Raises
        ------
        SimulationError
            The state left validity (the state stays at the last valid step).
        """
        if not (dt_s > 0 and math.isfinite(dt_s)):
            raise ValueError(f"dt_s = {dt_s!r}: must be positive and finite")
        self.inputs.torque = np.asarray(torque, float)
        if force is not None:
            self.inputs.force = np.asarray(force, float)
            self.inputs.force_point = (
                np.zeros(2) if force_point is None else np.asarray(force_point, float)
            )
        t1 = self.t + dt_s
        if self.release is not None:
            self._advance_released(t1)
            return
        if self._fast is not None:
            self._advance_fast(dt_s, t1)
        else:
            self._advance_solver(dt_s, t1)
        if self.scene.grasp_loss.mu is not None:
            self._check_friction()

    def _advance_solver(self, dt_s: float, t1: float) -> None:
        """One period by an ``OdeSolver`` integrator, validity checked after every step."""
        solver = self._solver
        if solver is not None and self.settings.record.fixed_step:
            solver.restart(t1)  # keeps the Jacobian/LU; re-reads the inputs
        else:
            settings = self.settings
            if settings.record.fixed_step and settings.step_s > dt_s:
                settings = dataclasses.replace(settings, step_s=dt_s)
            solver = make_integrator(
                settings,
                self._fun,
                self.t,
                self.y,
                t1,
                jac=self._jac if settings.analytic_jacobian else None,
            )
        y, t = self.y, self.t
        while solver.status == "running":
            msg = solver.step()
            if solver.status == "failed":
                self._lose_or_raise(
                    self._failure(t, y, f"{self.integrator_name} failed: {msg}"), t, y, t1
                )
                return
            q9, _, _ = self.system.full(solver.t, solver.y, self.inputs)
            diag = check_state(self.scene.gripper, solver.t, q9, solver.y)
            if diag is not None:
                self._solver = None
                if self._lose(diag, solver.t, solver.y, t1):
                    return
                self.y, self.t = y, t
                raise SimulationError(diag)
            y, t = solver.y, solver.t
        self.nfev += solver.nfev
        solver.nfev = 0
        self._solver = solver
        self.y, self.t = y, t1
        self._last_eval = None

    def _advance_fast(self, dt_s: float, t1: float) -> None:
        """One period by the compiled Rosenbrock-W loop (:mod:`soft_gripper.core.fast`).

        Same method as the ``rosenbrock_w2`` integrator (Jacobian refreshed every ten
        steps), with the analytic Jacobian instead of a finite-difference
        one; validity is checked at the end of the period (one step per
        period at the default step).
        """
        n = max(1, int(math.ceil(dt_s / self.step_s - 1e-9)))
        U, G = self._fast.vectors(self.t, self.inputs)
        y, nfev = self._fast.rosenbrock_w2(self.y, U, G, dt_s / n, n)
        self.nfev += nfev
        if not np.all(np.isfinite(y)):
            self._lose_or_raise(
                self._failure(
                    self.t, self.y, f"rosenbrock_w2 failed: non-finite state after {dt_s:.3e} s"
                ),
                self.t,
                self.y,
                t1,
            )
            return
        q9, _, _ = self.system.full(t1, y, self.inputs)
        diag = check_state(self.scene.gripper, t1, q9, y)
        if diag is not None:
            if self._lose(diag, t1, y, t1):
                return
            raise SimulationError(diag)
        self.y, self.t = y, t1
        self._last_eval = None

    # ---------------------------------------------------------------- grasp loss
    def _failure(self, t, y, reason: str) -> Diagnosis:
        """An integrator failure at (t, y): a grasp loss if a contact is about to open there."""
        q9, _, _ = self.system.full(t, y, self.inputs)
        tip = releasing_fingertip(self.scene.gripper, q9) if np.all(np.isfinite(y)) else None
        if tip is None:
            return Diagnosis(t, "integrator", None, None, None, reason)
        return Diagnosis(
            t,
            "integrator",
            tip,
            float(q9[DN1 if tip == "right" else DN2]),
            None,
            f"{reason}: the {tip} fingertip's contact is about to open while it "
            f"carries the object (the model is singular there)",
        )

    def _lose_or_raise(self, diag, t, y, t1) -> None:
        if not self._lose(diag, t, y, t1):
            raise SimulationError(diag)

    def _lose(self, diag: Diagnosis, t: float, y, t1: float) -> bool:
        """Release the object at (t, y) and go on to ``t1`` if ``diag`` is a grasp loss
        and the policy is ``release``; False otherwise (the caller raises)."""
        if self.on_grasp_loss != "release" or not is_grasp_loss(diag):
            return False
        q9, qd9, _ = self.system.full(t, y, self.inputs)
        self._body = FreeBody(
            float(t),
            (q9[X], q9[Y], q9[TH]),
            (qd9[X], qd9[Y], qd9[TH]),
            self.scene.gripper.g if self.scene.effects.gravity else 0.0,
            floor_height(self.scene),
        )
        self._fingers = np.array([q9[TH1], q9[TH2], qd9[TH1], qd9[TH2]], float)
        self.release = diag
        self.t = float(t)
        self._solver = None
        self._last_eval = None
        self._advance_released(t1)
        return True

    def _check_friction(self) -> None:
        """With the scene's ``mu``: a friction demand beyond it at the period's end is a
        grasp loss (the pad would slip)."""
        if self.release is not None:
            return
        lam = self.evaluation().lam
        diag = friction_diagnosis(
            np.array([self.t]), lam[None, :2], lam[None, 2:], self.scene.grasp_loss.mu
        )
        if diag is not None:
            self._lose_or_raise(diag, self.t, self.y, self.t)

    def _advance_released(self, t1: float) -> None:
        """The fingers without load under the held torques (exact without joint friction);
        the object falls."""
        th, w = held_torque_step(
            self._fingers[:2],
            self._fingers[2:],
            self.inputs.torque,
            t1 - self.t,
            self.system.params,
        )
        self._fingers = np.concatenate([th, w])
        self.t = t1

    @property
    def released(self) -> bool:
        """The object has been let go (until :meth:`reset`)."""
        return self.release is not None

    @property
    def dropped(self) -> bool:
        """The released object lies at rest on the floor."""
        return self._body is not None and self.t >= self._body.landing_time_s

    def release_text(self) -> str:
        """One sentence on the release ('' while held), for diagnostics."""
        if self.release is None:
            return ""
        where = "on the floor" if self.dropped else "falling"
        return (
            f"object released at t = {self._body.t_s:.4f} s: "
            f"{grasp_loss_cause(self.release)}; {where}; the fingers follow the "
            f"commands without it"
        )

    # ---------------------------------------------------------------- outputs
    def evaluation(self):
        """The dynamics evaluated at the current state (cached until the next step)."""
        if self._last_eval is None:
            self._last_eval = self.system.evaluate(self.t, self.y, self.inputs)
        return self._last_eval

    def joint_positions(self) -> np.ndarray:
        """θ₁, θ₂ (rad), shape (2,)."""
        if self.release is not None:
            return self._fingers[:2].copy()
        i = self.system.index("theta1")
        return np.array(self.y[i : i + 2])

    def joint_velocities(self) -> np.ndarray:
        """θ̇₁, θ̇₂ (rad/s), shape (2,)."""
        if self.release is not None:
            return self._fingers[2:].copy()
        i = self.system.nq + self.system.index("theta1")
        return np.array(self.y[i : i + 2])

    def applied_torque(self) -> np.ndarray:
        """The torques held over the last period (N·m), shape (2,)."""
        return np.array(self.inputs.torque, float)

    def object_pose(self) -> np.ndarray:
        """(x, y, θ) of the object (m, rad), shape (3,)."""
        if self.release is not None:
            return ballistic(self._body, np.array([self.t]))[0][0]
        return np.array(self.y[:3])

    def full_coordinates(self) -> list:
        """All nine coordinates of docs/model.md §1 (absent ones zero; released: the
        object's pose, the fingers, no deformation)."""
        if self.release is not None:
            return coordinates(self.object_pose(), self._fingers[:2]).tolist()
        return self.evaluation().q

    def contact_wrenches(self) -> np.ndarray:
        """Force and torque on the object from each fingertip, shape (2, 3) (zero once
        released)."""
        if self.release is not None:
            return np.zeros((2, 3))
        return self.system.contact_wrenches(self.evaluation())


def sampled_loop(
    sim: SimulatedGripper,
    pid,
    references,
    duration_s: float,
    *,
    period_s: float = 1e-3,
    delay_periods: int = 0,
):
    """The closed loop of the node suite, offline: a sampled PID over the simulated hardware.

    What ``gripper_sim`` + ``pid_controller`` compute in synchronous pacing,
    period by period: the state at ``t_k`` is answered with
    ``u_k = pid.step(θ_k − θ_d(t_k), θ̇_k, period_s)``, and the plant advances
    one period under ``u_{k − delay_periods}`` (the first answer fills the
    delay line), zero-order hold.

    Parameters
    ----------
    sim : SimulatedGripper
        The plant, in its current state (normally just reset).
    pid : soft_gripper.core.pid.Pid
        The controller, in its current state (normally just reset).
    references : sequence of (float, array_like)
        ``(t_start_s, θ_d)`` in rad, sorted by time; θ_d applies from its
        start until the next one.
    duration_s : float
        Simulated time to run, s.
    period_s : float
        Sample and hold period, s.
    delay_periods : int
        Transport delay of the torque, periods (``transport_delay_periods``).

    Returns
    -------
    t : ndarray, shape (n + 1,)
        Sample times, s (the last one is where the run ended).
    q : ndarray, shape (n + 1, 2)
        Joint angles at the samples, rad.
    pose : ndarray, shape (n + 1, 3)
        Object pose (x, y, θ) at the samples, m and rad.
    fault : Diagnosis or None
        Why the run stopped early (the model left its validity), else None.
    """
    n = int(round(duration_s / period_s))
    starts = np.array([float(r[0]) for r in references])
    refs = [np.asarray(r[1], float) for r in references]
    line = []
    t_out, q_out, p_out = [sim.t], [sim.joint_positions()], [sim.object_pose()]
    fault = None
    for k in range(n):
        t = k * period_s
        j = int(np.searchsorted(starts, t + 1e-12, side="right") - 1)
        u = pid.step(sim.joint_positions() - refs[max(j, 0)], sim.joint_velocities(), period_s)
        line = line + [u] if line else [u] * (delay_periods + 1)
        u_applied, line = line[0], line[1:]
        try:
            sim.advance(u_applied, period_s)
        except SimulationError as exc:
            fault = exc.diagnosis
            break
        t_out.append(sim.t)
        q_out.append(sim.joint_positions())
        p_out.append(sim.object_pose())
    return np.array(t_out), np.array(q_out), np.array(p_out), fault
