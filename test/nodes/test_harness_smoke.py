"""The integration harness itself: real processes, real DDS, reliable cleanup."""

from __future__ import annotations

import sys
import textwrap
import time
from pathlib import Path

import pytest
from ros_harness import RosProcesses, allocate_domain_id

TEST_DIR = Path(__file__).resolve().parents[1]

TALKER = textwrap.dedent('''
    import os
    import rclpy
    from rclpy.executors import ExternalShutdownException
    from std_msgs.msg import String

    rclpy.init()
    node = rclpy.create_node('smoke_talker')
    pub = node.create_publisher(String, 'smoke_chatter', 10)
    text = 'domain=%s pid=%d' % (os.environ['ROS_DOMAIN_ID'], os.getpid())
    node.create_timer(0.1, lambda: pub.publish(String(data=text)))
    node.get_logger().info('talker up')
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    rclpy.try_shutdown()
    print('talker stopped', flush=True)
''')

LISTENER = textwrap.dedent('''
    import rclpy
    from rclpy.executors import ExternalShutdownException
    from std_msgs.msg import String

    rclpy.init()
    node = rclpy.create_node('smoke_listener')
    node.create_subscription(String, 'smoke_in', lambda m: print('heard:', m.data, flush=True), 10)
    print('listener ready', flush=True)
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
''')

STUBBORN = textwrap.dedent('''
    import os, signal, subprocess, sys, time
    ignore = sys.argv[1].split(',')
    for name in ignore:
        signal.signal(getattr(signal, name), signal.SIG_IGN)
    # a grandchild in the same process group, which must die with it
    child = subprocess.Popen([sys.executable, '-c', 'import time; time.sleep(600)'])
    print('stubborn ready', os.getpid(), child.pid, flush=True)
    while True:
        time.sleep(0.1)
''')


def _gone(pid: int) -> bool:
    """True if ``pid`` no longer exists or is a zombie."""
    try:
        with open(f'/proc/{pid}/stat') as f:
            return f.read().rsplit(')', 1)[1].split()[0] == 'Z'
    except FileNotFoundError:
        return True


def _wait_gone(pid: int, timeout: float = 10.0) -> bool:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if _gone(pid):
            return True
        time.sleep(0.05)
    return _gone(pid)


def test_process_to_test_node_over_dds(ros_processes, ros_node, ros_domain_id):
    from std_msgs.msg import String

    talker = ros_processes.start_command([sys.executable, '-c', TALKER], name='talker')
    ros_processes.wait_for_log(talker, r'\[smoke_talker\]: talker up')
    msg = ros_node.wait_for_message('/smoke_chatter', String)
    assert msg.data == f'domain={ros_domain_id} pid={talker.pid}'
    ros_node.wait_for_node('smoke_talker')

    assert ros_processes.stop(talker) == 0
    assert talker.ended_by == 'SIGINT'
    assert 'talker stopped' in talker.stdout()


def test_test_node_to_process_over_dds(ros_processes, ros_node):
    from std_msgs.msg import String

    listener = ros_processes.start_command([sys.executable, '-c', LISTENER], name='listener')
    ros_processes.wait_for_log(listener, r'^listener ready$')
    pub = ros_node.publisher('/smoke_in', String)
    assert ros_node.wait_for_subscribers(pub, 1) >= 1
    ros_node.node.create_timer(0.1, lambda: pub.publish(String(data='ping')))
    ros_node.wait_for(lambda: 'heard: ping' in listener.stdout(), what='the listener to hear ping')


def test_other_domain_is_invisible(ros_processes, ros_node):
    """A talker on another domain must not reach this test's node."""
    from std_msgs.msg import String

    with allocate_domain_id(exclude=[ros_node.domain_id]) as other:
        talker = ros_processes.start_command(
            [sys.executable, '-c', TALKER],
            name='foreign-talker',
            env_extra={'ROS_DOMAIN_ID': str(other.domain_id)},
        )
        ros_processes.wait_for_log(talker, r'talker up')
        heard = ros_node.subscribe('/smoke_chatter', String)
        ros_node.spin_for(2.0)
        assert heard == []
        assert 'smoke_talker' not in ros_node.node.get_node_names()
        ros_processes.stop(talker)


