"""Shared test set-up: markers, a private DDS domain per run, one rclpy context per test.

Markers (registered in pyproject.toml): a test or module marked ``ros`` spins real rclpy nodes or
talks DDS (in this process or through console scripts) and asserts nothing about wall-clock time;
``realtime`` marks wall-clock behaviour, run by ``make realtime`` and left out of ``make test``.
:func:`pytest_collection_modifyitems` marks every other test ``unit``, and refuses a test that
takes ``ros_context`` without ``ros`` or ``realtime``.
"""

from __future__ import annotations

import os

import pytest

from softleg_control.ros.node_main import use_discovery_profile

# Set before any test imports rclpy: a domain of its own for this pytest process (0..232 are
# valid with the default port mapping), discovery kept on this host, the nodes' Fast DDS
# profile for the test's own participants too (as the console scripts load it).
os.environ['ROS_DOMAIN_ID'] = str(1 + os.getpid() % 200)
os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
os.environ.setdefault('MPLBACKEND', 'Agg')
use_discovery_profile()

KINDS = ('unit', 'ros', 'realtime')


def pytest_collection_modifyitems(config, items):
    """Mark each test without a kind ``unit``; a test taking ``ros_context`` needs its kind."""
    for item in items:
        if any(item.get_closest_marker(kind) for kind in KINDS):
            continue
        if 'ros_context' in getattr(item, 'fixturenames', ()):
            raise pytest.UsageError(f'{item.nodeid} takes ros_context: mark it ros or realtime')
        item.add_marker(pytest.mark.unit)


@pytest.fixture
def ros_context():
    """An initialized ``rclpy.Context`` of this test alone, shut down afterwards.

    Destroy every node made in it before the test returns (the helpers in ``ros_helpers`` do),
    or its endpoints linger and answer later tests.
    """
    import rclpy

    context = rclpy.Context()
    rclpy.init(context=context)
    yield context
    rclpy.try_shutdown(context=context)
