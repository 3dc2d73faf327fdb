"""Machine-written code only — do not edit anything in this folder by hand.

* ``dynamics.py`` — the accelerations and their analytic Jacobian as
  straight-line code, written by ``tools/gen_dynamics.py`` from a sympy
  transcription of docs/model.md (M1–M13);
* ``fast_kernels.py`` — the numba kernels per variant (right-hand side,
  Jacobian, Rosenbrock steppers, the Radau IIA step), written by ``tools/gen_fast_kernels.py``
  and stamped with the sha256 of ``dynamics.py``;
* ``fast_equilibrium.py`` — the compiled equilibrium Newton (residual, Jacobian,
  LU solve), written by ``tools/gen_fast_kernels.py`` from
  ``tools/templates/fast_equilibrium.py``, the fingertip law of ``core/fingertip.py``
  and the LU of ``core/_fast_common.py``.

Regenerate after a change of the model or of a generator::

    .venv/bin/python tools/gen_dynamics.py      # ~2 min (sympy)
    .venv/bin/python tools/gen_fast_kernels.py  # instant

``test/test_generated.py`` regenerates all three into a temporary directory and
fails when the committed files differ.  Linters and code-drawing tools can
leave this folder out.
"""
