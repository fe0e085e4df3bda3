"""Fixtures of the ROS tests."""

from __future__ import annotations

import pytest

from tests.conftest import spun_in_background


@pytest.fixture
def perception_node(ros_context):
    """A perception_node spun in the background; what it publishes on /od/objects is kept in
    ``published`` (not sent) and its warnings in ``warnings``."""
    from rclpy.executors import SingleThreadedExecutor

    from od_perception.ros.perception_node import PerceptionNode

    node = PerceptionNode()
    node.published, node.warnings = [], []
    node.objects_pub.publish = node.published.append
    logger = node.get_logger()
    warn = logger.warning
    node.get_logger = lambda: type("L", (), {"warning": lambda _s, m: (node.warnings.append(m), warn(m)),
                                             "info": lambda _s, m: logger.info(m)})()
    yield from spun_in_background(node, SingleThreadedExecutor())
