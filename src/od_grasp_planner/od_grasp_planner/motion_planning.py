"""Joint-space motion planning (OMPL RRTConnect) and straight Cartesian lines (timing: trajectory.py).

- plan_joint_path: the straight joint-space segment first (checked every ``resolution_rad``), else
  RRTConnect within the joint limits (extensions up to ``range_rad``), OMPL's motion validator checking states every
  ``resolution_rad`` radians of Euclidean joint distance (its states and order, the inner states of
  a motion checked as one batch: _batched_motion_validator), then deterministic step-bounded
  simplification (rope shortcut, vertex reduction, close-vertex collapse) and a final re-check of
  the whole interpolated path every ``final_resolution_rad`` (finer: at ``resolution_rad`` = 1.5
  degrees the tip of the outstretched arm moves up to about 2 cm between checked states, enough to
  sweep a fingertip through a can's rim; searching at the fine spacing costs about 1.5x the
  planning time, checking only the answer costs a few ms). A path that fails the fine check is
  planned again once with the fine spacing. The OMPL RNG is seeded with ``seed + 1`` (OMPL refuses
  seed 0).
- Budget: a search ends after a number of collision checks (``CheckBudget``: every call of the
  validity function, the direct segment's and the final re-check's included), never after a
  wall-clock time. With the seed this makes a plan a function of its inputs alone: the same
  request gives the same path, and the same success or failure, on a loaded machine or a quiet
  one, in the benchmark or in the node. A check costs 30-60 us here (56 us measured with the
  machine shared), so the default of 20 000 checks is the paper's 1 s per trial on a quiet machine;
  on 12 published 4-object scenes (OD and GR, 61 searches) every solved search used at most 5 824
  (median 1 471), so only a search with no path spends it all.
- plan_cartesian_line: tip poses every ``step_m`` metres on the line (slerp for the rotation), IK
  solution closest to the previous configuration, rejected when any joint jumps more than
  ``max_joint_jump_rad``; every joint segment is collision-checked at ``resolution_rad``;
  fraction = reached length / line length.
"""

from __future__ import annotations

import collections
import functools
import math
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from od_grasp_planner.kinematics import inverse_kinematics, within_limits
from od_grasp_planner.robot_description import JOINT_LOWER, JOINT_UPPER, TOOL_OFFSET_M
from od_grasp_planner.transforms import matrix_to_quaternion, quaternion_to_matrix

DEFAULT_RESOLUTION_RAD = math.radians(1.5)
# Spacing of the final check of a joint path (direct segment or simplified RRTConnect path), rad:
# at most about 7 mm between checked tip positions at full extension.
DEFAULT_FINAL_RESOLUTION_RAD = math.radians(0.5)
# RRTConnect extension length (joint-space Euclidean, rad). OMPL's default (0.2 x the space's
# extent, 3.5 rad here) wastes most collision checks on long extensions that end in collision;
# 1 rad cut the checks per solved problem by 2.5x on the published scenes.
DEFAULT_RANGE_RAD = 1.0
# A measured start or goal this close outside a joint limit (a simulated or real arm resting
# against its limit) is clipped onto it instead of refused.
LIMIT_SNAP_RAD = 0.02

# Collision checks one motion-planning trial may spend (see CheckBudget).
DEFAULT_CHECK_BUDGET = 20_000

ValidityFn = Callable[[np.ndarray], bool]


class CheckBudget:
    """A count of collision checks (validity-function calls) that planning may spend.

    One budget can be shared by several searches (a trial's path to the pre-grasp and its
    touching-only fallback); ``counting(fn)`` wraps a validity function so every call is spent.
    """

    def __init__(self, limit: int) -> None:
        if int(limit) < 1:
            raise ValueError(f"a check budget must be at least 1 check, got {limit!r}")
        self.limit = int(limit)
        self.used = 0

    @property
    def exhausted(self) -> bool:
        """True once ``used`` has reached ``limit``."""
        return self.used >= self.limit

    def counting(self, fn: ValidityFn) -> ValidityFn:
        """``fn`` with every call counted against this budget."""

        def counted(q: np.ndarray) -> bool:
            self.used += 1
            return fn(q)

        many = getattr(fn, "first_invalid", None)
        if many is not None:

            def counted_many(states: np.ndarray) -> int:
                k = int(many(states))
                self.used += len(states) if k < 0 else k + 1  # what one-by-one checks would spend
                return k

            counted.first_invalid = counted_many
        return counted


