"""BulletWorld: one pybullet client holding the floor, the table, the robot and catalogue objects.

World frame = robot base frame (x forward, z up), metres, seconds, kilograms. The table is a
static box TABLE_SIZE_XY x 0.02 m centred at TABLE_CENTRE_XY with its top at z = TABLE_TOP_Z,
standing on the floor (z = 0). Objects are primitive rigid bodies (catalogue mass and friction;
rolling and spinning friction 0.001 on objects and table, which keeps the published scenes still:
Bullet's default zero rolling friction lets lying cylinders roll away). The floor is transparent
unless ``gui`` (a camera sees background beyond the table). Each world owns its own
``p.connect(p.DIRECT)`` client; every pybullet call passes that client id.
"""

from __future__ import annotations

import contextlib
import logging
from dataclasses import dataclass

import numpy as np
import pybullet as p

from od_grasp_planner.object_catalogue import Catalogue, ObjectModel
from od_grasp_planner.scene_files import TABLE_CENTRE_XY, TABLE_SIZE_XY, TABLE_TOP_Z, Scene, SceneObject, is_on_table
from od_grasp_planner.transforms import quaternion_to_matrix
from od_grasp_sim.robot_model import RobotModel

logger = logging.getLogger(__name__)

TABLE_THICKNESS_M = 0.02
ROLLING_FRICTION = 0.001
SPINNING_FRICTION = 0.001
GRAVITY_M_S2 = 9.81
ON_TABLE_MIN_Z = TABLE_TOP_Z - 0.01  # an object whose lowest point is below this is not on the table
_COLOURS = [
    (0.8, 0.2, 0.2, 1),
    (0.2, 0.6, 0.2, 1),
    (0.2, 0.3, 0.8, 1),
    (0.8, 0.7, 0.1, 1),
    (0.6, 0.2, 0.7, 1),
    (0.1, 0.7, 0.7, 1),
]


@dataclass(frozen=True)
class SettleResult:
    """Outcome of ``BulletWorld.settle``: whether every object came to rest, and the time it took (s)."""

    settled: bool
    elapsed_s: float


