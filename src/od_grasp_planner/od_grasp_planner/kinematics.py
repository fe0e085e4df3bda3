"""ABB IRB 120 forward and closed-form inverse kinematics (all solutions within the joint limits).

Forward kinematics (robot_description): world_from_link_0 = I (base_link) and, for joint i,
    world_from_link_i = world_from_link_{i-1} @ Trans(JOINT_ORIGINS[i]) @ Rot(JOINT_AXES[i], q_i);
the flange is link 6's frame and the tip is the flange moved ``tool_offset_m`` along its x axis.

Inverse kinematics (spherical wrist, metres and radians): joints 4, 5, 6 turn about x, y, x and all
pass through joint 5's origin, the wrist centre c = p_flange - 0.072 * x_flange. With a2 = 0.27 (joint 2
to joint 3) and b = (0.302, 0.07) (joint 3 to the wrist centre, in link 3's x-z plane):
    q1 = atan2(c_y, c_x) or q1 + pi;   u = horizontal reach along link 1's x, w = c_z - 0.29;
    cos(beta + q3) = (u^2 + w^2 - a2^2 - |b|^2) / (2 a2 |b|),   beta = atan2(0.302, 0.07);
    q2 = atan2(u, w) - atan2(|b| sin(beta + q3), a2 + |b| cos(beta + q3))   (Ry adds to the angle from z);
    R_36 = Ry(q2 + q3)^T Rz(q1)^T R_flange = Rx(q4) Ry(q5) Rx(q6):
        q5 = +/- acos(R_36[0, 0]), q4 = atan2(R_36[1, 0], -R_36[2, 0]), q6 = atan2(R_36[0, 1], R_36[0, 2])
        (signs flipped with sin q5 < 0; at sin q5 = 0 only q4 + q6 is defined and q4 is taken from q_ref).
Up to 2 (shoulder) x 2 (elbow) x 2 (wrist) = 8 solutions; joint 6 (+/- 6.98 rad) also admits
q6 +/- 2 pi, either the one closest to q_ref or all of them.
"""

from __future__ import annotations

import math

import numpy as np

from od_grasp_planner.robot_description import (
    HOME_JOINTS,
    JOINT_AXES,
    JOINT_LOWER,
    JOINT_ORIGINS,
    JOINT_UPPER,
    TOOL_OFFSET_M,
)

LIMIT_TOLERANCE_RAD = 1e-9
_AXIS_INDEX = tuple(int(np.argmax(a)) for a in JOINT_AXES)  # 2, 1, 1, 0, 1, 0 (all positive unit axes)
_SHOULDER_Z = float(JOINT_ORIGINS[1][2])
_UPPER_ARM = float(JOINT_ORIGINS[2][2])
_FOREARM_X = float(JOINT_ORIGINS[4][0])
_FOREARM_Z = float(JOINT_ORIGINS[3][2])
_WRIST_TO_FLANGE = float(JOINT_ORIGINS[5][0])
_FOREARM_LEN = math.hypot(_FOREARM_X, _FOREARM_Z)
_FOREARM_ANGLE = math.atan2(_FOREARM_X, _FOREARM_Z)
_LOW = (JOINT_LOWER - LIMIT_TOLERANCE_RAD).tolist()
_HIGH = (JOINT_UPPER + LIMIT_TOLERANCE_RAD).tolist()


def _as_joint_batch(q: np.ndarray) -> np.ndarray:
    q = np.asarray(q, dtype=float)
    if q.ndim not in (1, 2) or q.shape[-1] != 6 or not np.all(np.isfinite(q)):
        raise ValueError(f"joint values must be finite with shape (6,) or (N, 6), got shape {q.shape}")
    return q.reshape(-1, 6)


_ORIGINS_LIST = JOINT_ORIGINS.tolist()
_OTHER_AXES = ((1, 2), (2, 0), (0, 1))  # R @ Rot_axis(t): col_i <- c col_i + s col_j, col_j <- c col_j - s col_i


