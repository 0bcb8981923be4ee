"""Helpers for tests that spin real rclpy nodes in the test process."""

from __future__ import annotations

import os
import time
from collections.abc import Callable

DOMAINS = 20
"""DDS domains [count] a pytest process owns: its ``ROS_DOMAIN_ID`` (conftest.py) and the next."""


def domain_id(offset: int) -> str:
    """The ``ROS_DOMAIN_ID`` ``offset`` (1 .. DOMAINS - 1) past this process's own, as a string.

    For console scripts kept apart from the nodes of the test process.
    """
    assert 0 < offset < DOMAINS, offset
    return str(1 + (int(os.environ['ROS_DOMAIN_ID']) - 1 + offset) % 200)


def spin_until(executor, predicate: Callable[[], bool], timeout: float = 10.0,
               step: float = 0.01) -> bool:
    """Spin ``executor`` until ``predicate()`` holds or ``timeout`` [s] of wall time passes.

    Returns whether the predicate held.
    """
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if predicate():
            return True
        executor.spin_once(timeout_sec=step)
    return predicate()


def wait_for_matching(executor, endpoints, timeout: float = 10.0) -> None:
    """Spin until every publisher / subscription in ``endpoints`` has a matched peer.

    Raises
    ------
    AssertionError
        If some endpoint is still unmatched after ``timeout`` [s].
    """
    def matched(endpoint):
        count = (endpoint.get_subscription_count() if hasattr(endpoint, 'get_subscription_count')
                 else endpoint.get_publisher_count())
        return count > 0

    ok = spin_until(executor, lambda: all(matched(e) for e in endpoints), timeout)
    assert ok, f'endpoints not matched within {timeout} s: {[e.topic_name for e in endpoints]}'