@dataclass(frozen=True)
class MotionPlan:
    """A joint path (m, 6) radians from start to goal (waypoints, not densely interpolated)."""

    success: bool
    path: np.ndarray
    reason: str
    planning_time_s: float


@dataclass(frozen=True)
class CartesianPath:
    """Joint configurations (k, 6) along a tip line, starting at q_start; ``fraction`` in [0, 1]."""

    path: np.ndarray
    fraction: float
    reason: str = ""

    @property
    def success(self) -> bool:
        """True when the whole line is feasible."""
        return self.fraction >= 1.0 - 1e-9


def _joint_vector(q: np.ndarray, what: str) -> np.ndarray:
    q = np.asarray(q, dtype=float)
    if q.shape != (6,) or not np.all(np.isfinite(q)):
        raise ValueError(f"{what} must be 6 finite joint values (radians), got shape {q.shape}")
    return q


def interpolate_joint_path(path: np.ndarray, max_step_rad: float = DEFAULT_RESOLUTION_RAD) -> np.ndarray:
    """Densify a joint path so no joint moves more than ``max_step_rad`` between rows.

    Args:
        path: (m, 6) waypoints, radians (m >= 1).
        max_step_rad: largest per-joint change between consecutive rows, radians (> 0).
    Returns:
        (M, 6) with every original waypoint kept, M >= m.
    """
    p = np.asarray(path, dtype=float)
    if p.ndim != 2 or p.shape[1] != 6 or p.shape[0] < 1:
        raise ValueError(f"path must have shape (m, 6) with m >= 1, got {p.shape}")
    if not max_step_rad > 0:
        raise ValueError(f"max_step_rad must be positive, got {max_step_rad}")
    if p.shape[0] == 1:
        return p.copy()
    steps = np.maximum(1, np.ceil(np.abs(np.diff(p, axis=0)).max(axis=1) / max_step_rad).astype(int))
    seg = np.repeat(np.arange(len(steps)), steps)
    frac = np.concatenate([np.arange(n) / n for n in steps])
    dense = p[seg] + frac[:, None] * (p[seg + 1] - p[seg])
    return np.vstack([dense, p[-1:]])


def first_invalid_state(states: np.ndarray, is_valid_fn: ValidityFn) -> int:
    """Index of the first of ``states`` (N, 6) that fails ``is_valid_fn``, or -1: one by one, or
    through the function's ``first_invalid(states)`` when it has one (CollisionModel's validity
    functions batch the forward kinematics; the answer is the same)."""
    many = getattr(is_valid_fn, "first_invalid", None)
    if many is not None:
        return int(many(states))
    for k, q in enumerate(states):
        if not is_valid_fn(q):
            return k
    return -1


def path_is_valid(path: np.ndarray, is_valid_fn: ValidityFn, resolution_rad: float = DEFAULT_RESOLUTION_RAD) -> bool:
    """True when every state of the path interpolated at ``resolution_rad`` passes ``is_valid_fn``."""
    return first_invalid_state(interpolate_joint_path(path, resolution_rad), is_valid_fn) < 0


def _snap_to_limits(q: np.ndarray) -> np.ndarray | None:
    """q clipped into the limits when within LIMIT_SNAP_RAD of them, else None when outside."""
    if not within_limits(q, LIMIT_SNAP_RAD):
        return None
    return np.clip(q, JOINT_LOWER, JOINT_UPPER)


def joint_space_information(ob, is_valid_fn: ValidityFn, resolution_rad: float):
    """OMPL's (SpaceInformation, space) for the 6 joints within their limits, states checked by
    ``is_valid_fn`` every ``resolution_rad`` radians (``ob``: the ompl.base module)."""
    space = ob.RealVectorStateSpace(6)
    bounds = ob.RealVectorBounds(6)
    for i in range(6):
        bounds.setLow(i, float(JOINT_LOWER[i]))
        bounds.setHigh(i, float(JOINT_UPPER[i]))
    space.setBounds(bounds)
    si = ob.SpaceInformation(space)
    si.setStateValidityChecker(lambda s: bool(is_valid_fn(np.array([s[0], s[1], s[2], s[3], s[4], s[5]]))))
    si.setStateValidityCheckingResolution(resolution_rad / space.getMaximumExtent())
    return si, space


