"""Integration-test harness: real node processes talking over real DDS.

Nothing here stands in for rclpy: it is the real one. A test starts the package's console scripts (or
any command) as separate processes, each in its own session so that the
whole process group can be signalled, and talks to them from an rclpy node
living in the test process. Every test gets a ROS domain of its own, with
discovery restricted to this machine, so tests never see each other's nodes
nor anybody else's.

Fixtures (registered by ``test/conftest.py``)
---------------------------------------------
``ros_domain_id``
    An ``int`` in 1..101, held exclusively (a file lock) for the test.
``ros_env``
    The ``dict`` of environment variables that put a process on that domain.
``ros_processes``
    A :class:`RosProcesses`: ``start(name, *args)``, ``wait_for_log``,
    ``kill``, ``stop``; every process is stopped when the test ends,
    whatever its outcome (SIGINT to the group, then SIGTERM, then SIGKILL).
``ros_node``
    A :class:`RosTestNode`: an rclpy node in its own context on the same
    domain, with bounded ``wait_for*`` helpers that spin an executor.

Every wait is bounded; a timeout raises :class:`AssertionError` saying what
was awaited, with the tail of every process's log.
"""

from __future__ import annotations

import atexit
import contextlib
import os
import re
import signal
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Dict, List, Optional, Sequence, Union

__all__ = [
    'DEFAULT_TIMEOUT',
    'DomainLease',
    'allocate_domain_id',
    'ros_environment',
    'RosProcess',
    'RosProcesses',
    'RosTestNode',
]

#: Default bound, in seconds, of every wait in this module. Generous: the
#: machine has two cores and DDS discovery plus Python start-up of a node
#: takes a second or two there.
DEFAULT_TIMEOUT = 20.0

_POLL_S = 0.05
_LOG_TAIL_LINES = 40

# Process groups started by any RosProcesses in this interpreter and not yet
# known to be gone: the atexit safety net kills them if a finalizer never ran
# (e.g. pytest interrupted by Ctrl-C).
_LIVE_GROUPS: set = set()


@atexit.register
def _kill_leftover_groups() -> None:  # pragma: no cover - safety net
    for pgid in list(_LIVE_GROUPS):
        try:
            os.killpg(pgid, signal.SIGKILL)
        except (ProcessLookupError, PermissionError):
            pass


# --------------------------------------------------------------------------- domains

# one implementation of the leases, shared with ``soft-gripper demo``
from soft_gripper.domains import DomainLease, allocate_domain_id  # noqa: E402,F401


def ros_environment(domain_id: int, log_dir: Optional[Path] = None) -> Dict[str, str]:
    """Environment variables that put a process on ``domain_id``, this host only.

    Parameters
    ----------
    domain_id : int
        The ROS domain.
    log_dir : pathlib.Path, optional
        Where rcl writes its log files (``ROS_LOG_DIR``) instead of
        ``~/.ros/log``.

    Returns
    -------
    dict of str to str
        To be merged over ``os.environ``.
    """
    env = {
        'ROS_DOMAIN_ID': str(domain_id),
        # Jazzy's discovery control: only participants on this machine.
        'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST',
        'ROS_STATIC_PEERS': '',
        'RMW_IMPLEMENTATION': 'rmw_fastrtps_cpp',
        # Logs readable by regex: no colour codes, flushed at once.
        'RCUTILS_COLORIZED_OUTPUT': '0',
        'RCUTILS_LOGGING_BUFFERED_STREAM': '0',
        'PYTHONUNBUFFERED': '1',
    }
    if log_dir is not None:
        env['ROS_LOG_DIR'] = str(log_dir)
    return env


# --------------------------------------------------------------------------- processes


def ros_args(**params) -> tuple:
    """A node's command-line parameters: ``('--ros-args', '-p', 'name:=value', ...)``.

    Values as ROS reads them from the command line (YAML): ``True`` is ``true``, numbers and
    strings as written (``100.0`` stays a double, ``5`` an integer).
    """
    args = ['--ros-args']
    for name, value in params.items():
        text = str(value).lower() if isinstance(value, bool) else str(value)
        args += ['-p', f'{name}:={text}']
    return tuple(args)


def _tail(text: str, lines: int = _LOG_TAIL_LINES) -> str:
    return '\n'.join(text.splitlines()[-lines:])