def link_transforms(q: np.ndarray) -> np.ndarray:
    """(7, 4, 4) world_from_link for base_link .. link_6 at joint angles ``q`` (6,), radians.

    Composed column-wise on Python floats for one configuration (several times faster than
    small-array numpy on this hot path); link_transforms_many does the same for many.
    """
    values = np.asarray(q, dtype=float).tolist()
    if len(values) != 6 or not all(isinstance(v, float) and math.isfinite(v) for v in values):
        raise ValueError(f"joint values must be 6 finite numbers, got {q!r}")
    cols = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]
    pos = [0.0, 0.0, 0.0]
    flat = [1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0]
    for k, angle in enumerate(values):
        o0, o1, o2 = _ORIGINS_LIST[k]
        a, b, d = cols
        pos = [pos[0] + a[0] * o0 + b[0] * o1 + d[0] * o2, pos[1] + a[1] * o0 + b[1] * o1 + d[1] * o2,
               pos[2] + a[2] * o0 + b[2] * o1 + d[2] * o2]
        c, s = math.cos(angle), math.sin(angle)
        i, j = _OTHER_AXES[_AXIS_INDEX[k]]
        ci, cj = cols[i], cols[j]
        cols[i] = [c * ci[0] + s * cj[0], c * ci[1] + s * cj[1], c * ci[2] + s * cj[2]]
        cols[j] = [c * cj[0] - s * ci[0], c * cj[1] - s * ci[1], c * cj[2] - s * ci[2]]
        a, b, d = cols
        flat += [a[0], b[0], d[0], pos[0], a[1], b[1], d[1], pos[1], a[2], b[2], d[2], pos[2], 0.0, 0.0, 0.0, 1.0]
    return np.array(flat).reshape(7, 4, 4)


def link_transforms_many(q: np.ndarray) -> np.ndarray:
    """world_from_link for base_link .. link_6 at many configurations.

    The same float operations, in the same order, as link_transforms on each row (cosines and
    sines from ``math``), so row k equals ``link_transforms(q[k])`` bit for bit: a batched
    collision check of a path decides exactly as checking its states one by one.

    Args:
        q: (N, 6) joint angles, radians.
    Returns:
        (N, 7, 4, 4) homogeneous transforms, metres, world (= robot base) frame.
    """
    qs = _as_joint_batch(q)
    n = qs.shape[0]
    angles = qs.T.ravel().tolist()  # joint-major: every array below is (3, n) or (n,), contiguous
    cos = np.array(list(map(math.cos, angles))).reshape(6, n)
    sin = np.array(list(map(math.sin, angles))).reshape(6, n)
    cols = [np.zeros((3, n)) for _ in range(3)]  # cols[c][r]: rotation entry (r, c) of every state
    for c in range(3):
        cols[c][c] = 1.0
    pos = np.zeros((3, n))
    out = np.zeros((7, 4, 4, n))
    out[:, 3, 3] = 1.0
    out[0, 0, 0] = out[0, 1, 1] = out[0, 2, 2] = 1.0
    for k in range(6):
        o0, o1, o2 = _ORIGINS_LIST[k]
        pos = pos + cols[0] * o0 + cols[1] * o1 + cols[2] * o2
        c, s = cos[k], sin[k]
        i, j = _OTHER_AXES[_AXIS_INDEX[k]]
        ci, cj = cols[i], cols[j]
        cols = list(cols)
        cols[i] = c * ci + s * cj
        cols[j] = c * cj - s * ci
        for col in range(3):
            out[k + 1, :3, col] = cols[col]
        out[k + 1, :3, 3] = pos
    return np.ascontiguousarray(out.transpose(3, 0, 1, 2))


def flange_from_tip(tool_offset_m: float = TOOL_OFFSET_M) -> np.ndarray:
    """(4, 4) pure translation of ``tool_offset_m`` metres along the flange x axis."""
    t = np.eye(4)
    t[0, 3] = float(tool_offset_m)
    return t


