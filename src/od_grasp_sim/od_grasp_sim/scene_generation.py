"""Random cluttered scenes by dropping objects onto the table, as in Zhao et al. 2021.

Procedure (world frame, metres): shuffle the catalogue's objects with ``rng`` and take N; a fence
of four walls (inner square 0.32 m, 0.30 m tall) stands on the table around the drop zone; each
object in turn is released at rest from z = 0.3 at x = 0.65 + u, y = u' (u, u' uniform whole
centimetres in [-0.12, 0.12]) with yaw a random multiple of 15 degrees; the long box
``dingshuji`` is laid on its side (roll 90 degrees) with probability 13/25. After each drop the
world settles; the fence is then removed and the pile settles again. The result is the settled
ground truth. Same seed (same rng state) -> identical poses, because pybullet is deterministic for
an identical sequence of calls in a fresh or cleared world.

Two generators (``GENERATORS``, ``od-scenes generate --generator``, ``od-bench --generator``):

- ``zhao2021`` (default): while dropping, objects and table have lateral friction
  ``drop_friction`` = 30 (the authors' Gazebo objects had mu = 1000: what lands on another object
  stays there instead of sliding off); before the fence is removed the catalogue friction (1.0) is
  restored, so the final settle keeps only piles that stand with the friction the benchmark runs
  with. A scene is accepted when every object ends within x 0.5..0.78, |y| <= 0.14 (the published
  sets: 900 objects within x 0.52..0.779, |y| <= 0.14). 30 is calibrated on the authors' published
  3- and 4-object scenes (scene_statistics.py, ``od-scenes compare``): 1.0 gives 3-5 % stacked
  objects against their 13-18 %; 1000 gives 24 % at N = 4 (both without the rest check below).
  Documented distribution (seeded samples of 50 scenes, N = 3 / 4, with the 20 s rest check from
  the poses alone; the published sets in brackets; ``od-scenes compare``): stacked 4 / 10 %
  [13 / 18 %], centre above 0.16 m 4 / 8 % [11 / 13.5 %], tilted 0.7 / 1.5 % [0.7 / 1.5 %],
  cylinders lying 5 / 4 % [9 / 13 %: ours stay upright more often]. With the rest check in the
  world of the drop (fourth shift): stacked 6 / 12 %. Before any rest check the drops stacked
  12 / 18.5 %: about half of our
  stacks at N = 3 topple untouched at the catalogue friction, while all 100 published scenes
  stand the same check. Drop frictions of 100 and 1000 give the same 6 / 13-14.5 % at rest (10 s
  check), so the authors' piles are more stable than ours for a reason friction does not explain.
- ``catalogue-friction`` (before 2026-12-16): the catalogue friction throughout, accepted within
  x 0.5..0.8, |y| <= 0.15: fewer stacks (3 / 5 %), more lying cylinders (12 / 18 %).

[ours] Objects outside the catalogue (issue 18): ``unknown_objects`` = K > 0 adds K of the test
primitives UNKNOWN_TEST_OBJECTS (boxes and cylinders of sizes and masses the catalogue does not
have, each closable by the 0-140 mm gripper) to the N catalogue objects: K drawn without
replacement after the N, then the N + K dropped in an rng-shuffled order, each as above. Their
names are primitive names (object_catalogue: ``unknown-t1-box-45x45x100mm-80g``), so a scene file
carries their shape, size and mass in the name field and stays in the published 8-field format.
K = 0 draws nothing more: every scene is the one drawn before.

[ours] Objects leaning on the fence can topple off the table once it is removed: a scene with an
object outside the accepted region (``DropParams.keep_region``) or lost is rejected and the drop
repeated with the same rng, at most ``max_attempts`` times.

[ours] Only piles at rest are accepted (``zhao2021``, since 2026-12-16, fourth shift). The settle
stops once every object has been slower than 5 mm/s and 0.05 rad/s for 0.05 s, and a pile can be
that slow for a moment and then topple: of the first 20 drops per N = 3..6, 17 of 80 lost an object
(a can tipping over, a cube sliding off a box) within 10 s with nobody touching them, between
0.25 and 6.5 s after the settle. The benchmark counted those as falls caused by the robot. After
the final settle the pile is therefore left alone for ``rest_check_s`` (20 s) more; when any object
moves more than ``rest_move_m`` (5 mm) or turns more than ``rest_turn_rad`` (3 degrees) from its
settled pose, the drop is rejected and repeated as above. Measured on those 80 drops, the motion
is bimodal: the piles kept moved at most 2.1 mm and 1.3 degrees; the rejected ones moved 22-263
mm or left the table. Why 20 s: with a 10 s check, 7 of the 13 objects OD let fall in the 200
tables of ``make bench`` fell with nobody touching the table, 6 of them 0.75-7 s after the check
(a can on a can whose contact points wander until one carries the load); with 20 s those 6 piles
are redrawn and 1 of the 7 (a fall 31.5 s after the check) remains. ``None`` turns the check off
(``catalogue-friction`` keeps the drops it made before).

[ours] The check starts from the settled poses alone (fifth shift, 2026-12-16): the objects are
loaded again at those poses, with none of the contact points Bullet carried through the drop, and
so is the accepted world. A pile that stands in the world it was dropped in can fall when it is
built again from its poses: 8 of the first 20 drops per N = 3..6 did (0 / 3 / 2 / 3), the object
sliding 14-24 cm or off the table within 10 s. A scene is its poses: od-bench records them, a
scene file holds nothing else, and the fall predictor builds its private copy from them. Piles
that stood only on their contact history were marginal: 3 of the 6 objects OD's picks toppled in
the full ``make bench`` of the fourth shift (random-4-10, 6-2, 6-23) fell with nobody touching
them in a copy of the robot's world built from the poses, and in random-6-2 the predictor's own
copy lost them too, so it called that fall "anyway" and did not reject the pick. Returned: the
settled poses, where the check and the accepted world start.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pybullet as p

from od_grasp_planner.scene_files import TABLE_CENTRE_XY, Scene
from od_grasp_planner.transforms import matrix_to_quaternion, rpy_to_matrix
from od_grasp_sim.bullet_world import BulletWorld


@dataclass(frozen=True)
class DropParams:
    """Parameters of the random drop (metres, radians, seconds; friction coefficients unitless)."""

    drop_height_m: float = 0.3
    offset_cm_max: int = 12  # u, u' uniform integers in [-12, 12] cm
    yaw_step_rad: float = np.deg2rad(15.0)
    side_box_name: str = "dingshuji"
    side_probability: float = 13 / 25
    fence_inner_m: float = 0.32
    fence_height_m: float = 0.30
    settle_per_drop_s: float = 1.0
    settle_final_s: float = 2.0
    # Lateral friction of objects and table while dropping (None: the catalogue's throughout).
    drop_friction: float | None = 30.0
    # Accept a scene only if every object ends inside this region (x range, |y| max) and none is lost.
    keep_region: tuple[float, float, float] | None = (0.5, 0.78, 0.14)
    max_attempts: int = 20
    # Accept a pile only if left alone this long it moves at most rest_move_m / rest_turn_rad (None: no check).
    rest_check_s: float | None = 20.0
    rest_move_m: float = 0.005
    rest_turn_rad: float = np.deg2rad(3.0)

    def __post_init__(self) -> None:
        if self.drop_friction is not None and not self.drop_friction > 0:
            raise ValueError(f"drop_friction must be positive or None, got {self.drop_friction!r}")
        if self.rest_check_s is not None and not self.rest_check_s > 0:
            raise ValueError(f"rest_check_s must be positive seconds or None, got {self.rest_check_s!r}")


# Test objects outside the catalogue (primitive names: edges or diameter x height in mm, mass in g).
UNKNOWN_TEST_OBJECTS = (
    "unknown-t1-box-45x45x100mm-80g",  # a tall narrow box
    "unknown-t2-box-90x50x35mm-120g",  # a flat box
    "unknown-t3-box-75x75x75mm-200g",  # a cube larger than mofang
    "unknown-t4-cylinder-50x60mm-60g",  # a short can
    "unknown-t5-cylinder-80x110mm-250g",  # a wide can
    "unknown-t6-cylinder-40x170mm-120g",  # a tall thin can
)

DEFAULT_GENERATOR = "zhao2021"
GENERATORS = {
    "zhao2021": DropParams(),
    "catalogue-friction": DropParams(drop_friction=None, keep_region=(0.5, 0.8, 0.15), rest_check_s=None),
}


def drop_params_for(generator: str) -> DropParams:
    """The DropParams of a named generator (GENERATORS); ValueError naming the known ones."""
    try:
        return GENERATORS[generator]
    except KeyError:
        raise ValueError(f"unknown scene generator {generator!r}; known: {', '.join(GENERATORS)}") from None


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
    world: BulletWorld, n_objects: int, rng: np.random.Generator, params: DropParams = DropParams(),
    unknown_objects: int = 0,
) -> Scene:
    """Drop ``n_objects`` random catalogue objects (and ``unknown_objects`` test primitives from
    UNKNOWN_TEST_OBJECTS) into ``world`` and return the settled scene.

    The world's previous objects are removed; the robot (if any) is left where it is (at home it
    is clear of the drop zone).

    Args:
        world: the world to drop into (its objects are replaced).
        n_objects: 0 .. number of catalogue objects (at least 1 object in all).
        rng: the random generator (advanced by this call).
        params: drop parameters.
        unknown_objects: 0 .. len(UNKNOWN_TEST_OBJECTS) objects outside the catalogue.
    Returns:
        Settled ground-truth poses of the objects on the table region (with ``keep_region``, all
        ``n_objects`` inside it, and with ``rest_check_s`` at rest when built again from these
        poses, as the world is then left, unless ``max_attempts`` ran out: then the last attempt).
    Raises:
        ValueError: ``n_objects`` or ``unknown_objects`` out of range.
    """
    names = list(world.catalogue.names)
    if not 0 <= n_objects <= len(names) or not 0 <= unknown_objects <= len(UNKNOWN_TEST_OBJECTS) \
            or n_objects + unknown_objects < 1:
        raise ValueError(f"n_objects must be between 1 and {len(names)} (0 with unknown objects) and "
                         f"unknown_objects between 0 and {len(UNKNOWN_TEST_OBJECTS)}, got {n_objects}, "
                         f"{unknown_objects}")
    scene = Scene()
    for _ in range(max(1, params.max_attempts)):
        scene = _drop_once(world, names, n_objects, rng, params, unknown_objects)
        if params.keep_region is not None and not _inside(scene, n_objects + unknown_objects, params.keep_region):
            continue
        if params.rest_check_s is None:
            return scene
        # The check starts from the poses alone, with fresh contacts, as a scene file, od-bench's
        # recorded initial_scene and the fall predictor's private copy all start; and the accepted
        # world starts there again.
        world.load_scene(scene)
        if _left_alone(world, scene, params) is not None:
            world.load_scene(scene)
            return scene
    return scene


def _left_alone(world: BulletWorld, settled: Scene, params: DropParams, chunk_s: float = 0.25) -> Scene | None:
    """Step ``world`` for ``params.rest_check_s`` seconds in chunks of ``chunk_s``; the poses at the
    end, or None as soon as an object of ``settled`` moved more than ``rest_move_m`` metres (position)
    or turned more than ``rest_turn_rad`` radians (relative rotation angle 2 acos |<q0, q>|), or vanished."""
    q0 = np.array([o.pose[3:] for o in settled.objects])
    p0 = np.array([o.pose[:3] for o in settled.objects])
    steps_per_chunk = max(1, int(round(chunk_s / world.time_step)))
    chunks = max(1, int(np.ceil(params.rest_check_s / (steps_per_chunk * world.time_step))))
    now = settled
    for _ in range(chunks):
        world.step(steps_per_chunk)
        now = world.object_poses()
        if now.names != settled.names:
            return None
        poses = np.array([o.pose for o in now.objects])
        moved = np.linalg.norm(poses[:, :3] - p0, axis=1)
        turned = 2.0 * np.arccos(np.clip(np.abs(np.sum(poses[:, 3:] * q0, axis=1)), 0.0, 1.0))
        if np.any(moved > params.rest_move_m) or np.any(turned > params.rest_turn_rad):
            return None
    return now


def _inside(scene: Scene, n_objects: int, region: tuple[float, float, float]) -> bool:
    if len(scene.objects) != n_objects:
        return False
    xyz = np.array([o.pose[:3] for o in scene.objects])
    return bool(np.all((xyz[:, 0] >= region[0]) & (xyz[:, 0] <= region[1]) & (np.abs(xyz[:, 1]) <= region[2])))


def _drop_once(
    world: BulletWorld, names: list[str], n_objects: int, rng: np.random.Generator, params: DropParams,
    unknown_objects: int = 0,
) -> Scene:
    world.clear_objects()
    drops = [names[int(index)] for index in rng.permutation(len(names))[:n_objects]]
    if unknown_objects > 0:  # no draws at all without them: the catalogue-only scenes are unchanged
        drops += [UNKNOWN_TEST_OBJECTS[int(k)] for k in rng.permutation(len(UNKNOWN_TEST_OBJECTS))[:unknown_objects]]
        drops = [drops[int(k)] for k in rng.permutation(len(drops))]
    world.add_fence(params.fence_inner_m, params.fence_height_m)
    table_friction = _friction(world, world.table_id)
    try:
        for name in drops:
            world.add_object(name, sample_drop_pose(name, rng, params))
            if params.drop_friction is not None:
                for body in (world.table_id, *(world.object_body(n) for n in world.object_names)):
                    _set_friction(world, body, params.drop_friction)
            world.settle(params.settle_per_drop_s)
    finally:
        # The pile settles once more with the frictions the benchmark runs with.
        _set_friction(world, world.table_id, table_friction)
        for n in world.object_names:
            _set_friction(world, world.object_body(n), world.catalogue.get(n).friction)
        world.remove_fence()
    world.settle(params.settle_final_s)
    return world.object_poses()


def _friction(world: BulletWorld, body: int) -> float:
    return float(p.getDynamicsInfo(body, -1, physicsClientId=world.client)[1])


def _set_friction(world: BulletWorld, body: int, lateral: float) -> None:
    p.changeDynamics(body, -1, lateralFriction=float(lateral), physicsClientId=world.client)