@dataclass
class RosProcess:
    """One process started by :class:`RosProcesses`.

    Attributes
    ----------
    name : str
        Short label (the executable's name plus a counter).
    argv : list of str
        The command line.
    popen : subprocess.Popen
        The process; it leads its own session and process group.
    stdout_path, stderr_path : pathlib.Path
        Files receiving the process's output (rclpy logs go to stderr).
    ended_by : str or None
        After :meth:`RosProcesses.stop`: ``'exit'`` if it had already
        exited, else the signal name that ended it (``'SIGINT'``,
        ``'SIGTERM'`` or ``'SIGKILL'``).
    """

    name: str
    argv: List[str]
    popen: subprocess.Popen
    stdout_path: Path
    stderr_path: Path
    ended_by: Optional[str] = None

    @property
    def pid(self) -> int:
        """Process ID, also the process-group ID."""
        return self.popen.pid

    @property
    def returncode(self) -> Optional[int]:
        """Exit code (negative: killed by that signal), ``None`` while running."""
        return self.popen.poll()

    def running(self) -> bool:
        """Whether the process has not exited yet."""
        return self.popen.poll() is None

    def stdout(self) -> str:
        """Everything written to stdout so far."""
        return self.stdout_path.read_text(errors='replace')

    def stderr(self) -> str:
        """Everything written to stderr so far."""
        return self.stderr_path.read_text(errors='replace')

    def output(self) -> str:
        """stdout followed by stderr."""
        return self.stdout() + self.stderr()

    def describe(self, lines: int = _LOG_TAIL_LINES) -> str:
        """State and log tails, for failure messages."""
        state = 'running' if self.running() else f'exited with {self.returncode}'
        return (
            f'--- {self.name} (pid {self.pid}, {state}): {" ".join(self.argv)}\n'
            f'--- stdout tail ({self.stdout_path}):\n{_tail(self.stdout(), lines)}\n'
            f'--- stderr tail ({self.stderr_path}):\n{_tail(self.stderr(), lines)}'
        )


