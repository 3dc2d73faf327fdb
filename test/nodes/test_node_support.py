"""soft_gripper.nodes.node_support helpers on the real rclpy logger (no processes)."""

from __future__ import annotations

from deps import require

require('rclpy')

import pytest  # noqa: E402
import rclpy.logging  # noqa: E402

from soft_gripper.nodes.node_support import Throttle, jitter_us  # noqa: E402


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


def test_jitter_is_the_deviation_from_the_period_in_microseconds():
    # |interval - 1 ms| = 0, 200, 100, 0 µs: median 50 µs, max 200 µs, and numpy's linear
    # 99th percentile between the two largest, 100 + 0.97 · 100 µs
    j = jitter_us([0.001, 0.0012, 0.0009, 0.001], 0.001)
    assert list(j) == ['jitter_p50_us', 'jitter_p99_us', 'jitter_max_us']
    assert j['jitter_p50_us'] == pytest.approx(50.0)
    assert j['jitter_p99_us'] == pytest.approx(197.0)
    assert j['jitter_max_us'] == pytest.approx(200.0)
    assert jitter_us([], 0.001) == dict.fromkeys(j, 0.0)
