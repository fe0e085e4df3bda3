"""Separating-axis prescreen of body pairs, batched: proves pairs apart without FCL.

Bodies are boxes (half extents h, metres) or cylinders (radius r and half length hh along their
local z; stored as half = (0, 0, hh) with radius r, a box having radius 0), each at a world pose
(rotation R (3, 3), centre c (3,)). Projected onto any non-zero axis n (not normalised), a body
covers the interval n . c +/- rho(n) with

    rho(n) = sum_i half_i |n . R e_i| + radius sqrt(max(0, |n|^2 - (n . R e_z)^2))

(exact for both shapes: a box's support along n, and a cylinder's: its axis' half length plus
the radius of its disc across n). If, for some axis,

    |n . (c_b - c_a)| - rho_a(n) - rho_b(n) > margin_m |n|,

the two bodies are more than ``margin_m`` apart along n, so they do not touch. Two stages:
``overlapping`` tries the world axes (the bodies' world AABBs, half sizes ``world_extents``, as
FCL's broad phase); ``separated``, on the pairs left, the 6 face axes of both bodies and the
centre-to-centre direction, then the 9 cross products of the two frames' axes. For two boxes these
15 axes decide exactly (the separating axis theorem); a cylinder pair may be left undecided
although apart. The test only ever answers "apart" or "not shown apart": a pair shown apart by
margin_m (10 um by default, far above the rounding of either computation) is apart for FCL too,
so a state whose every checked pair is shown apart is collision free, as FCL would find; every
other state goes to FCL.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

# Least gap, metres, for a pair to count as apart (FCL's GJK/MPR tolerances are about 1e-6 m).
SEPARATION_MARGIN_M = 1e-5
# Cross products of nearly parallel axes (|n| below this) are skipped: their test is ill-conditioned.
MIN_AXIS_NORM = 1e-6
_NEXT, _AFTER = [1, 2, 0], [2, 0, 1]  # (u x v)_k = u_next(k) v_after(k) - u_after(k) v_next(k)


def world_extents(rot: np.ndarray, half: np.ndarray, radius: np.ndarray) -> np.ndarray:
    """Half sizes (..., 3) of the world AABB of bodies at rotations rot (..., 3, 3): rho on the
    world axes, sum_i half_i |R_ki| + radius sqrt(1 - R_k2^2) for world axis k."""
    size = np.abs(rot)
    ext = size[..., 0] * half[..., None, 0] + size[..., 1] * half[..., None, 1] + size[..., 2] * half[..., None, 2]
    if np.any(radius):
        ext += radius[..., None] * np.sqrt(np.maximum(1.0 - rot[..., 2] ** 2, 0.0))
    return ext


def overlapping(centre_a: np.ndarray, ext_a: np.ndarray, centre_b: np.ndarray, ext_b: np.ndarray,
                margin_m: float = SEPARATION_MARGIN_M) -> np.ndarray:
    """True where two world AABBs (centres and half sizes (..., 3), broadcast) are not apart by
    more than margin_m on any world axis, i.e. where the world axes do not separate the bodies."""
    gap = np.abs(centre_b - centre_a)
    gap -= ext_a
    gap -= ext_b
    return (gap <= margin_m).all(axis=-1)


def _rho(axes: np.ndarray, rot: np.ndarray, half: np.ndarray, radius: np.ndarray, norm2: np.ndarray) -> np.ndarray:
    """Projection radii (Q, K) of Q bodies on K axes each: axes (Q, K, 3), rot (Q, 3, 3), half (Q, 3),
    radius (Q,), norm2 (Q, K) = |axis|^2."""
    local = axes @ rot  # (Q, K, 3): n . R e_i
    out = (np.abs(local) @ half[:, :, None])[..., 0]
    if radius.any():
        out += radius[:, None] * np.sqrt(np.maximum(norm2 - local[..., 2] ** 2, 0.0))
    return out


def separated(
    rot_a: np.ndarray, centre_a: np.ndarray, half_a: np.ndarray, rad_a: np.ndarray,
    rot_b: np.ndarray, centre_b: np.ndarray, half_b: np.ndarray, rad_b: np.ndarray,
    margin_m: float = SEPARATION_MARGIN_M,
) -> np.ndarray:
    """(P,) True for each pair (a_p, b_p) shown more than margin_m metres apart by one of the 15
    face and cross axes or the centre-to-centre direction (module docstring).

    Args:
        rot_a, rot_b: (P, 3, 3) world rotations; centre_a, centre_b: (P, 3) world centres, metres;
        half_a, half_b: (P, 3) half extents (cylinder: (0, 0, half length)); rad_a, rad_b: (P,)
        cylinder radii (0 for boxes).
    """
    delta = centre_b - centre_a
    cols_a, cols_b = np.swapaxes(rot_a, 1, 2), np.swapaxes(rot_b, 1, 2)  # (P, 3, 3): row i = axis i
    u, v = cols_a[:, :, None, :], cols_b[:, None, :, :]  # axis i of a against axis j of b
    crosses = (u[..., _NEXT] * v[..., _AFTER] - u[..., _AFTER] * v[..., _NEXT]).reshape(-1, 9, 3)
    axes = np.concatenate([cols_a, cols_b, delta[:, None, :], crosses], axis=1)  # (P, 16, 3)
    norm2 = np.einsum("pki,pki->pk", axes, axes)
    gap = np.abs(np.einsum("pki,pi->pk", axes, delta))
    gap -= _rho(axes, rot_a, half_a, rad_a, norm2)
    gap -= _rho(axes, rot_b, half_b, rad_b, norm2)
    norm = np.sqrt(norm2)
    return ((gap > margin_m * norm) & (norm > MIN_AXIS_NORM)).any(axis=1)


@dataclass(frozen=True)
class Shape:
    """A box (half extents (3,), radius 0) or a cylinder (half = (0, 0, half length), radius), metres."""

    half: np.ndarray
    radius: float = 0.0

    @classmethod
    def box(cls, half_extents) -> Shape:
        return cls(np.array(half_extents, dtype=float))

    @classmethod
    def cylinder(cls, radius: float, length: float) -> Shape:
        return cls(np.array([0.0, 0.0, float(length) / 2.0]), float(radius))


@dataclass(frozen=True)
class FixedBody:
    """A body that does not move with the robot: world rotation (3, 3), centre (3,), shape."""

    rot: np.ndarray
    centre: np.ndarray
    shape: Shape


class PairSet:
    """The pairs one state is checked for: every robot body against every fixed body, and the
    robot-robot pairs ``self_pairs`` (indices into ``robot``)."""

    def __init__(self, robot: list[Shape], self_pairs: list[tuple[int, int]], fixed: list[FixedBody]) -> None:
        self.self_a = np.array([a for a, _ in self_pairs], dtype=int)
        self.self_b = np.array([b for _, b in self_pairs], dtype=int)
        self.robot_half = np.array([s.half for s in robot]).reshape(-1, 3)
        self.robot_radius = np.array([s.radius for s in robot], dtype=float)
        self.fixed_rot = np.array([f.rot for f in fixed], dtype=float).reshape(-1, 3, 3)
        self.fixed_centre = np.array([f.centre for f in fixed], dtype=float).reshape(-1, 3)
        self.fixed_half = np.array([f.shape.half for f in fixed], dtype=float).reshape(-1, 3)
        self.fixed_radius = np.array([f.shape.radius for f in fixed], dtype=float)
        extent = world_extents(self.fixed_rot, self.fixed_half, self.fixed_radius)
        # coordinate-major copies for the AABB stage: (3, 1, 1, E)
        self._fixed_centre_t = np.ascontiguousarray(self.fixed_centre.T)[:, None, None, :]
        self._fixed_extent_t = np.ascontiguousarray(extent.T)[:, None, None, :]

    def shown_free(self, rotations: np.ndarray, translations: np.ndarray) -> np.ndarray:
        """(S,) True for the states (robot bodies at world rotations (S, B, 3, 3) and centres
        (S, B, 3)) whose every pair is shown apart (``overlapping`` false, else ``separated``).

        The AABB stage runs coordinate-major ((3, S, B) arrays, the same sums as world_extents
        and overlapping) so that every operation is on whole contiguous arrays."""
        margin = SEPARATION_MARGIN_M
        centre = np.ascontiguousarray(translations.transpose(2, 0, 1))  # (3, S, B)
        size = np.abs(rotations.transpose(2, 3, 0, 1))  # (3 world axes, 3 body axes, S, B)
        half = self.robot_half.T
        ext = size[:, 0] * half[0] + size[:, 1] * half[1] + size[:, 2] * half[2]
        if self.robot_radius.any():  # a carried cylinder: its disc across each world axis
            axis_z = rotations.transpose(2, 0, 1, 3)[..., 2]  # (3, S, B): world components of body z
            ext += self.robot_radius * np.sqrt(np.maximum(1.0 - axis_z**2, 0.0))
        gap = np.abs(centre[..., None] - self._fixed_centre_t)  # (3, S, B, E)
        gap -= ext[..., None]
        gap -= self._fixed_extent_t
        near = (gap[0] <= margin) & (gap[1] <= margin) & (gap[2] <= margin)
        state, body, other = np.nonzero(near)
        a, b = self.self_a, self.self_b
        gap = np.abs(centre[:, :, a] - centre[:, :, b])  # (3, S, P)
        gap -= ext[:, :, a]
        gap -= ext[:, :, b]
        self_state, pair = np.nonzero((gap[0] <= margin) & (gap[1] <= margin) & (gap[2] <= margin))
        free = np.ones(len(translations), dtype=bool)
        if len(state) + len(self_state) == 0:
            return free
        pa, pb = a[pair], b[pair]
        args = [np.concatenate(v) for v in (
            (rotations[state, body], rotations[self_state, pa]),
            (translations[state, body], translations[self_state, pa]),
            (self.robot_half[body], self.robot_half[pa]), (self.robot_radius[body], self.robot_radius[pa]),
            (self.fixed_rot[other], rotations[self_state, pb]),
            (self.fixed_centre[other], translations[self_state, pb]),
            (self.fixed_half[other], self.robot_half[pb]), (self.fixed_radius[other], self.robot_radius[pb]))]
        apart = separated(*args)
        free[np.concatenate([state, self_state])[~apart]] = False
        return free
