"""Shape symmetries of the catalogue's primitives, and the canonical pose the planner plans on.

A rotation S (object frame) is a symmetry when the primitive maps onto itself: world_from_object R
and R S are the same physical pose. A box with half extents e has the signed permutation matrices
with determinant +1 that permute only equal extents (a cube: 24; two equal edges: 8; all different:
4); a cylinder (axis = object z) has every turn about z and the 180-degree flips across it.

Which representative a pose carries is arbitrary (the simulator's, the perception's), but the grasp
database is laid out in the object frame, so candidates, their ids and the tie-breaks between equal
scores follow it. canonical_world_from_object picks one representative per physical pose, so the
planner makes the same choices from a simulated and a perceived pose of the same object:
- cylinder: the axis a points along +d, d = (1, 2, 4) / sqrt(21) (a . d >= 0; d is far from the
  common axes: vertical, and horizontal except at azimuths 153 and 333 degrees), and x is the world z
  projected across the axis (lying or tilted) or, standing (axis within about 11 degrees of
  vertical), the bearing from the robot base projected across it;
- box: the symmetric rotation whose z axis is closest to world z, then whose x axis is closest to
  world x (ties within 1e-6).
"""

from __future__ import annotations

import functools
import itertools

import numpy as np

from od_grasp_planner.object_catalogue import ObjectModel

AXIS_SIGN_REFERENCE = np.array([1.0, 2.0, 4.0]) / np.sqrt(21.0)
_TIE_TOLERANCE = 1e-6


def box_symmetry_rotations(half_extents: np.ndarray, tolerance_m: float = 1e-4) -> np.ndarray:
    """(K, 3, 3) proper rotations mapping a box with ``half_extents`` (metres) onto itself."""
    key = tuple(np.round(np.asarray(half_extents, dtype=float) / tolerance_m).astype(int))
    return _box_symmetries(key, tolerance_m).copy()


@functools.lru_cache(maxsize=64)
def _box_symmetries(key: tuple[int, ...], tolerance_m: float) -> np.ndarray:
    half = np.asarray(key, dtype=float) * tolerance_m
    out = []
    for perm in itertools.permutations(range(3)):
        if np.any(np.abs(half[list(perm)] - half) > tolerance_m):
            continue
        for signs in itertools.product((-1.0, 1.0), repeat=3):
            m = np.zeros((3, 3))
            m[np.arange(3), perm] = signs
            if round(float(np.linalg.det(m))) == 1:
                out.append(m)
    return np.array(out)


def canonical_world_from_object(model: ObjectModel, world_from_object: np.ndarray) -> np.ndarray:
    """(4, 4) world_from_object of the same physical pose, with the canonical rotation (see the
    module docstring); the position is unchanged."""
    t = np.array(world_from_object, dtype=float)
    r = t[:3, :3]
    if model.shape == "cylinder":
        axis = r[:, 2] / np.linalg.norm(r[:, 2])
        if np.dot(axis, AXIS_SIGN_REFERENCE) < 0:
            axis = -axis
        up = np.array([0.0, 0.0, 1.0]) - axis[2] * axis
        if np.linalg.norm(up) < 0.2:  # standing: x away from the robot base
            bearing = np.array([t[0, 3], t[1, 3], 0.0])
            up = bearing - np.dot(bearing, axis) * axis
        x = up / np.linalg.norm(up)
        t[:3, :3] = np.column_stack([x, np.cross(axis, x), axis])
        return t
    t[:3, :3] = canonical_box_rotations(np.asarray(model.half_extents), r)[0]
    return t


def canonical_box_rotations(half_extents: np.ndarray, rotations: np.ndarray) -> np.ndarray:
    """Canonical representatives (P, 3, 3) of world_from_object rotations (P, 3, 3) or (3, 3) of
    a box: the symmetric rotation whose z axis is closest to world z, then whose x axis is
    closest to world x (vectorised; perception dedups its guesses with it too)."""
    rotations = np.asarray(rotations, dtype=float).reshape(-1, 3, 3)
    candidates = rotations[:, None] @ box_symmetry_rotations(half_extents)[None]
    zz, xx = candidates[:, :, 2, 2], candidates[:, :, 0, 0]
    best_z = zz >= zz.max(axis=1, keepdims=True) - _TIE_TOLERANCE
    pick = np.argmax(np.where(best_z, xx, -np.inf), axis=1)
    return candidates[np.arange(len(rotations)), pick]