def forward_kinematics_many(q: np.ndarray, tool_offset_m: float = TOOL_OFFSET_M) -> np.ndarray:
    """(N, 4, 4) world_from_tip for (N, 6) joint angles (radians); tip = flange + offset along flange x."""
    flange = link_transforms_many(q)[:, 6]
    tip = flange.copy()
    tip[:, :3, 3] += tool_offset_m * flange[:, :3, 0]
    return tip


def forward_kinematics(q: np.ndarray, tool_offset_m: float = TOOL_OFFSET_M) -> np.ndarray:
    """world_from_tip (4, 4) for joint angles ``q`` (6,) or (N, 4, 4) for (N, 6)."""
    q = np.asarray(q, dtype=float)
    if q.ndim == 1:
        tip = link_transforms(q)[6]
        tip[:3, 3] += tool_offset_m * tip[:3, 0]
        return tip
    return forward_kinematics_many(q, tool_offset_m)


def within_limits(q: np.ndarray, tolerance: float = LIMIT_TOLERANCE_RAD) -> np.ndarray:
    """Boolean (N,) (or scalar for (6,)): every joint within [JOINT_LOWER, JOINT_UPPER] +/- tolerance."""
    q = np.asarray(q, dtype=float)
    ok = np.all((q >= JOINT_LOWER - tolerance) & (q <= JOINT_UPPER + tolerance), axis=-1)
    return ok


def _dot(u: tuple[float, float, float], v: tuple[float, float, float]) -> float:
    return u[0] * v[0] + u[1] * v[1] + u[2] * v[2]


def _wrap(angle: float) -> float:
    return (angle + math.pi) % (2.0 * math.pi) - math.pi


def _arm_solutions(c: tuple[float, float, float], q_ref: np.ndarray) -> list[tuple[float, float, float]]:
    """(q1, q2, q3) placing the wrist centre at ``c`` (3,): up to 4 (shoulder x elbow)."""
    radial = math.hypot(c[0], c[1])
    base = math.atan2(c[1], c[0]) if radial > 1e-12 else float(q_ref[0])
    w = c[2] - _SHOULDER_Z
    sols = []
    for q1, u in ((base, radial), (_wrap(base + math.pi), -radial)):
        k = (u * u + w * w - _UPPER_ARM**2 - _FOREARM_LEN**2) / (2.0 * _UPPER_ARM * _FOREARM_LEN)
        if abs(k) > 1.0 + 1e-12:
            continue
        elbow = math.acos(max(-1.0, min(1.0, k)))
        for phi in (elbow, -elbow) if elbow > 1e-12 else (elbow,):
            q3 = _wrap(phi - _FOREARM_ANGLE)
            gamma = math.atan2(_FOREARM_LEN * math.sin(phi), _UPPER_ARM + _FOREARM_LEN * math.cos(phi))
            sols.append((q1, _wrap(math.atan2(u, w) - gamma), q3))
    return sols


def _wrist_solutions(
    m00: float, m10: float, m20: float, m01: float, m02: float, m11: float, m21: float, q4_ref: float
) -> list[tuple[float, float, float]]:
    """(q4, q5, q6) with Rx(q4) Ry(q5) Rx(q6) = M (entries m_rc): two, or one at the singularity."""
    q5 = math.acos(max(-1.0, min(1.0, m00)))
    if math.sin(q5) < 1e-9:
        # q5 = 0: only q4 + q6 matters (q5 = pi is outside the joint limits).
        return [(q4_ref, 0.0, _wrap(math.atan2(m21, m11) - q4_ref))]
    return [
        (math.atan2(m10, -m20), q5, math.atan2(m01, m02)),
        (math.atan2(-m10, m20), -q5, math.atan2(-m01, -m02)),
    ]


