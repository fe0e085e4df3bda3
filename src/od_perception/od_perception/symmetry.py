"""Pose error modulo an object's shape symmetry, and a canonical representative of a pose.

A rotation S (object frame) is a symmetry when the primitive maps onto itself: world_from_object R
and R S are the same physical pose. Groups used here:

- cylinder (axis = object z): every rotation about z, and the 180-degree flips about any axis
  perpendicular to z. The rotation error reduces to the angle between the axes, min(t, 180 - t) with
  t = arccos(a_est . a_true).
- box with half extents e: the signed permutation matrices with determinant +1 that permute only
  equal extents (shape_symmetry.box_symmetry_rotations). The error is
  min over S of angle(R_true^T R_est S), angle(R) = arccos((trace R - 1) / 2).

Canonical representative (so grasp generation sees no arbitrary choice): a cylinder's axis points
up (a_z >= 0) and its x axis is the projection of a fixed world reference (world z for an axis
tilted more than 45 degrees from vertical, world x otherwise) onto the plane perpendicular to the
axis; a box takes the symmetric rotation whose z axis is closest to world z, then whose x axis is
closest to world x. Angles in degrees where stated, rotations as 3x3 matrices.
"""

from __future__ import annotations

import numpy as np

from od_grasp_planner.object_catalogue import ObjectModel
from od_grasp_planner.shape_symmetry import box_symmetry_rotations, canonical_box_rotations

__all__ = [
    "box_symmetry_rotations", "canonical_rotation", "canonical_rotations", "canonical_transform",
    "rotation_angle_deg", "rotation_error_modulo_symmetry",
]



def rotation_angle_deg(rotation: np.ndarray) -> np.ndarray:
    """Angle in degrees of rotation matrices (..., 3, 3)."""
    trace = np.trace(np.asarray(rotation), axis1=-2, axis2=-1)
    return np.degrees(np.arccos(np.clip((trace - 1.0) / 2.0, -1.0, 1.0)))


def rotation_error_modulo_symmetry(model: ObjectModel, r_est: np.ndarray, r_true: np.ndarray) -> float:
    """Smallest rotation angle in degrees between two world_from_object rotations of ``model``."""
    r_est = np.asarray(r_est, dtype=float)
    r_true = np.asarray(r_true, dtype=float)
    if r_est.shape != (3, 3) or r_true.shape != (3, 3):
        raise ValueError(f"rotations must be 3x3 matrices, got {r_est.shape} and {r_true.shape}")
    if model.shape == "cylinder":
        c = abs(float(np.dot(r_est[:, 2], r_true[:, 2])))
        return float(np.degrees(np.arccos(min(c, 1.0))))
    syms = box_symmetry_rotations(np.asarray(model.half_extents))
    return float(np.min(rotation_angle_deg(r_true.T @ r_est @ syms)))


def canonical_rotation(model: ObjectModel, rotation: np.ndarray) -> np.ndarray:
    """The canonical representative (3x3) of ``rotation``'s symmetry class for ``model``."""
    return canonical_rotations(model, np.asarray(rotation, dtype=float)[None])[0]


def canonical_rotations(model: ObjectModel, rotations: np.ndarray) -> np.ndarray:
    """Canonical representatives (P, 3, 3) of (P, 3, 3) rotations of ``model`` (vectorised)."""
    rotations = np.asarray(rotations, dtype=float).reshape(-1, 3, 3)
    if model.shape == "cylinder":
        axis = rotations[:, :, 2] / np.linalg.norm(rotations[:, :, 2], axis=1, keepdims=True)
        axis = np.where(axis[:, 2:3] < 0, -axis, axis)
        # World z for an axis tilted more than 45 degrees from vertical, world x otherwise: never
        # parallel to the axis.
        reference = np.where(axis[:, 2:3] < np.sqrt(0.5), [[0.0, 0.0, 1.0]], [[1.0, 0.0, 0.0]])
        x = reference - np.sum(reference * axis, axis=1, keepdims=True) * axis
        x /= np.linalg.norm(x, axis=1, keepdims=True)
        return np.stack([x, np.cross(axis, x), axis], axis=2)
    return canonical_box_rotations(np.asarray(model.half_extents), rotations)


def canonical_transform(model: ObjectModel, world_from_object: np.ndarray) -> np.ndarray:
    """4x4 ``world_from_object`` with its rotation replaced by the canonical representative."""
    out = np.array(world_from_object, dtype=float)
    out[:3, :3] = canonical_rotation(model, out[:3, :3])
    return out