@pytest.mark.parametrize(
    'ignored, ended_by',
    [
        ('SIGINT', 'SIGTERM'),
        ('SIGINT,SIGTERM', 'SIGKILL'),
    ],
)
def test_stop_escalates(tmp_path, ignored, ended_by):
    procs = RosProcesses(0, tmp_path, sigint_timeout=0.5, sigterm_timeout=0.5)
    p = procs.start_command([sys.executable, '-c', STUBBORN, ignored], name='stubborn')
    m = procs.wait_for_log(p, r'stubborn ready (\d+) (\d+)')
    grandchild = int(m.group(2))
    procs.close()
    assert p.ended_by == ended_by
    assert not p.running()
    assert _wait_gone(grandchild), 'grandchild survived its process group being stopped'


def test_wait_for_log_timeout_names_what_and_shows_logs(tmp_path):
    procs = RosProcesses(0, tmp_path)
    p = procs.start_command(
        [sys.executable, '-c', 'import time; print("hello from child", flush=True); time.sleep(60)']
    )
    try:
        procs.wait_for_log(p, r'^hello from child$', timeout=10)
        with pytest.raises(AssertionError) as err:
            procs.wait_for_log(p, r'never printed', timeout=0.3)
        assert 'never printed' in str(err.value)
        assert 'hello from child' in str(err.value)
    finally:
        procs.close()
    # ended by the first signal normally; on a loaded machine the interpreter may still be
    # starting when SIGINT arrives and the escalation takes over -- both are a clean end
    assert p.ended_by in ('SIGINT', 'SIGTERM') and p.returncode != 0


def test_wait_for_log_fails_fast_when_process_exits(tmp_path):
    procs = RosProcesses(0, tmp_path)
    p = procs.start_command([sys.executable, '-c', 'import sys; sys.exit("boom")'])
    t0 = time.monotonic()
    with pytest.raises(AssertionError, match='exited'):
        procs.wait_for_log(p, r'ready', timeout=20)
    assert time.monotonic() - t0 < 10
    assert 'boom' in p.stderr()
    procs.close()


def test_domain_leases_are_exclusive():
    a = allocate_domain_id()
    b = allocate_domain_id()
    try:
        assert a.domain_id != b.domain_id
        assert 1 <= a.domain_id <= 101 and 1 <= b.domain_id <= 101
    finally:
        a.release()
        b.release()


def test_missing_console_script_is_a_clear_error(tmp_path):
    with pytest.raises(FileNotFoundError, match='no_such_node'):
        RosProcesses(0, tmp_path).start('no_such_node')


def test_fixture_cleans_up_when_the_test_fails(pytester):
    """The finalizer stops a SIGINT-ignoring process even though its test failed."""
    pytester.makeini(f'[pytest]\npythonpath = {TEST_DIR}\n')
    pytester.makeconftest((TEST_DIR / 'conftest.py').read_text())
    pid_file = pytester.path / 'pids.txt'
    pytester.makepyfile(
        test_inner=textwrap.dedent(f'''
        import sys
        STUBBORN = {STUBBORN!r}

        def test_fails(ros_processes):
            ros_processes.sigint_timeout = 0.5
            p = ros_processes.start_command([sys.executable, '-c', STUBBORN, 'SIGINT'])
            m = ros_processes.wait_for_log(p, r'stubborn ready (\\d+) (\\d+)')
            open({str(pid_file)!r}, 'w').write(m.group(1) + ' ' + m.group(2))
            assert False, 'deliberate failure'
    ''')
    )
    result = pytester.runpytest_subprocess('-q', timeout=120)
    result.assert_outcomes(failed=1)
    result.stdout.fnmatch_lines(['*ROS process logs*', '*stubborn ready*'])
    pids = [int(x) for x in pid_file.read_text().split()]
    assert all(_wait_gone(pid) for pid in pids), f'left running: {pids}'