class BulletWorld:
    """A headless (or GUI) pybullet world with table, robot and objects.

    Args:
        catalogue: the known objects (``load_catalogue()``).
        gui: open the pybullet GUI instead of DIRECT (needs a display).
        time_step: physics step, seconds.
        seed: seeds this world's ``rng`` (``np.random.Generator``) for anything random inside it.
        with_robot: load the robot (scene generation alone does not need it).
        solver_iterations: constraint solver iterations per step.
    """

    def __init__(
        self,
        catalogue: Catalogue,
        gui: bool = False,
        time_step: float = 1.0 / 240.0,
        seed: int = 0,
        with_robot: bool = True,
        solver_iterations: int = 100,
    ):
        if not time_step > 0:
            raise ValueError(f"time_step must be positive seconds, got {time_step}")
        self.catalogue = catalogue
        self.time_step = float(time_step)
        self.rng = np.random.default_rng(seed)
        self.client = p.connect(p.GUI if gui else p.DIRECT)
        if self.client < 0:
            raise RuntimeError("pybullet could not connect a physics client")
        p.setGravity(0, 0, -GRAVITY_M_S2, physicsClientId=self.client)
        p.setPhysicsEngineParameter(
            fixedTimeStep=self.time_step, numSolverIterations=solver_iterations, physicsClientId=self.client
        )
        # The floor is transparent (alpha 0) without a GUI: rendering it tripled the depth camera's time, and
        # beyond the table the camera then sees background (no points), which perception ignores anyway.
        self.floor_id = self._static_box((0, 0, -0.05), (5.0, 5.0, 0.05), (0.9, 0.9, 0.9, 1.0 if gui else 0.0))
        table_half = (TABLE_SIZE_XY[0] / 2, TABLE_SIZE_XY[1] / 2, TABLE_THICKNESS_M / 2)
        table_centre = (TABLE_CENTRE_XY[0], TABLE_CENTRE_XY[1], TABLE_TOP_Z - TABLE_THICKNESS_M / 2)
        self.table_id = self._static_box(table_centre, table_half, (0.55, 0.4, 0.25, 1))
        self.robot = RobotModel(self.client) if with_robot else None
        self.sim_time_s = 0.0
        self._objects: dict[str, int] = {}
        self._fence: list[int] = []

    # --- construction ------------------------------------------------------------------------
    def _static_box(self, centre, half_extents, rgba) -> int:
        col = p.createCollisionShape(p.GEOM_BOX, halfExtents=half_extents, physicsClientId=self.client)
        vis = p.createVisualShape(p.GEOM_BOX, halfExtents=half_extents, rgbaColor=rgba, physicsClientId=self.client)
        body = p.createMultiBody(0, col, vis, basePosition=centre, physicsClientId=self.client)
        p.changeDynamics(
            body,
            -1,
            lateralFriction=1.0,
            rollingFriction=ROLLING_FRICTION,
            spinningFriction=SPINNING_FRICTION,
            physicsClientId=self.client,
        )
        return body

    def add_object(self, name: str, pose: np.ndarray) -> int:
        """Create catalogue object ``name`` at world pose ``[x, y, z, qx, qy, qz, qw]``; returns its body id.

        Raises:
            ValueError: unknown name, an object of that name already present, or a malformed pose.
        """
        if name not in self.catalogue:
            raise ValueError(f"unknown object {name!r}; known objects: {', '.join(self.catalogue.names)}")
        if name in self._objects:
            raise ValueError(f"object {name!r} is already in the world")
        pose = np.asarray(pose, dtype=float)
        if pose.shape != (7,) or not np.all(np.isfinite(pose)):
            raise ValueError(f"pose must be 7 finite numbers [x, y, z, qx, qy, qz, qw], got shape {pose.shape}")
        model = self.catalogue.get(name)
        col, vis = self._shapes(model)
        body = p.createMultiBody(
            model.mass, col, vis, basePosition=pose[:3], baseOrientation=pose[3:] / np.linalg.norm(pose[3:]),
            physicsClientId=self.client,
        )
        p.changeDynamics(
            body,
            -1,
            lateralFriction=model.friction,
            rollingFriction=ROLLING_FRICTION,
            spinningFriction=SPINNING_FRICTION,
            physicsClientId=self.client,
        )
        self._objects[name] = body
        return body

    def _shapes(self, model: ObjectModel) -> tuple[int, int]:
        rgba = _COLOURS[(model.id - 1) % len(_COLOURS)]
        if model.shape == "cylinder":
            col = p.createCollisionShape(
                p.GEOM_CYLINDER, radius=model.radius, height=model.height, physicsClientId=self.client
            )
            vis = p.createVisualShape(
                p.GEOM_CYLINDER, radius=model.radius, length=model.height, rgbaColor=rgba, physicsClientId=self.client
            )
        else:
            col = p.createCollisionShape(p.GEOM_BOX, halfExtents=model.half_extents, physicsClientId=self.client)
            vis = p.createVisualShape(
                p.GEOM_BOX, halfExtents=model.half_extents, rgbaColor=rgba, physicsClientId=self.client
            )
        return col, vis

    def remove_object(self, name: str) -> None:
        """Delete object ``name`` from the world (KeyError if absent)."""
        if name not in self._objects:
            raise KeyError(f"object {name!r} is not in the world ({', '.join(self._objects) or 'empty'})")
        p.removeBody(self._objects.pop(name), physicsClientId=self.client)

    def clear_objects(self) -> None:
        """Delete every object."""
        for name in list(self._objects):
            self.remove_object(name)

    def load_scene(self, scene: Scene) -> None:
        """Replace all objects by the scene's objects at their recorded poses (no settling)."""
        self.clear_objects()
        for obj in scene.objects:
            self.add_object(obj.name, obj.pose)

    def add_fence(self, inner_size_m: float = 0.32, height_m: float = 0.30, thickness_m: float = 0.01) -> None:
        """Four static walls around the drop zone (inner square ``inner_size_m``, standing on the table)."""
        self.remove_fence()
        cx, cy = TABLE_CENTRE_XY
        half_in = inner_size_m / 2
        z = TABLE_TOP_Z + height_m / 2
        off = half_in + thickness_m / 2
        long_half = half_in + thickness_m
        for dx, dy, hx, hy in ((off, 0, thickness_m / 2, long_half), (-off, 0, thickness_m / 2, long_half),
                               (0, off, long_half, thickness_m / 2), (0, -off, long_half, thickness_m / 2)):
            self._fence.append(self._static_box((cx + dx, cy + dy, z), (hx, hy, height_m / 2), (0.7, 0.7, 0.7, 0.3)))

    def remove_fence(self) -> None:
        """Delete the fence walls, if any."""
        for body in self._fence:
            p.removeBody(body, physicsClientId=self.client)
        self._fence = []

    # --- queries -----------------------------------------------------------------------------
    @property
    def object_names(self) -> list[str]:
        """Names of the objects present, in insertion order."""
        return list(self._objects)

    def object_body(self, name: str) -> int:
        """pybullet body id of object ``name`` (KeyError if absent)."""
        if name not in self._objects:
            raise KeyError(f"object {name!r} is not in the world ({', '.join(self._objects) or 'empty'})")
        return self._objects[name]

    def object_pose(self, name: str) -> np.ndarray:
        """World pose ``[x, y, z, qx, qy, qz, qw]`` of object ``name``."""
        pos, orn = p.getBasePositionAndOrientation(self.object_body(name), physicsClientId=self.client)
        return np.array([*pos, *orn], dtype=float)

    def object_poses(self, on_table_only: bool = True) -> Scene:
        """Ground-truth Scene of the objects present, in insertion order.

        With ``on_table_only`` (default) an object counts when ``is_on_table(pose)`` holds and its
        lowest point is not below the table top (so an object on the floor next to the table is
        left out, as the published scene files leave out parked objects).
        """
        objects = [SceneObject(n, self.object_pose(n)) for n in self._objects]
        if not on_table_only:
            return Scene(objects)
        return Scene([o for o in objects if is_on_table(o.pose) and self._lowest_z(o.name) > ON_TABLE_MIN_Z])

    def _lowest_z(self, name: str) -> float:
        """World z of the object's lowest point (exact for boxes and cylinders), metres."""
        pose, model = self.object_pose(name), self.catalogue.get(name)
        r = quaternion_to_matrix(pose[3:])
        if model.shape == "cylinder":
            az = abs(r[2, 2])
            return float(pose[2] - model.height / 2 * az - model.radius * np.sqrt(max(0.0, 1 - az * az)))
        return float(pose[2] - np.abs(r[2, :]) @ np.asarray(model.half_extents))

    def max_object_speed(self) -> tuple[float, float]:
        """Largest linear (m/s) and angular (rad/s) speed over all objects (0, 0 when there are none)."""
        lin, ang = 0.0, 0.0
        for body in self._objects.values():
            v, w = p.getBaseVelocity(body, physicsClientId=self.client)
            lin, ang = max(lin, float(np.linalg.norm(v))), max(ang, float(np.linalg.norm(w)))
        return lin, ang

    # --- time --------------------------------------------------------------------------------
    def step(self, n: int = 1) -> None:
        """Advance the physics by ``n`` steps of ``time_step`` seconds."""
        for _ in range(int(n)):
            p.stepSimulation(physicsClientId=self.client)
        self.sim_time_s += n * self.time_step

    def settle(
        self, max_s: float = 2.0, linear_tol_m_s: float = 0.005, angular_tol_rad_s: float = 0.05, min_s: float = 0.05
    ) -> SettleResult:
        """Step until every object is slower than the tolerances for ``min_s`` seconds, at most ``max_s`` seconds."""
        still_needed = max(1, int(round(min_s / self.time_step)))
        still, steps, max_steps = 0, 0, int(round(max_s / self.time_step))
        while steps < max_steps:
            self.step()
            steps += 1
            lin, ang = self.max_object_speed()
            still = still + 1 if (lin < linear_tol_m_s and ang < angular_tol_rad_s) else 0
            if still >= still_needed:
                return SettleResult(True, steps * self.time_step)
        return SettleResult(False, steps * self.time_step)

    # --- robot -------------------------------------------------------------------------------
    def _require_robot(self) -> RobotModel:
        if self.robot is None:
            raise ValueError("this BulletWorld was created with with_robot=False")
        return self.robot

    def set_joint_positions(self, q: np.ndarray) -> None:
        """Teleport the arm to joint angles ``q`` (6,) radians and hold them."""
        self._require_robot().reset_joints(q)

    def joint_positions(self) -> np.ndarray:
        """(6,) arm joint angles, radians."""
        return self._require_robot().joint_positions()

    def close(self) -> None:
        """Disconnect the pybullet client (idempotent)."""
        if self.client >= 0:
            with contextlib.suppress(p.error):
                p.disconnect(physicsClientId=self.client)
            self.client = -1

    def __enter__(self) -> BulletWorld:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def __del__(self) -> None:
        with contextlib.suppress(Exception):
            self.close()
