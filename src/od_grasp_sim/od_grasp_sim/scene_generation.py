"""Random cluttered scenes by dropping objects onto the table, as in Zhao et al. 2021.

Procedure (world frame, metres): shuffle the catalogue's objects with ``rng`` and take N; a fence
of four walls (inner square 0.32 m, 0.30 m tall) stands on the table around the drop zone; each
object in turn is released at rest from z = 0.3 at x = 0.65 + u, y = u' (u, u' uniform whole
centimetres in [-0.12, 0.12]) with yaw a random multiple of 15 degrees; the long box
``dingshuji`` is laid on its side (roll 90 degrees) with probability 13/25. After each drop the
world settles; the fence is then removed and the pile settles again. The result is the settled
ground truth. [ours] Objects leaning on the fence can topple off the table once it is removed
(about a quarter of the scenes here; the authors' settled objects all ended within x 0.52..0.78,
y -0.13..0.14): by default such a scene is rejected and the drop repeated with the same rng
(``DropParams.keep_region``), at most ``max_attempts`` times. Same seed (same rng state) ->
identical poses, because pybullet is deterministic for an identical sequence of calls in a fresh
or cleared world.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from od_grasp_planner.scene_files import TABLE_CENTRE_XY, Scene
from od_grasp_planner.transforms import matrix_to_quaternion, rpy_to_matrix
from od_grasp_sim.bullet_world import BulletWorld


@dataclass(frozen=True)
class DropParams:
    """Parameters of the random drop (metres, radians, seconds)."""

    drop_height_m: float = 0.3
    offset_cm_max: int = 12  # u, u' uniform integers in [-12, 12] cm
    yaw_step_rad: float = np.deg2rad(15.0)
    side_box_name: str = "dingshuji"
    side_probability: float = 13 / 25
    fence_inner_m: float = 0.32
    fence_height_m: float = 0.30
    settle_per_drop_s: float = 1.0
    settle_final_s: float = 2.0
    # Accept a scene only if every object ends inside this region (x range, |y| max) and none is lost.
    keep_region: tuple[float, float, float] | None = (0.5, 0.8, 0.15)
    max_attempts: int = 20


def sample_drop_pose(name: str, rng: np.random.Generator, params: DropParams = DropParams()) -> np.ndarray:
    """One drop pose ``[x, y, z, qx, qy, qz, qw]`` for object ``name`` (three or four rng draws)."""
    u, v = rng.integers(-params.offset_cm_max, params.offset_cm_max + 1, size=2) / 100.0
    yaw = int(rng.integers(0, int(round(2 * np.pi / params.yaw_step_rad)))) * params.yaw_step_rad
    roll = 0.0
    if name == params.side_box_name and rng.random() < params.side_probability:
        roll = np.pi / 2
    q = matrix_to_quaternion(rpy_to_matrix(roll, 0.0, yaw))
    return np.array([TABLE_CENTRE_XY[0] + u, TABLE_CENTRE_XY[1] + v, params.drop_height_m, *q])


def generate_scene(
    world: BulletWorld, n_objects: int, rng: np.random.Generator, params: DropParams = DropParams()
) -> Scene:
    """Drop ``n_objects`` random catalogue objects into ``world`` and return the settled scene.

    The world's previous objects are removed; the robot (if any) is left where it is (at home it
    is clear of the drop zone).

    Args:
        world: the world to drop into (its objects are replaced).
        n_objects: 1 .. number of catalogue objects.
        rng: the random generator (advanced by this call).
        params: drop parameters.
    Returns:
        Settled ground-truth poses of the objects on the table region (with ``keep_region``, all
        ``n_objects`` inside it unless ``max_attempts`` ran out: then the last attempt).
    Raises:
        ValueError: ``n_objects`` out of range.
    """
    names = list(world.catalogue.names)
    if not 1 <= n_objects <= len(names):
        raise ValueError(f"n_objects must be between 1 and {len(names)}, got {n_objects}")
    scene = Scene()
    for _ in range(max(1, params.max_attempts)):
        scene = _drop_once(world, names, n_objects, rng, params)
        if params.keep_region is None or _inside(scene, n_objects, params.keep_region):
            return scene
    return scene


def _inside(scene: Scene, n_objects: int, region: tuple[float, float, float]) -> bool:
    if len(scene.objects) != n_objects:
        return False
    xyz = np.array([o.pose[:3] for o in scene.objects])
    return bool(np.all((xyz[:, 0] >= region[0]) & (xyz[:, 0] <= region[1]) & (np.abs(xyz[:, 1]) <= region[2])))


def _drop_once(
    world: BulletWorld, names: list[str], n_objects: int, rng: np.random.Generator, params: DropParams
) -> Scene:
    world.clear_objects()
    order = rng.permutation(len(names))[:n_objects]
    world.add_fence(params.fence_inner_m, params.fence_height_m)
    try:
        for index in order:
            name = names[int(index)]
            world.add_object(name, sample_drop_pose(name, rng, params))
            world.settle(params.settle_per_drop_s)
    finally:
        world.remove_fence()
    world.settle(params.settle_final_s)
    return world.object_poses()


def generate_scenes(
    world: BulletWorld, n_objects: int, count: int, rng: np.random.Generator, params: DropParams = DropParams()
) -> list[Scene]:
    """``count`` scenes in sequence from one rng (scene k depends on the rng state after scene k-1)."""
    if count < 1:
        raise ValueError(f"count must be at least 1, got {count}")
    return [generate_scene(world, n_objects, rng, params) for _ in range(count)]
