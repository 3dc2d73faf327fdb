"""soft_gripper.nodes.node_support helpers on the real rclpy logger (no processes)."""

from __future__ import annotations

from deps import require

require('rclpy')

import rclpy.logging  # noqa: E402

from soft_gripper.nodes.node_support import Throttle  # noqa: E402


def test_one_throttle_logs_at_every_severity():
    """rclpy binds one severity to each line that logs and raises ValueError ("Logger
    severity cannot be changed between calls") when that line logs at another: a
    controller that logged an accepted reference (info) and then a dropped joint state
    (warning) through one Throttle died in its callback (CI, test_robustness)."""
    log = rclpy.logging.get_logger('throttle_test')
    throttle = Throttle(period_s=0.0)
    for method in (log.info, log.warn, log.warning, log.error, log.debug, log.info, log.warn):
        assert throttle(method, method.__name__, f'a line at {method.__name__}')


def test_a_repeated_line_is_suppressed_and_counted():
    lines = []
    throttle = Throttle(period_s=60.0)
    assert throttle(lines.append, 'k', 'fault at 1.0 s')
    assert not throttle(lines.append, 'k', 'fault at 2.0 s')  # the same kind of text
    assert throttle(lines.append, 'k', 'another fault')  # another kind: logged at once
    assert lines == ['fault at 1.0 s', 'another fault']
