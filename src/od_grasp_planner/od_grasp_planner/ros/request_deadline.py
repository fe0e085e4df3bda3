"""Request deadlines on the wire: builtin_interfaces/Time (ROS time; zero = none) <-> planning_deadline.Deadline.

A deadline travels as an absolute ROS time, not as a duration: the server cannot see how long a
request waited in its queue (a request stays in the middleware until a thread takes it), so only
an instant lets it tell that a queued request is already late. Caller and server read the same
clock on one machine; across hosts their clocks must agree as for any stamp.
"""

from __future__ import annotations

from builtin_interfaces.msg import Time as TimeMsg
from rclpy.clock import Clock
from rclpy.duration import Duration

from od_grasp_planner.planning_deadline import NO_DEADLINE, Deadline


def deadline_to_msg(clock: Clock, timeout_s: float) -> TimeMsg:
    """The ROS time ``timeout_s`` seconds from now on ``clock``."""
    return (clock.now() + Duration(nanoseconds=int(timeout_s * 1e9))).to_msg()


def deadline_from_msg(stamp: TimeMsg, clock: Clock) -> Deadline:
    """The request's deadline on this process's monotonic clock (NO_DEADLINE for a zero stamp)."""
    stamp_ns = int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)
    if stamp_ns == 0:
        return NO_DEADLINE
    return Deadline.after((stamp_ns - clock.now().nanoseconds) / 1e9)