class RosProcesses:
    """Start, watch and stop node processes on one ROS domain.

    Parameters
    ----------
    domain_id : int
        Domain every process is put on.
    log_dir : pathlib.Path
        Directory for the processes' stdout/stderr files and rcl logs.
    sigint_timeout, sigterm_timeout : float, optional
        How long :meth:`stop` waits after SIGINT, then after SIGTERM,
        before escalating.
    """

    def __init__(
        self,
        domain_id: int,
        log_dir: Path,
        *,
        sigint_timeout: float = 5.0,
        sigterm_timeout: float = 3.0,
    ) -> None:
        self.domain_id = domain_id
        self.log_dir = Path(log_dir)
        self.log_dir.mkdir(parents=True, exist_ok=True)
        self.sigint_timeout = sigint_timeout
        self.sigterm_timeout = sigterm_timeout
        self.env = {**os.environ, **ros_environment(domain_id, self.log_dir / 'ros_log')}
        self.processes: List[RosProcess] = []
        self._count = 0

    # -- starting ------------------------------------------------------------

    @staticmethod
    def executable(name: str) -> Path:
        """Path of console script ``name`` in the venv running this interpreter.

        Raises
        ------
        FileNotFoundError
            If the script is not installed there.
        """
        path = Path(sys.executable).parent / name
        if not path.exists():
            raise FileNotFoundError(
                f'console script {name!r} not found at {path}; '
                f"is the package installed in this venv (pip install -e '.[ros,test]')?"
            )
        return path

    def start(
        self,
        executable_name: str,
        *args: str,
        env_extra: Optional[Dict[str, str]] = None,
        cwd: Optional[Union[str, Path]] = None,
    ) -> RosProcess:
        """Start the package's console script ``executable_name``.

        Parameters
        ----------
        executable_name : str
            E.g. ``'gripper_sim'``; resolved next to ``sys.executable``.
        *args : str
            Its arguments, e.g. ``'--ros-args', '-p', 'rate_hz:=100.0'``.
        env_extra, cwd
            As :meth:`start_command`.

        Returns
        -------
        RosProcess
        """
        argv = [str(self.executable(executable_name)), *map(str, args)]
        return self.start_command(argv, name=executable_name, env_extra=env_extra, cwd=cwd)

    def start_command(
        self,
        argv: Sequence[str],
        *,
        name: Optional[str] = None,
        env_extra: Optional[Dict[str, str]] = None,
        cwd: Optional[Union[str, Path]] = None,
    ) -> RosProcess:
        """Start an arbitrary command on this domain (e.g. ``[sys.executable, '-c', code]``).

        Parameters
        ----------
        argv : sequence of str
            The command line.
        name : str, optional
            Label for logs; the basename of ``argv[0]`` by default.
        env_extra : dict, optional
            Extra environment variables, applied last.
        cwd : path, optional
            Working directory.

        Returns
        -------
        RosProcess
        """
        self._count += 1
        label = f'{name or Path(argv[0]).name}-{self._count}'
        out_path = self.log_dir / f'{label}.stdout.log'
        err_path = self.log_dir / f'{label}.stderr.log'
        env = dict(self.env)
        if env_extra:
            env.update({k: str(v) for k, v in env_extra.items()})
        with open(out_path, 'wb') as out, open(err_path, 'wb') as err:
            popen = subprocess.Popen(
                list(map(str, argv)),
                stdin=subprocess.DEVNULL,
                stdout=out,
                stderr=err,
                env=env,
                cwd=cwd,
                start_new_session=True,
            )
        _LIVE_GROUPS.add(popen.pid)
        proc = RosProcess(label, list(map(str, argv)), popen, out_path, err_path)
        self.processes.append(proc)
        return proc

    # -- watching ------------------------------------------------------------

    def describe(self, lines: int = _LOG_TAIL_LINES) -> str:
        """State and log tails of every process, for failure messages."""
        if not self.processes:
            return '(no processes started)'
        return '\n'.join(p.describe(lines) for p in self.processes)

    def wait_for_log(
        self,
        proc: RosProcess,
        regex: Union[str, 're.Pattern[str]'],
        timeout: float = DEFAULT_TIMEOUT,
        *,
        stream: str = 'both',
    ) -> 're.Match[str]':
        """Wait until ``regex`` matches the process's output.

        The pattern is searched with ``re.MULTILINE`` in stdout and stderr
        (or only the one named by ``stream``: ``'stdout'``, ``'stderr'``).

        Returns
        -------
        re.Match
            The first match.

        Raises
        ------
        AssertionError
            On timeout, or at once if the process exits without the line.
        """
        pattern = re.compile(regex, re.MULTILINE) if isinstance(regex, str) else regex
        readers = {
            'both': (proc.stdout, proc.stderr),
            'stdout': (proc.stdout,),
            'stderr': (proc.stderr,),
        }[stream]
        deadline = time.monotonic() + timeout
        while True:
            exited = not proc.running()
            for read in readers:
                m = pattern.search(read())
                if m:
                    return m
            if exited:
                raise AssertionError(
                    f'{proc.name} exited ({proc.returncode}) before logging '
                    f'/{pattern.pattern}/\n{self.describe()}'
                )
            if time.monotonic() > deadline:
                raise AssertionError(
                    f'timed out after {timeout:.1f} s waiting for {proc.name} to log '
                    f'/{pattern.pattern}/\n{self.describe()}'
                )
            time.sleep(_POLL_S)

    def wait_for_exit(self, proc: RosProcess, timeout: float = DEFAULT_TIMEOUT) -> int:
        """Wait for the process to exit by itself and return its exit code.

        Raises
        ------
        AssertionError
            If it is still running after ``timeout`` seconds.
        """
        try:
            code = proc.popen.wait(timeout)
        except subprocess.TimeoutExpired:
            raise AssertionError(
                f'timed out after {timeout:.1f} s waiting for {proc.name} to exit\n'
                f'{self.describe()}'
            ) from None
        self._sweep(proc)
        return code

    # -- stopping ------------------------------------------------------------

    def kill(self, proc: RosProcess, sig: int = signal.SIGINT) -> None:
        """Send ``sig`` to the process's whole group; no-op if it is gone."""
        try:
            os.killpg(proc.pid, sig)
        except ProcessLookupError:
            pass

    def _sweep(self, proc: RosProcess) -> None:
        # The leader is gone; kill any member of its group that outlived it.
        try:
            os.killpg(proc.pid, signal.SIGKILL)
        except (ProcessLookupError, PermissionError):
            pass
        _LIVE_GROUPS.discard(proc.pid)

    def stop(
        self,
        proc: RosProcess,
        sigint_timeout: Optional[float] = None,
        sigterm_timeout: Optional[float] = None,
    ) -> int:
        """End the process: SIGINT, bounded wait, SIGTERM, bounded wait, SIGKILL.

        Each signal goes to the whole process group. Sets ``proc.ended_by``.

        Returns
        -------
        int
            The process's return code (negative: the signal that killed it).
        """
        if proc.popen.poll() is not None:
            proc.ended_by = proc.ended_by or 'exit'
            self._sweep(proc)
            return proc.popen.returncode
        steps = (
            (signal.SIGINT, self.sigint_timeout if sigint_timeout is None else sigint_timeout),
            (signal.SIGTERM, self.sigterm_timeout if sigterm_timeout is None else sigterm_timeout),
            (signal.SIGKILL, 10.0),
        )
        for sig, wait_s in steps:
            self.kill(proc, sig)
            try:
                proc.popen.wait(wait_s)
            except subprocess.TimeoutExpired:
                continue
            proc.ended_by = signal.Signals(sig).name
            break
        self._sweep(proc)
        return proc.popen.returncode

    def close(self) -> None:
        """Stop every process, last started first. Called by the fixture finalizer."""
        errors = []
        for proc in reversed(self.processes):
            try:
                self.stop(proc)
            except Exception as exc:  # keep stopping the others
                errors.append(f'{proc.name}: {exc!r}')
        if errors:
            raise RuntimeError('failed to stop: ' + '; '.join(errors))


