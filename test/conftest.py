"""Test isolation for the ROS tests: a private DDS domain per run, one rclpy context per test."""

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
