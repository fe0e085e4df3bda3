"""Small typed records passed between the planning stages.

Frames: world = robot base frame. A grasp pose is the gripper tip frame (x approach, y finger
closing direction) with the fingers around the object; the pre-grasp stands
``approach_distance_m`` back along x. Units: metres, radians, seconds.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from od_grasp_planner.robot_description import APPROACH_DISTANCE_M


@dataclass(frozen=True)
class GraspCandidate:
    """One world-frame grasp hypothesis for one scene object.

    Attributes:
        object_name: the scene object it grasps.
        grasp_id: index of the grasp in that object's grasp database.
        world_from_grasp: (4, 4) tip frame at the grasp.
        opening_m: finger opening before closing (distance between pads), metres.
        roll_rad: roll about the approach axis, as sampled in the database.
        quality: the database's stability metric in [0, 1].
        score: relative pose score S(P) (see candidates.py).
        obstruction: total obstruction T(P) = sum over obstacles of OD(P, j) (see obstruction_analysis.py).
        approach_distance_m: straight approach length from the pre-grasp.
    """

    object_name: str
    grasp_id: int
    world_from_grasp: np.ndarray
    opening_m: float
    roll_rad: float = 0.0
    quality: float = 1.0
    score: float = 0.0
    obstruction: float = 0.0
    approach_distance_m: float = APPROACH_DISTANCE_M

    @property
    def approach(self) -> np.ndarray:
        """(3,) unit approach direction in the world frame."""
        return self.world_from_grasp[:3, 0]

    @property
    def world_from_pregrasp(self) -> np.ndarray:
        """(4, 4) tip frame at the pre-grasp: the grasp moved back along the approach."""
        t = self.world_from_grasp.copy()
        t[:3, 3] -= self.approach_distance_m * self.approach
        return t