# --------------------------------------------------------------------------- the test's own node


class _Decoded(list):
    """A list of serialized messages that reads as the decoded messages (cached)."""

    def __init__(self, msg_type: type):
        super().__init__()
        self._type = msg_type

    def _get(self, i: int) -> Any:
        item = list.__getitem__(self, i)
        if isinstance(item, bytes):
            from rclpy.serialization import deserialize_message

            item = deserialize_message(item, self._type)
            list.__setitem__(self, i, item)
        return item

    def __getitem__(self, i):
        if isinstance(i, slice):
            return [self._get(k) for k in range(*i.indices(len(self)))]
        return self._get(i if i >= 0 else len(self) + i)

    def __iter__(self):
        return (self._get(k) for k in range(len(self)))


class RosTestNode:
    """An rclpy node in its own context, on the test's domain.

    Parameters
    ----------
    domain_id : int
        The domain (also applied through the environment by the fixture).
    name : str, optional
        Node name.
    describe_processes : callable, optional
        Returns text appended to timeout messages (the fixture passes
        :meth:`RosProcesses.describe`).

    Attributes
    ----------
    context : rclpy.context.Context
    node : rclpy.node.Node
    executor : rclpy.executors.SingleThreadedExecutor
    """

    def __init__(
        self,
        domain_id: int,
        name: str = 'test_harness',
        describe_processes: Optional[Callable[[], str]] = None,
    ) -> None:
        from rclpy.executors import SingleThreadedExecutor

        from soft_gripper.nodes.node_support import private_node

        self.domain_id = domain_id
        self._describe = describe_processes or (lambda: '')
        # No signal handlers: Ctrl-C must stay pytest's.
        self.context, self.node, self.executor = private_node(
            name, domain_id, SingleThreadedExecutor
        )

    def close(self) -> None:
        """Destroy the node and shut the context down."""
        from soft_gripper.nodes.node_support import close_private_node

        close_private_node(self.context, self.node, self.executor)

    # -- spinning ------------------------------------------------------------

    def _timeout(self, what: str, timeout: float) -> AssertionError:
        return AssertionError(
            f'timed out after {timeout:.1f} s waiting for {what} '
            f'(domain {self.domain_id})\n{self._describe()}'
        )

    def spin_for(self, seconds: float) -> None:
        """Spin the executor for ``seconds`` (let callbacks run)."""
        deadline = time.monotonic() + seconds
        while (left := deadline - time.monotonic()) > 0:
            self.executor.spin_once(timeout_sec=min(_POLL_S, left))

    def wait_for(
        self,
        predicate: Callable[[], Any],
        timeout: float = DEFAULT_TIMEOUT,
        what: Optional[str] = None,
    ) -> Any:
        """Spin until ``predicate()`` is truthy and return its value.

        Parameters
        ----------
        predicate : callable
            Checked before each spin.
        timeout : float, optional
            Bound in seconds.
        what : str, optional
            Description for the timeout message (default: the predicate's
            repr).

        Raises
        ------
        AssertionError
            On timeout, naming ``what`` and showing the processes' logs.
        """
        deadline = time.monotonic() + timeout
        while True:
            value = predicate()
            if value:
                return value
            if time.monotonic() > deadline:
                raise self._timeout(what or repr(predicate), timeout)
            self.executor.spin_once(timeout_sec=_POLL_S)

    # -- topics --------------------------------------------------------------

    def publisher(self, topic: str, msg_type: type, qos: Any = 10):
        """Create a publisher on the test node."""
        return self.node.create_publisher(msg_type, topic, qos)

    def subscribe(self, topic: str, msg_type: type, qos: Any = 10, raw: bool = False) -> List[Any]:
        """Subscribe for the rest of the test; returns the list messages are appended to.

        Messages arrive only while something spins (:meth:`wait_for`,
        :meth:`spin_for`, ...). With ``raw`` the messages are taken undecoded
        (cheap enough for a test node to keep up with a 1-2 kHz loop on a
        loaded machine) and decoded when the list is read.
        """
        received: List[Any] = _Decoded(msg_type) if raw else []
        self.node.create_subscription(msg_type, topic, received.append, qos, raw=raw)
        return received

    def wait_for_message(
        self,
        topic: str,
        msg_type: type,
        timeout: float = DEFAULT_TIMEOUT,
        qos: Any = 10,
        predicate: Optional[Callable[[Any], bool]] = None,
    ) -> Any:
        """Wait for the next message on ``topic`` (satisfying ``predicate``) and return it.

        Parameters
        ----------
        topic : str
        msg_type : type
            E.g. ``sensor_msgs.msg.JointState``.
        timeout : float, optional
        qos : QoSProfile or int, optional
            Must be compatible with the publisher's (best effort for
            ``/clock``).
        predicate : callable, optional
            Only a message for which it returns true is accepted.

        Raises
        ------
        AssertionError
            On timeout.
        """
        received: List[Any] = []

        def callback(msg: Any) -> None:
            if predicate is None or predicate(msg):
                received.append(msg)

        sub = self.node.create_subscription(msg_type, topic, callback, qos)
        try:
            self.wait_for(
                lambda: received,
                timeout,
                what=f'a {msg_type.__name__} on {topic}'
                + (' matching the predicate' if predicate else ''),
            )
        finally:
            self.node.destroy_subscription(sub)
        return received[0]

    def wait_for_subscribers(self, pub: Any, n: int = 1, timeout: float = DEFAULT_TIMEOUT) -> int:
        """Wait until publisher ``pub`` has at least ``n`` matched subscriptions."""
        return self.wait_for(
            lambda: pub.get_subscription_count() >= n and pub.get_subscription_count(),
            timeout,
            what=f'{n} subscriber(s) on {pub.topic_name}',
        )

    def wait_for_publishers(self, topic: str, n: int = 1, timeout: float = DEFAULT_TIMEOUT) -> int:
        """Wait until ``topic`` has at least ``n`` publishers in the graph."""
        return self.wait_for(
            lambda: self.node.count_publishers(topic) >= n and self.node.count_publishers(topic),
            timeout,
            what=f'{n} publisher(s) on {topic}',
        )

    def wait_for_node(self, name: str, timeout: float = DEFAULT_TIMEOUT) -> bool:
        """Wait until a node called ``name`` (without namespace) is in the graph."""
        return self.wait_for(
            lambda: name in self.node.get_node_names(), timeout, what=f'node {name!r} in the graph'
        )

    # -- services ------------------------------------------------------------

    def call_service(
        self, srv_type: type, name: str, request: Any = None, timeout: float = DEFAULT_TIMEOUT
    ) -> Any:
        """Call service ``name`` and return its response, waiting for it to appear first.

        Raises
        ------
        AssertionError
            If the service does not appear or answer within ``timeout``.
        """
        client = self.node.create_client(srv_type, name)
        try:
            self.wait_for(client.service_is_ready, timeout, what=f'service {name}')
            future = client.call_async(request if request is not None else srv_type.Request())
            self.wait_for(future.done, timeout, what=f'a response from service {name}')
            return future.result()
        finally:
            self.node.destroy_client(client)


@contextlib.contextmanager
def isolated_ros(log_dir: Path, node_name: str):
    """A leased ROS domain for a script (the benches): ``(processes, test node)``.

    Puts this process on the domain, localhost discovery only (what the test node and
    every process started from here inherit), and ends the processes and the node on
    exit, whatever happened -- as the ``ros_processes``/``ros_node`` fixtures do for tests.
    """
    with allocate_domain_id() as lease:
        os.environ.update(
            {'ROS_DOMAIN_ID': str(lease.domain_id), 'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST'}
        )
        procs = RosProcesses(lease.domain_id, log_dir)
        node = RosTestNode(lease.domain_id, name=node_name)
        try:
            yield procs, node
        finally:
            node.close()
            procs.close()
