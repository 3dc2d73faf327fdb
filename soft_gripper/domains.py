"""ROS domain leases: an exclusively held ``ROS_DOMAIN_ID`` per run (no ROS imports).

Shared by ``soft-gripper demo`` and the test harness, so that a demo, a test run in
another clone and CI on the same machine never share a domain.
"""

from __future__ import annotations

import errno
import fcntl
import os
import tempfile
from pathlib import Path
from typing import Any, Iterable, Optional

LOCK_DIR = Path(tempfile.gettempdir()) / 'soft_gripper-ros-domains'
MAX_DOMAIN = 101  # highest ID whose DDS ports stay below Linux's ephemeral range
_counter = 0


class DomainLease:
    """An exclusively held ROS domain ID, released by :meth:`release`.

    The lock is an ``flock`` on a file per domain in the system temp
    directory, so concurrent test runs on one machine (two clones, a
    developer and CI) never share a domain, and a crashed run's lock goes
    away with its process.
    """

    def __init__(self, domain_id: int, fd: int) -> None:
        self.domain_id = domain_id
        self._fd: Optional[int] = fd

    def release(self) -> None:
        """Give the domain back. Safe to call twice."""
        if self._fd is not None:
            try:
                fcntl.flock(self._fd, fcntl.LOCK_UN)
            finally:
                os.close(self._fd)
                self._fd = None

    def __enter__(self) -> 'DomainLease':
        return self

    def __exit__(self, *exc: Any) -> None:
        self.release()


def allocate_domain_id(exclude: Iterable[int] = ()) -> DomainLease:
    """Lease a ROS domain ID in ``1..101`` that no other test holds.

    Domain 0 (everybody's default) and the caller's own ``ROS_DOMAIN_ID``
    are never handed out. Candidates are tried starting at an offset derived
    from the pid and a per-process counter, so parallel runs spread out.

    Parameters
    ----------
    exclude : iterable of int, optional
        Further IDs not to hand out.

    Returns
    -------
    DomainLease
        Holds the lock until released.

    Raises
    ------
    RuntimeError
        If every domain in range is held.
    """
    global _counter
    _counter += 1
    banned = {0, *exclude}
    env_id = os.environ.get('ROS_DOMAIN_ID', '').strip()
    if env_id.isdigit():
        banned.add(int(env_id))
    LOCK_DIR.mkdir(parents=True, exist_ok=True)
    try:
        os.chmod(LOCK_DIR, 0o1777)
    except OSError:
        pass
    start = (os.getpid() * 31 + _counter * 7) % MAX_DOMAIN
    for k in range(MAX_DOMAIN):
        domain = (start + k) % MAX_DOMAIN + 1
        if domain in banned:
            continue
        fd = os.open(LOCK_DIR / f'domain-{domain}.lock', os.O_CREAT | os.O_RDWR, 0o666)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError as exc:
            os.close(fd)
            if exc.errno in (errno.EWOULDBLOCK, errno.EAGAIN, errno.EACCES):
                continue
            raise
        return DomainLease(domain, fd)
    raise RuntimeError(f'no free ROS domain ID in 1..{MAX_DOMAIN} (locks in {LOCK_DIR})')
