"""Support relations between scene objects: which ones rest on or lean against which. [ours]

The obstruction matrix of Zhao et al. 2021 sees stacking and leaning only through the rays cast
from the supporting object's grasps; when the support has many grasps away from the contact, its
row mean stays small and the order may take the support first (in our random drops, a can leaning
on another fell in about half of the fallen-object cases). This module makes the relation explicit:

- object j *needs support* when it could not stay as it is on the table alone:
  its lowest point is more than ``raised_m`` above the table top (stacked), or it is tilted: no
  stable resting orientation within ``tilt_rad`` (a cylinder's axis neither vertical nor
  horizontal; no box edge vertical);
- j *is supported by* i when j needs support, the distance between their primitives is at most
  ``contact_m``, and, if j is raised, i's centre is lower than j's (what lies on a stacked object
  does not hold it up; a leaning object standing on the table may lean on anything it touches).

``support_matrix`` returns S (n, n) with S[i][j] = 1 when j is supported by i, so that grasping i
first would take j's support away. The pipeline orders on max(M, S) (OD only; the baseline GR has
no obstruction reasoning). Units: metres, radians.
"""

from __future__ import annotations

from dataclasses import dataclass

import fcl
import numpy as np

from od_grasp_planner.collision_model import model_geometry
from od_grasp_planner.object_catalogue import Catalogue, ObjectModel
from od_grasp_planner.scene_files import TABLE_TOP_Z, Scene


@dataclass(frozen=True)
class SupportParams:
    """Thresholds (metres, radians)."""

    raised_m: float = 0.005
    tilt_rad: float = np.deg2rad(10.0)
    contact_m: float = 0.005
    table_top_z_m: float = TABLE_TOP_Z


def lowest_point_z(model: ObjectModel, world_from_object: np.ndarray) -> float:
    """World z of the primitive's lowest point, metres.

    Box: c_z - sum_k h_k |R[2, k]|; cylinder with unit axis m: c_z - (H/2)|m_z| - r sqrt(1 - m_z^2).
    """
    r = world_from_object[:3, :3]
    cz = float(world_from_object[2, 3])
    if model.shape == "cylinder":
        mz = abs(float(r[2, 2]))
        return cz - 0.5 * model.height * mz - model.radius * float(np.sqrt(max(0.0, 1.0 - mz * mz)))
    return cz - float(np.abs(r[2, :]) @ np.asarray(model.half_extents))


def is_tilted(model: ObjectModel, world_from_object: np.ndarray, tilt_rad: float) -> bool:
    """True when the object has no stable resting orientation within ``tilt_rad``."""
    up = np.abs(world_from_object[2, :3])  # |cos| of each object axis with the world vertical
    vertical = np.cos(tilt_rad)
    if model.shape == "cylinder":
        return not (up[2] >= vertical or up[2] <= np.sin(tilt_rad))
    return not bool(np.any(up >= vertical))


def needs_support(model: ObjectModel, world_from_object: np.ndarray, params: SupportParams | None = None) -> bool:
    """True when the object is stacked (raised above the table) or tilted (see the module docstring)."""
    params = params or SupportParams()
    raised = lowest_point_z(model, world_from_object) - params.table_top_z_m > params.raised_m
    return raised or is_tilted(model, world_from_object, params.tilt_rad)


def _collision_object(model: ObjectModel, world_from_object: np.ndarray) -> fcl.CollisionObject:
    t = fcl.Transform(world_from_object[:3, :3], world_from_object[:3, 3])
    return fcl.CollisionObject(model_geometry(model), t)


def support_matrix(scene: Scene, catalogue: Catalogue, params: SupportParams | None = None) -> np.ndarray:
    """S (n, n), scene order: S[i][j] = 1.0 when object j is supported by object i, else 0.

    Raises:
        KeyError: a scene object missing from the catalogue.
    """
    params = params or SupportParams()
    n = len(scene.objects)
    s = np.zeros((n, n))
    models = [catalogue.get(o.name) for o in scene.objects]
    poses = [o.world_from_object for o in scene.objects]
    needy = [j for j in range(n) if needs_support(models[j], poses[j], params)]
    if not needy:
        return s
    objects = [_collision_object(m, t) for m, t in zip(models, poses, strict=True)]
    for j in needy:
        raised = lowest_point_z(models[j], poses[j]) - params.table_top_z_m > params.raised_m
        for i in range(n):
            if i == j or (raised and poses[i][2, 3] >= poses[j][2, 3]):
                continue
            result = fcl.DistanceResult()
            distance = fcl.distance(objects[i], objects[j], fcl.DistanceRequest(), result)
            if distance <= params.contact_m:
                s[i, j] = 1.0
    return s
