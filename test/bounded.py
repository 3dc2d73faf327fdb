"""Wall-time bounds for tests that run the integrators: fail, never hang."""

from __future__ import annotations

import contextlib
import signal


@contextlib.contextmanager
def wall_deadline(seconds: float, what: str):
    """Fail (not hang) if the block takes longer than ``seconds`` of wall time."""

    def _alarm(signum, frame):
        raise TimeoutError(f"{what} did not finish within {seconds} s of wall time")

    old = signal.signal(signal.SIGALRM, _alarm)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, old)
