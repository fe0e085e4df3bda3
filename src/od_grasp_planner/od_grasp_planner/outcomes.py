"""Outcome codes of planning, motion planning, the clear-table loop and the robot's commands.

Code decides, prose explains: every outcome carries one of these codes beside a human message, and
callers branch on the code only. The interface files repeat the same numbers as constants (nav2
style: ``uint16 NONE=0`` ... and a ``uint16 error_code`` field) in PlanClearTable.srv,
PlanMotion.srv, GraspPlan.msg, ClearTable.action (ErrorCode) and ExecuteTrajectory.action /
GripperCommand.action (RobotCode); a test checks that they agree.
"""

from __future__ import annotations

from enum import IntEnum


class ErrorCode(IntEnum):
    """Outcome of a planning request, a motion request, a pick stage or a clear-table run."""

    NONE = 0  # success
    # Bad requests (the planner refuses them and keeps serving).
    INVALID_REQUEST = 1  # unknown method, malformed field, request of an unknown kind
    UNKNOWN_OBJECT = 2  # an object name not in the catalogue
    INVALID_POSE = 3  # NaN or infinite pose, quaternion not of unit norm, frame not "world"
    INVALID_START_STATE = 4  # start joints not 6 finite numbers within the joint limits
    NO_OBJECTS = 5  # nothing on the table to plan for
    MISSING_INPUT = 6  # no objects / joint states received yet, or stale
    BUSY = 7  # another request of this kind is running
    DEADLINE_PASSED = 8  # the request's deadline passed before (or while) it was planned
    # Planning outcomes.
    NO_FEASIBLE_GRASP = 10  # every candidate tried failed (or was out of reach)
    OUT_OF_REACH = 11  # no IK solution within the joint limits
    NO_PATH = 12  # no collision-free joint path within the time limit
    MOTION_BLOCKED = 13  # a straight line (approach, lift, back-out) blocked too early
    COLLISION = 14  # a configuration in collision
    FALL_PREDICTED = 15  # a feasible pick predicted to make another object fall (fall_prediction.py)
    # Execution outcomes (the clear-table loop).
    MOTION_FAILED = 20  # the arm did not follow a trajectory (see the robot code in the message)
    GRIPPER_FAILED = 21  # the gripper command failed
    GRASP_EMPTY = 22  # the fingers closed on nothing
    GRASP_SLIPPED = 23  # the fingers stalled but the object did not rise with the hand
    DROPPED_IN_CARRY = 24  # the object slipped out of the hand while carrying
    CANNOT_RETURN_HOME = 25  # a robot fault: no way home from where the arm is
    ROBOT_UNAVAILABLE = 26  # a server, topic or node of the robot is missing
    PLANNER_UNAVAILABLE = 27  # the planning service is missing or did not answer
    CANCELLED = 28
    CYCLE_LIMIT = 29  # the safety bound on observe-plan-execute cycles was reached
    MAX_PICKS = 30  # stopped after the requested number of picks
    INTERNAL_ERROR = 99  # a bug: the message holds the exception


class RobotCode(IntEnum):
    """Outcome of one robot command (arm trajectory or gripper), as the sim's actions report it."""

    NONE = 0
    INVALID_GOAL = 1  # malformed trajectory or gripper goal (names, NaN, times, width)
    START_MISMATCH = 2  # the trajectory does not start where the arm is
    JOINT_LIMITS = 3  # a point outside the joint limits
    VELOCITY_LIMITS = 4  # a segment faster than the joint speed limits
    TRACKING_ERROR = 5  # the arm lagged behind (blocked)
    GOAL_NOT_REACHED = 6  # stopped short of the final point
    BLOCKED = 7  # the fingers stopped before the requested opening
    TIMEOUT = 8  # the command did not finish within its deadline
    CANCELLED = 9
    BUSY = 10  # another motion was executing
    UNAVAILABLE = 11  # the server is missing or disappeared (client side)
    REJECTED = 12  # the server rejected the goal (client side)


class InvalidInput(ValueError):
    """A request the planner refuses, with its ErrorCode (a ValueError, so callers that only know
    ValueError still catch it)."""

    def __init__(self, code: ErrorCode, message: str):
        super().__init__(message)
        self.code = ErrorCode(code)

    def __reduce__(self):
        """Pickled with both arguments: an od-bench worker's exception reaches the pool (without
        this, unpickling called __init__ with the message only, the pool's result thread died and
        od-bench hung)."""
        return type(self), (self.code, str(self))