def _ompl_path(
    start: np.ndarray,
    goal: np.ndarray,
    is_valid_fn: ValidityFn,
    budget: CheckBudget,
    seed: int,
    resolution_rad: float,
    range_rad: float,
) -> tuple[np.ndarray | None, str]:
    """RRTConnect until a solution or ``budget`` is spent (``is_valid_fn`` already counts)."""
    from ompl import base as ob
    from ompl import geometric as og
    from ompl import util as ou

    ou.setLogLevel(ou.LOG_NONE)
    ou.RNG.setSeed(int(seed) + 1)
    si, space = joint_space_information(ob, is_valid_fn, resolution_rad)
    validator = _batched_motion_validator(ob, si, space, is_valid_fn)
    si.setMotionValidator(validator)
    si.setup()
    start_state, goal_state = si.allocState(), si.allocState()
    for i in range(6):
        start_state[i] = float(start[i])
        goal_state[i] = float(goal[i])
    pdef = ob.ProblemDefinition(si)
    pdef.setStartAndGoalStates(start_state, goal_state)
    planner = og.RRTConnect(si)
    planner.setRange(float(range_rad))
    planner.setProblemDefinition(pdef)
    planner.setup()
    status = planner.solve(ob.PlannerTerminationCondition(lambda: budget.exhausted))
    if not pdef.hasExactSolution():
        return None, f"RRTConnect found no path within {budget.limit} collision checks ({status.asString()})"
    path = pdef.getSolutionPath()
    simplifier = og.PathSimplifier(si)
    simplifier.ropeShortcutPath(path)
    simplifier.reduceVertices(path)
    simplifier.collapseCloseVertices(path)
    simplifier.ropeShortcutPath(path)
    states = [path.getState(k) for k in range(path.getStateCount())]
    return np.array([[s[i] for i in range(6)] for s in states]), ""


@functools.cache
def _bisection_order(segments: int) -> np.ndarray:
    """The inner states 1 .. segments - 1 of a motion in the order OMPL's DiscreteMotionValidator
    checks them: a FIFO queue of index ranges, each range's middle first ((a + b) // 2), then its
    two halves."""
    order, queue = [], collections.deque([(1, segments - 1)] if segments >= 2 else [])
    while queue:
        first, last = queue.popleft()
        mid = (first + last) // 2
        order.append(mid)
        if first < mid:
            queue.append((first, mid - 1))
        if last > mid:
            queue.append((mid + 1, last))
    return np.array(order, dtype=float)


def _batched_motion_validator(ob, si, space, is_valid_fn: ValidityFn):
    """OMPL's DiscreteMotionValidator (checkMotion(s1, s2): s2, then the inner states of the
    motion's space.validSegmentCount(s1, s2) segments, interpolated as RealVectorStateSpace does,
    s1 + (s2 - s1) t with t = k / n, in _bisection_order, up to the first invalid one), with the
    inner states handed to first_invalid_state at once: the same states, the same answers, the
    same checks counted, so the same plans; only the forward kinematics and the collision
    prescreen of those states run batched. (numpy's s1 + (s2 - s1) t is OMPL's C++ expression;
    test_motion_planning compares the states with OMPL's own validator's, bit for bit.)"""

    class BatchedMotionValidator(ob.MotionValidator):
        def checkMotion(self, s1, s2, *last_valid):
            if last_valid:
                raise NotImplementedError("checkMotion with a last valid state is not used here")
            end = np.array([s2[0], s2[1], s2[2], s2[3], s2[4], s2[5]])
            if not is_valid_fn(end):
                return False
            segments = space.validSegmentCount(s1, s2)
            if segments < 2:
                return True
            start = np.array([s1[0], s1[1], s1[2], s1[3], s1[4], s1[5]])
            t = _bisection_order(segments) / segments
            states = start + (end - start) * t[:, None]
            return first_invalid_state(states, is_valid_fn) < 0

    return BatchedMotionValidator(si)