def inverse_kinematics(
    world_from_tip: np.ndarray,
    tool_offset_m: float = TOOL_OFFSET_M,
    q_ref: np.ndarray | None = None,
    all_joint6_turns: bool = False,
) -> np.ndarray:
    """All joint solutions placing the tip at ``world_from_tip``, within the joint limits.

    Args:
        world_from_tip: (4, 4) tip pose, metres, world frame (rotation must be orthonormal).
        tool_offset_m: tip offset along the flange x axis, metres.
        q_ref: (6,) reference configuration (radians) for sorting and for the free joint at the
            wrist singularity; default HOME_JOINTS.
        all_joint6_turns: also return every q6 +/- 2 pi variant within the joint-6 limits
            (default: only the variant closest to q_ref[5]).
    Returns:
        (k, 6) radians, k = 0 (unreachable) .. 8 (or more with all_joint6_turns), sorted by
        Euclidean joint distance to q_ref.
    Raises:
        ValueError: a pose that is not a finite (4, 4) rigid transform.
    """
    t = np.asarray(world_from_tip, dtype=float)
    if t.shape != (4, 4) or not np.all(np.isfinite(t)):
        raise ValueError(f"world_from_tip must be a finite (4, 4) transform, got shape {t.shape}")
    (r00, r01, r02, px), (r10, r11, r12, py), (r20, r21, r22, pz) = t[:3].tolist()
    x_axis, y_axis, z_axis = (r00, r10, r20), (r01, r11, r21), (r02, r12, r22)
    axes = (x_axis, y_axis, z_axis)
    gram = [_dot(u, v) for u in axes for v in axes]
    handed = (r10 * r21 - r20 * r11) * r02 + (r20 * r01 - r00 * r21) * r12 + (r00 * r11 - r10 * r01) * r22
    if max(abs(g - e) for g, e in zip(gram, (1, 0, 0, 0, 1, 0, 0, 0, 1), strict=True)) > 1e-6 or handed < 0:
        raise ValueError("world_from_tip rotation is not a proper rotation matrix")
    ref = HOME_JOINTS if q_ref is None else np.asarray(q_ref, dtype=float).reshape(6)
    back = tool_offset_m + _WRIST_TO_FLANGE
    centre = (px - back * r00, py - back * r10, pz - back * r20)
    ref4, ref6 = float(ref[3]), float(ref[5])
    solutions = []
    for q1, q2, q3 in _arm_solutions(centre, ref):
        if not all(_LOW[k] <= v <= _HIGH[k] for k, v in enumerate((q1, q2, q3))):
            continue
        c1, s1, c23, s23 = math.cos(q1), math.sin(q1), math.cos(q2 + q3), math.sin(q2 + q3)
        # Columns of world_from_link3's rotation; M = R03^T R, entry (i, j) = col_i(R03) . col_j(R).
        a0, a1, a2 = (c1 * c23, s1 * c23, -s23), (-s1, c1, 0.0), (c1 * s23, s1 * s23, c23)
        m = [[_dot(a, col) for col in axes] for a in (a0, a1, a2)]
        for q4, q5, q6 in _wrist_solutions(m[0][0], m[1][0], m[2][0], m[0][1], m[0][2], m[1][1], m[2][1], ref4):
            if not (_LOW[3] <= q4 <= _HIGH[3] and _LOW[4] <= q5 <= _HIGH[4]):
                continue
            turns = [v for v in (q6 + k * 2.0 * math.pi for k in (-2, -1, 0, 1, 2)) if _LOW[5] <= v <= _HIGH[5]]
            if not all_joint6_turns and turns:
                turns = [min(turns, key=lambda v: abs(v - ref6))]
            solutions.extend((q1, q2, q3, q4, q5, v) for v in turns)
    if not solutions:
        return np.zeros((0, 6))
    sols = np.clip(np.array(solutions), JOINT_LOWER, JOINT_UPPER)
    order = np.argsort(np.linalg.norm(sols - ref, axis=1), kind="stable")
    return sols[order]
