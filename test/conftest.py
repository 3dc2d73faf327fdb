"""Shared pytest configuration and the ROS integration-test fixtures.

The fixtures live in :mod:`ros_harness` (``test/ros_harness.py``); this file
registers them. A test that uses ``ros_processes`` or ``ros_node`` is marked
``ros`` automatically, so ``pytest -m "not ros"`` runs only the fast tests.
"""

from __future__ import annotations

import importlib.util

import pytest
from deps import install_hint, under_ci
from ros_harness import RosProcesses, RosTestNode, allocate_domain_id, ros_environment

pytest_plugins = ['pytester']

_ROS_FIXTURES = {'ros_domain_id', 'ros_env', 'ros_processes', 'ros_node'}


def pytest_collection_modifyitems(config, items):
    """Mark ROS tests; skip them where rclpy is missing (never under CI)."""
    have_rclpy = importlib.util.find_spec('rclpy') is not None
    for item in items:
        if _ROS_FIXTURES & set(getattr(item, 'fixturenames', ())):
            item.add_marker(pytest.mark.ros)
        if item.get_closest_marker('ros') and not have_rclpy and not under_ci():
            # under CI they run, and fail on the import (deps.py: one rule)
            item.add_marker(
                pytest.mark.skip(reason=f"rclpy not importable: {install_hint('rclpy')}")
            )


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_makereport(item, call):
    """On a failing ROS test, attach the tail of every process's logs to the report."""
    outcome = yield
    report = outcome.get_result()
    procs = getattr(item, 'funcargs', {}).get('ros_processes')
    if report.failed and isinstance(procs, RosProcesses) and procs.processes:
        report.sections.append(('ROS process logs', procs.describe()))


@pytest.fixture
def ros_domain_id():
    """A ROS domain ID (1..101) held exclusively by this test."""
    lease = allocate_domain_id()
    try:
        yield lease.domain_id
    finally:
        lease.release()


@pytest.fixture
def ros_env(ros_domain_id, tmp_path):
    """Environment variables putting a process on the test's domain, localhost only."""
    return ros_environment(ros_domain_id, tmp_path / 'ros_log')


@pytest.fixture
def ros_processes(ros_domain_id, tmp_path):
    """Start node processes on the test's domain; all are stopped at teardown.

    Teardown runs whatever the test's outcome: SIGINT to each process group,
    then SIGTERM, then SIGKILL, each after a bounded wait.
    """
    procs = RosProcesses(ros_domain_id, tmp_path / 'processes')
    try:
        yield procs
    finally:
        procs.close()


@pytest.fixture
def ros_node(ros_domain_id, ros_env, ros_processes, monkeypatch):
    """An rclpy node in its own context on the test's domain; shut down at teardown."""
    for key, value in ros_env.items():
        monkeypatch.setenv(key, value)
    node = RosTestNode(ros_domain_id, describe_processes=ros_processes.describe)
    try:
        yield node
    finally:
        node.close()
