"""RosRobotBackend helpers that need no running graph."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("rclpy")

from od_grasp_planner.ros.msg_conversions import msg_to_trajectory, trajectory_to_msg  # noqa: E402
from od_grasp_planner.ros.ros_backend import drop_repeated_points  # noqa: E402

pytestmark = pytest.mark.ros


def test_repeated_start_point_is_dropped_so_the_message_is_valid():
    q = np.zeros(6)
    # The current joints prepended to a path that starts (almost) there: a segment shorter than 1 ns.
    times = np.array([0.0, 2.5e-11, 0.5, 1.0])
    positions = np.array([q, q + 1e-10, q + 0.1, q + 0.2])
    with pytest.raises(ValueError, match="increase strictly"):
        msg_to_trajectory(trajectory_to_msg(times, positions))
    t, p = drop_repeated_points(times, positions)
    np.testing.assert_allclose(t, [0.0, 0.5, 1.0])
    np.testing.assert_allclose(p, positions[[0, 2, 3]])
    t2, p2 = msg_to_trajectory(trajectory_to_msg(t, p))
    np.testing.assert_allclose(t2, t)


def test_distinct_points_at_one_time_are_kept_for_the_server_to_reject():
    q = np.zeros(6)
    t, p = drop_repeated_points(np.array([0.0, 0.0]), np.array([q, q + 0.5]))
    assert len(t) == 2