def plan_joint_path(
    q_start: np.ndarray,
    q_goal: np.ndarray,
    is_valid_fn: ValidityFn,
    budget: CheckBudget | None = None,
    seed: int = 0,
    resolution_rad: float = DEFAULT_RESOLUTION_RAD,
    try_direct: bool = True,
    range_rad: float = DEFAULT_RANGE_RAD,
    final_resolution_rad: float = DEFAULT_FINAL_RESOLUTION_RAD,
) -> MotionPlan:
    """Collision-free joint path from ``q_start`` to ``q_goal`` (both (6,) radians).

    Args:
        is_valid_fn: q (6,) -> True when collision free.
        budget: collision checks this plan may spend (shared with the caller's other searches;
            a fresh ``CheckBudget(DEFAULT_CHECK_BUDGET)`` when None). The direct segment and the
            final re-check are counted but never cut short; only the RRTConnect search stops.
        seed: OMPL RNG seed (same seed, same inputs -> same path).
        resolution_rad: collision-check spacing along motions while searching, radians.
        try_direct: first check the straight joint-space segment.
        range_rad: RRTConnect's longest extension, radians.
        final_resolution_rad: spacing of the check of the returned path, radians (the finer of
            the two is used).
    Returns:
        MotionPlan; on failure ``success`` is False, ``path`` is (0, 6) and ``reason`` says why.
    """
    t0 = time.perf_counter()
    start, goal = _joint_vector(q_start, "q_start"), _joint_vector(q_goal, "q_goal")
    budget = budget if budget is not None else CheckBudget(DEFAULT_CHECK_BUDGET)
    is_valid_fn = budget.counting(is_valid_fn)

    def fail(reason: str) -> MotionPlan:
        return MotionPlan(False, np.zeros((0, 6)), reason, time.perf_counter() - t0)

    start, goal = _snap_to_limits(start), _snap_to_limits(goal)
    if start is None or goal is None:
        return fail(f"{'start' if start is None else 'goal'} configuration is outside the joint limits")
    if not is_valid_fn(start):
        return fail("start configuration is in collision")
    if not is_valid_fn(goal):
        return fail("goal configuration is in collision")
    fine = min(resolution_rad, final_resolution_rad)
    direct = np.stack([start, goal])
    if (try_direct and path_is_valid(direct, is_valid_fn, resolution_rad)
            and path_is_valid(direct, is_valid_fn, fine)):
        return MotionPlan(True, direct, "direct joint-space segment", time.perf_counter() - t0)
    note = ""
    for search_resolution in dict.fromkeys((resolution_rad, fine)):
        if budget.exhausted:
            return fail(f"planning budget of {budget.limit} collision checks spent{note}")
        path, reason = _ompl_path(start, goal, is_valid_fn, budget, seed, search_resolution, range_rad)
        if path is None:
            return fail(reason + note)
        path[0], path[-1] = start, goal
        if path_is_valid(path, is_valid_fn, fine):
            return MotionPlan(True, path, "RRTConnect" + note, time.perf_counter() - t0)
        note = f" (replanned: the first path failed the {math.degrees(fine):.1f} deg re-check)"
    return fail("RRTConnect path failed the final dense collision re-check")


def _slerp(q0: np.ndarray, q1: np.ndarray, s: float) -> np.ndarray:
    dot = float(np.dot(q0, q1))
    if dot < 0:
        q1, dot = -q1, -dot
    if dot > 0.9995:
        q = q0 + s * (q1 - q0)
        return q / np.linalg.norm(q)
    theta = math.acos(dot)
    return (math.sin((1 - s) * theta) * q0 + math.sin(s * theta) * q1) / math.sin(theta)


def plan_cartesian_line(
    q_start: np.ndarray,
    world_from_tip_start: np.ndarray,
    world_from_tip_end: np.ndarray,
    is_valid_fn: ValidityFn,
    step_m: float = 0.005,
    max_joint_jump_rad: float = 0.3,
    resolution_rad: float = DEFAULT_RESOLUTION_RAD,
    tool_offset_m: float = TOOL_OFFSET_M,
) -> CartesianPath:
    """Follow the straight tip line from start to end, staying on q_start's IK branch.

    Args:
        q_start: (6,) radians at (or near) world_from_tip_start.
        world_from_tip_start, world_from_tip_end: (4, 4) tip poses, world frame.
        is_valid_fn: q (6,) -> True when collision free (checked along every joint segment).
        step_m: spacing of the tip poses along the line, metres.
        max_joint_jump_rad: largest per-joint change allowed between consecutive poses.
    Returns:
        CartesianPath with path (k, 6) (first row q_start), fraction of the line reached, and
        the reason the line stopped early ("" when complete).
    """
    q_prev = _joint_vector(q_start, "q_start")
    a, b = np.asarray(world_from_tip_start, dtype=float), np.asarray(world_from_tip_end, dtype=float)
    if a.shape != (4, 4) or b.shape != (4, 4) or not step_m > 0:
        raise ValueError("tip poses must be (4, 4) transforms and step_m positive")
    length = float(np.linalg.norm(b[:3, 3] - a[:3, 3]))
    n = max(1, math.ceil(length / step_m - 1e-9))
    qa, qb = matrix_to_quaternion(a[:3, :3]), matrix_to_quaternion(b[:3, :3])
    # Every pose of the line at once (quaternion_to_matrix on the stacked quaternions gives each
    # row's matrix bit for bit, as one call per pose did).
    fractions = [k / n for k in range(1, n + 1)]
    poses = np.zeros((n, 4, 4))
    poses[:, 3, 3] = 1.0
    poses[:, :3, :3] = quaternion_to_matrix(np.stack([_slerp(qa, qb, s) for s in fractions]))
    poses[:, :3, 3] = a[:3, 3] + np.array(fractions)[:, None] * (b[:3, 3] - a[:3, 3])
    path = [q_prev]
    reason = ""
    for s, pose in zip(fractions, poses, strict=True):  # the IK chain first, as far as it goes
        sols = inverse_kinematics(pose, tool_offset_m, q_ref=q_prev)
        if len(sols) == 0:
            reason = f"no IK solution at {s * length:.3f} m along the line"
            break
        q = sols[0]
        if np.abs(q - q_prev).max() > max_joint_jump_rad:
            reason = f"joint jump of {np.abs(q - q_prev).max():.2f} rad at {s * length:.3f} m (IK branch change)"
            break
        path.append(q)
        q_prev = q
    blocked = _first_blocked_segment(path, is_valid_fn, resolution_rad)
    if blocked >= 0:  # then the states of its segments, in order: the line stops at the first collision
        path = path[: blocked + 1]
        reason = f"collision at {(blocked + 1) / n * length:.3f} m along the line"
    fraction = (len(path) - 1) / n
    return CartesianPath(np.array(path), float(fraction), reason)


def _first_blocked_segment(path: list[np.ndarray], is_valid_fn: ValidityFn, resolution_rad: float) -> int:
    """Index k of the first segment path[k] -> path[k + 1] with a state (every ``resolution_rad``)
    in collision, or -1; each segment interpolated on its own, as checking them one by one would."""
    if len(path) < 2:
        return -1
    states, ends = _segment_states(np.asarray(path, dtype=float), resolution_rad)
    first = first_invalid_state(states, is_valid_fn)
    if first < 0:
        return -1
    return int(np.searchsorted(ends, first, side="right"))


def _segment_states(path: np.ndarray, resolution_rad: float) -> tuple[np.ndarray, np.ndarray]:
    """interpolate_joint_path(path[k : k + 2], resolution_rad) for every segment k, concatenated
    (each segment keeps both ends, so inner waypoints appear twice), in one pass: the same
    products and sums per state, so the same states bit for bit. Returns (states (M, 6), the
    cumulative state count at the end of each segment)."""
    if not resolution_rad > 0:
        raise ValueError(f"max_step_rad must be positive, got {resolution_rad}")
    start, end = path[:-1], path[1:]
    steps = np.maximum(1, np.ceil(np.abs(end - start).max(axis=1) / resolution_rad).astype(int))
    counts = steps + 1  # the segment's states and its end
    ends = np.cumsum(counts)
    seg = np.repeat(np.arange(len(steps)), counts)
    i = np.arange(ends[-1]) - np.repeat(ends - counts, counts)  # 0 .. steps[k] within segment k
    n = steps[seg]
    frac = i / n
    states = start[seg] + frac[:, None] * (end[seg] - start[seg])
    last = ends - 1
    states[last] = end  # each segment ends exactly at its end waypoint (vstack in interpolate_joint_path)
    return states, ends
