"""python-fcl collision model of the IRB 120, the simplified 2F-140 gripper, the table and the scene.

Bodies (metres, world = robot base frame):
- robot links: one box per link from LINK_BOXES, fixed in that link's frame
  (world_from_box = world_from_link(q) @ link_from_box, see kinematics.link_transforms);
- gripper: palm and two finger boxes from gripper_boxes(opening_m), fixed in the tip frame, which sits
  at flange_from_tip(TOOL_OFFSET_M) in link 6's frame;
- an optional attached object (carried), fixed in link 6's frame at the moment of attach();
- table: box TABLE_SIZE_M centred at TABLE_CENTRE_M (top at z = 0.02; the planner's table is the
  authors' 0.50 x 0.50 m, larger than the physical 0.40 x 0.40 m top);
- scene objects as fcl.Cylinder / fcl.Box from the catalogue at their poses; unknown obstacles as boxes.

Joint-space transits (transit_validity_fn) also keep a clearance (5 mm) from the scene objects the
robot is not already that close to at the transit's ends (grown primitives in a second manager).

Checked pairs: every robot body against every environment body not ignored, and self-collision only
where it can happen within the joint limits (SELF_COLLISION_GROUPS): forearm, wrist, gripper and the
attached object against base_link and link 1; gripper and attached object against links 2 and 3.
Neighbouring links overlap by construction, and the remaining arm-arm pairs (e.g. upper arm vs
forearm at joint-3 extremes) only meet through the boxes' corners - the IRB 120's joint limits keep
the real links apart - so they are not checked; nor is the gripper against link 4 (the wrist
housing is round, its bounding box's corners would forbid a third of the wrist range). A body
touching another counts as a collision (zero padding on the fast path); an attached object is never
checked against the gripper holding it.

Batched checks (first_invalid, validity functions' first_invalid) first run collision_prescreen
on the same pairs: a state it shows free (every pair apart by more than 10 um) is free for FCL
too and is answered without FCL; every other state is checked by FCL as a single check would be,
so a batched check decides exactly as checking the states one by one.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from dataclasses import dataclass, field

import fcl
import numpy as np

from od_grasp_planner.collision_prescreen import FixedBody, PairSet, Shape
from od_grasp_planner.kinematics import flange_from_tip, link_transforms, link_transforms_many
from od_grasp_planner.object_catalogue import Catalogue, ObjectModel
from od_grasp_planner.robot_description import LINK_BOXES, LINK_NAMES, MAX_OPENING_M, TOOL_OFFSET_M, gripper_boxes
from od_grasp_planner.scene_files import Scene

TABLE_CENTRE_M = (0.65, 0.0, 0.01)
TABLE_SIZE_M = (0.50, 0.50, 0.02)
TABLE_NAME = "table"
# The floor the robot stands on: a slab whose top is 1 mm below the base (base_link starts at z = 0).
FLOOR_CENTRE_M = (0.0, 0.0, -0.051)
FLOOR_SIZE_M = (4.0, 4.0, 0.10)
FLOOR_NAME = "floor"
STATIC_NAMES = (TABLE_NAME, FLOOR_NAME)
# Paths at least this long are checked with one batched forward kinematics (link_transforms_many
# costs about 70 us + 2.5 us a state against 11 us a state one by one).
BATCH_MIN_STATES = 8
# States prescreened at once (collision_prescreen) along a batched path: the first chunk; each
# next one as long as all before it (a path usually ends at its first collision).
PRESCREEN_CHUNK = 16
# Answers remembered per environment (see CollisionModel._known); cleared beyond this many.
KNOWN_STATES_MAX = 200_000
GRIPPER_BODY_NAMES = ("palm", "finger_left", "finger_right")
ATTACHED = "attached"  # group name standing for the carried object, if any
ATTACHED_PREFIX = "attached:"
# Margin kept from scene objects on joint-space transits (transit_validity_fn), metres.
DEFAULT_TRANSIT_CLEARANCE_M = 0.005
# Self-collision groups (a x b products of bodies that can meet within the joint limits).
SELF_COLLISION_GROUPS = (
    (("link_4", "link_5", "link_6", *GRIPPER_BODY_NAMES, ATTACHED), ("base_link", "link_1")),
    ((*GRIPPER_BODY_NAMES, ATTACHED), ("link_2", "link_3")),
)


@dataclass(frozen=True)
class CollisionReport:
    """Result of a full check: ``pairs`` lists (robot body, other body) names in contact."""

    collides: bool
    pairs: list[tuple[str, str]] = field(default_factory=list)


@dataclass
class _Body:
    name: str
    link: int  # index into link_transforms (0 = base_link .. 6 = link_6)
    link_from_body: np.ndarray  # (4, 4)
    obj: fcl.CollisionObject
    shape: Shape  # the same primitive for collision_prescreen


def _box_object(half_extents: np.ndarray) -> fcl.CollisionObject:
    h = 2.0 * np.asarray(half_extents, dtype=float)
    return fcl.CollisionObject(fcl.Box(*h.tolist()), fcl.Transform())


def model_shape(model: ObjectModel, padding_m: float = 0.0) -> Shape:
    """model_geometry's primitive as collision_prescreen takes it."""
    if model.shape == "cylinder":
        return Shape.cylinder(model.radius + padding_m, model.height + 2.0 * padding_m)
    return Shape.box(np.asarray(model.half_extents, dtype=float) + padding_m)


def model_geometry(model: ObjectModel, padding_m: float = 0.0) -> fcl.CollisionGeometry:
    """The object's primitive, grown by ``padding_m`` on every side."""
    if model.shape == "cylinder":
        return fcl.Cylinder(model.radius + padding_m, model.height + 2.0 * padding_m)
    return fcl.Box(*(2.0 * (np.asarray(model.half_extents) + padding_m)).tolist())


def _translation(offset: np.ndarray) -> np.ndarray:
    t = np.eye(4)
    t[:3, 3] = offset
    return t


def _manager(objects: list[fcl.CollisionObject]) -> fcl.DynamicAABBTreeCollisionManager:
    m = fcl.DynamicAABBTreeCollisionManager()
    if objects:
        m.registerObjects(objects)
    m.setup()
    return m


class CollisionModel:
    """Robot + gripper + table + scene objects, checked with python-fcl.

    Usage: ``model = CollisionModel(catalogue); model.set_scene(scene); model.is_valid(q, opening_m)``.
    """

    def __init__(
        self, catalogue: Catalogue, tool_offset_m: float = TOOL_OFFSET_M, object_padding_m: float = 0.0,
        transit_clearance_m: float = DEFAULT_TRANSIT_CLEARANCE_M,
    ):
        """``object_padding_m``: scene objects (and unknown boxes) are grown by this much on every
        side; a margin for poses known only to a few millimetres (perceived). 0 with ground truth,
        as the authors' planner (no padding).
        ``transit_clearance_m``: the extra margin that transit_validity_fn keeps (see there).
        Both are fixed when the model is built (0..0.05 m; ValueError otherwise).

        Raises:
            ValueError: a margin that is not a finite number within 0..0.05 m.
        """
        for what, value in (("object_padding_m", object_padding_m), ("transit_clearance_m", transit_clearance_m)):
            if not (np.isfinite(value) and 0.0 <= value <= 0.05):
                raise ValueError(f"{what} must be within 0..0.05 m, got {value}")
        self._catalogue = catalogue
        self._object_padding_m = float(object_padding_m)
        self._transit_clearance_m = float(transit_clearance_m)
        self._flange_from_tip = flange_from_tip(tool_offset_m)
        self._bodies: list[_Body] = []
        for index, name in enumerate(LINK_NAMES):
            lo, hi = (np.asarray(v, dtype=float) for v in LINK_BOXES[name])
            half = (hi - lo) / 2.0
            self._bodies.append(_Body(name, index, _translation((hi + lo) / 2.0), _box_object(half), Shape.box(half)))
        for name, (centre, half) in zip(GRIPPER_BODY_NAMES, gripper_boxes(MAX_OPENING_M), strict=True):
            link_from_box = self._flange_from_tip @ _translation(centre)
            self._bodies.append(_Body(name, 6, link_from_box, _box_object(half), Shape.box(half)))
        self._opening_m = MAX_OPENING_M
        self._attached: _Body | None = None
        table = fcl.CollisionObject(fcl.Box(*TABLE_SIZE_M), fcl.Transform(np.eye(3), np.asarray(TABLE_CENTRE_M)))
        floor = fcl.CollisionObject(fcl.Box(*FLOOR_SIZE_M), fcl.Transform(np.eye(3), np.asarray(FLOOR_CENTRE_M)))
        self._env: dict[str, fcl.CollisionObject] = {TABLE_NAME: table, FLOOR_NAME: floor}
        self._clear_env: dict[str, fcl.CollisionObject] = {}  # scene objects grown by the transit clearance
        # The same bodies for collision_prescreen.
        self._env_shapes: dict[str, FixedBody] = {
            name: FixedBody(np.eye(3), np.array(centre, dtype=float), Shape.box(np.divide(size, 2.0)))
            for name, centre, size in ((TABLE_NAME, TABLE_CENTRE_M, TABLE_SIZE_M),
                                       (FLOOR_NAME, FLOOR_CENTRE_M, FLOOR_SIZE_M))
        }
        self._clear_shapes: dict[str, FixedBody] = {}
        self._scene = Scene()
        self._rebuild_managers()

    # ----------------------------------------------------------------- scene and attachment
    def set_scene(self, scene: Scene) -> None:
        """Replace the environment objects (table and floor stay). Unknown catalogue names raise KeyError."""
        env = {name: self._env[name] for name in STATIC_NAMES}
        env_shapes = {name: self._env_shapes[name] for name in STATIC_NAMES}
        clear_env, clear_shapes = {}, {}
        grown = self.object_padding_m + self.transit_clearance_m
        for target, shapes, pad in ((env, env_shapes, self.object_padding_m), (clear_env, clear_shapes, grown)):
            for obj in scene.objects:
                t = obj.world_from_object
                model = self._catalogue.get(obj.name)
                target[obj.name] = fcl.CollisionObject(model_geometry(model, pad), fcl.Transform(t[:3, :3], t[:3, 3]))
                shapes[obj.name] = FixedBody(t[:3, :3].copy(), t[:3, 3].copy(), model_shape(model, pad))
            for k, (centre, half) in enumerate(scene.unknown):
                target[f"unknown_{k}"] = fcl.CollisionObject(
                    fcl.Box(*(2.0 * (np.asarray(half, dtype=float) + pad)).tolist()),
                    fcl.Transform(np.eye(3), np.asarray(centre)),
                )
                shapes[f"unknown_{k}"] = FixedBody(np.eye(3), np.array(centre, dtype=float),
                                                   Shape.box(np.asarray(half, dtype=float) + pad))
        self._env, self._env_shapes = env, env_shapes
        self._clear_env, self._clear_shapes = clear_env, clear_shapes
        self._scene = scene
        self._attached = None
        self._rebuild_managers()

    @property
    def object_padding_m(self) -> float:
        """Growth of every scene object and unknown box, metres (fixed at construction)."""
        return self._object_padding_m

    @property
    def transit_clearance_m(self) -> float:
        """Margin kept from scene objects on joint-space transits, metres (fixed at construction)."""
        return self._transit_clearance_m

    @property
    def catalogue(self) -> Catalogue:
        return self._catalogue

    @property
    def scene(self) -> Scene:
        return self._scene

    @property
    def environment_names(self) -> list[str]:
        return list(self._env)

    @property
    def attached_name(self) -> str | None:
        return None if self._attached is None else self._attached.name[len(ATTACHED_PREFIX) :]

    def attach(self, object_name: str, q: np.ndarray) -> None:
        """Carry scene object ``object_name`` rigidly with link 6 from configuration ``q`` on.

        The object leaves the environment and joins the robot bodies (checked against the
        environment and base_link .. link_3, never against the gripper holding it).
        """
        model = self._catalogue.get(object_name)
        world_from_object = self._scene.get(object_name).world_from_object
        link6_from_object = np.linalg.inv(link_transforms(q)[6]) @ world_from_object
        obj = fcl.CollisionObject(model_geometry(model), fcl.Transform())
        self._attached = _Body(ATTACHED_PREFIX + object_name, 6, link6_from_object, obj, model_shape(model))
        self._rebuild_managers()

    def detach(self) -> None:
        """Drop the attached object (it is not put back into the environment)."""
        self._attached = None
        self._rebuild_managers()

    def _group_name(self, body: _Body) -> str:
        return ATTACHED if body is self._attached else body.name

    def _self_collision_pairs(self) -> list[tuple[_Body, _Body]]:
        bodies = self._robot_bodies()
        return [
            (a, b)
            for ga, gb in SELF_COLLISION_GROUPS
            for a in bodies
            if self._group_name(a) in ga
            for b in bodies
            if b.name in gb
        ]

    def _robot_bodies(self) -> list[_Body]:
        return self._bodies + ([self._attached] if self._attached is not None else [])

    def _rebuild_managers(self) -> None:
        bodies = self._robot_bodies()
        self._robot_manager = _manager([b.obj for b in bodies])
        self._self_managers = [
            (
                _manager([b.obj for b in bodies if self._group_name(b) in ga]),
                _manager([b.obj for b in bodies if b.name in gb]),
            )
            for ga, gb in SELF_COLLISION_GROUPS
        ]
        self._env_managers: dict[tuple[bool, frozenset[str]], fcl.DynamicAABBTreeCollisionManager] = {}
        # collision_prescreen's view: id(environment manager) -> its bodies; the managers' ids of a
        # check -> its PairSet.
        self._manager_bodies: dict[int, list[FixedBody]] = {}
        self._pair_sets: dict[tuple[int, ...], PairSet] = {}
        index = {id(b): k for k, b in enumerate(bodies)}
        self._self_pair_index = [(index[id(a)], index[id(b)]) for a, b in self._self_collision_pairs()]
        self._link_index = np.array([b.link for b in bodies])
        self._link_from_body = np.stack([b.link_from_body for b in bodies])
        self._opening_m = MAX_OPENING_M  # the bodies' finger boxes were built fully open
        # base_link never moves: place it once, update the others on every check.
        self._moving = [(k, b.obj, fcl.Transform()) for k, b in enumerate(bodies) if b.link != 0]
        # The answer of every state checked since the environment or the robot's bodies last
        # changed, by (environment managers, opening, q's bytes): a check is a pure function of
        # them, and paths revisit states (a segment's ends, its states at both check spacings,
        # the start of every trial), so a state seen before costs a dictionary look-up.
        self._known: dict[tuple, bool] = {}
        self._near_known: dict[tuple, tuple[str, ...]] = {}  # objects_near's answers, the same way
        self._data = fcl.CollisionData()  # reused while no collision is found (then it is fresh)
        base = bodies[0]
        base.obj.setRotation(base.link_from_body[:3, :3].copy())
        base.obj.setTranslation(base.link_from_body[:3, 3].copy())

    def _env_manager(self, ignore: Iterable[str], grown: bool = False) -> fcl.DynamicAABBTreeCollisionManager:
        """Manager of the environment bodies not in ``ignore`` (nor carried); ``grown``: the scene
        objects grown by the transit clearance instead (no table or floor)."""
        names = frozenset(ignore)
        if self.attached_name is not None:
            names = names | {self.attached_name}
        manager = self._env_managers.get((grown, names))
        if manager is None:
            env, shapes = (self._clear_env, self._clear_shapes) if grown else (self._env, self._env_shapes)
            kept = [n for n in env if n not in names]
            manager = _manager([env[n] for n in kept])
            self._env_managers[(grown, names)] = manager
            self._manager_bodies[id(manager)] = [shapes[n] for n in kept]
        return manager

    def _set_opening(self, opening_m: float) -> None:
        opening_m = min(max(float(opening_m), 0.0), MAX_OPENING_M)
        if opening_m == self._opening_m:
            return
        for k, (centre, _half) in enumerate(gripper_boxes(opening_m)):
            self._link_from_body[len(LINK_NAMES) + k] = self._flange_from_tip @ _translation(centre)
        self._opening_m = opening_m

    # ----------------------------------------------------------------- checks
    def _place(self, q: np.ndarray, opening_m: float) -> np.ndarray:
        """Move every robot body to configuration ``q``; returns (B, 4, 4) world_from_body."""
        self._set_opening(opening_m)
        world_from_body = link_transforms(q)[self._link_index] @ self._link_from_body
        self._set_poses(world_from_body[:, :3, :3].copy(), world_from_body[:, :3, 3].copy())
        return world_from_body

    def _set_poses(self, rotations: np.ndarray, translations: np.ndarray) -> None:
        """Move the bodies (one fcl.Transform each, so FCL computes each body's AABB once)."""
        for k, obj, transform in self._moving:
            transform.setRotation(rotations[k])
            transform.setTranslation(translations[k])
            obj.setTransform(transform)

    def is_valid(self, q: np.ndarray, opening_m: float = MAX_OPENING_M, ignore: Iterable[str] = ()) -> bool:
        """True when the robot at ``q`` (6,) radians with the given finger opening (metres) touches
        nothing: environment bodies except those named in ``ignore``, and the checked self pairs."""
        return self._valid_against(q, opening_m, (self._env_manager(ignore),))

    def _valid_against(self, q: np.ndarray, opening_m: float, managers) -> bool:
        q = np.asarray(q, dtype=float)
        key = (*map(id, managers), float(opening_m), q.tobytes())
        known = self._known.get(key)
        if known is None:
            self._place(q, opening_m)
            known = self._remember(key, self._placed_valid(managers))
        return known

    def _remember(self, key: tuple, valid: bool) -> bool:
        if len(self._known) >= KNOWN_STATES_MAX:
            self._known.clear()
        self._known[key] = valid
        return valid

    def _placed_valid(self, managers) -> bool:
        """The check of _valid_against for bodies already placed."""
        self._robot_manager.update()
        data = self._data
        for manager in managers:
            self._robot_manager.collide(manager, data, fcl.defaultCollisionCallback)
            if data.result.is_collision:
                self._data = fcl.CollisionData()
                return False
        for manager_a, manager_b in self._self_managers:
            manager_a.update()
            manager_b.update()
            manager_a.collide(manager_b, data, fcl.defaultCollisionCallback)
            if data.result.is_collision:
                self._data = fcl.CollisionData()
                return False
        return True

    def first_invalid(self, qs: np.ndarray, opening_m: float = MAX_OPENING_M, ignore: Iterable[str] = ()) -> int:
        """Index of the first configuration of ``qs`` (N, 6) in collision, or -1 when all are valid."""
        return self._first_invalid_against(qs, opening_m, (self._env_manager(tuple(ignore)),))

    def _first_invalid_against(self, qs: np.ndarray, opening_m: float, managers) -> int:
        """The states in order, as _valid_against one by one would decide them (the same poses bit
        for bit: link_transforms_many), with the forward kinematics of a long path in one batch."""
        qs = np.asarray(qs, dtype=float).reshape(-1, 6)
        if len(qs) < BATCH_MIN_STATES:
            for k, q in enumerate(qs):
                if not self._valid_against(q, opening_m, managers):
                    return k
            return -1
        self._set_opening(opening_m)
        world_from_body = link_transforms_many(qs)[:, self._link_index] @ self._link_from_body
        rotations = world_from_body[..., :3, :3].copy()
        translations = world_from_body[..., :3, 3].copy()
        prefix = (*map(id, managers), float(opening_m))
        rows, size = qs.tobytes(), qs.itemsize * 6  # state k's key ends with rows[k * size : (k + 1) * size]
        free: list[bool] = []  # collision_prescreen's answers, state by state, as far as prescreened
        for k in range(len(qs)):
            key = (*prefix, rows[k * size : (k + 1) * size])
            known = self._known.get(key)
            if known is None:
                if k >= len(free):  # the next chunk of states, prescreened at once
                    end = k + max(PRESCREEN_CHUNK, len(free))
                    end = len(qs) if len(qs) - end < PRESCREEN_CHUNK else end  # no short last chunk
                    free += [False] * (k - len(free))
                    free += self._shown_free(rotations[k:end], translations[k:end], managers).tolist()
                if free[k]:
                    known = self._remember(key, True)
                else:
                    self._set_poses(rotations[k], translations[k])
                    known = self._remember(key, self._placed_valid(managers))
            if not known:
                return k
        return -1

    def _shown_free(self, rotations: np.ndarray, translations: np.ndarray, managers) -> np.ndarray:
        """(S,) True for the states (bodies at rotations (S, B, 3, 3), translations (S, B, 3)) whose
        every checked pair collision_prescreen shows apart: collision free without asking FCL."""
        key = tuple(map(id, managers))
        pairs = self._pair_sets.get(key)
        if pairs is None:
            if not all(k in self._manager_bodies for k in key):  # a validity function kept from an earlier scene
                return np.zeros(len(translations), dtype=bool)
            fixed = [body for k in key for body in self._manager_bodies[k]]
            pairs = PairSet([b.shape for b in self._robot_bodies()], self._self_pair_index, fixed)
            self._pair_sets[key] = pairs
        return pairs.shown_free(rotations, translations)

    def validity_fn(self, opening_m: float = MAX_OPENING_M, ignore: Iterable[str] = ()) -> Callable[[np.ndarray], bool]:
        """A ``q -> bool`` closure for planners, bound to one opening and ignore set; its
        ``first_invalid(qs)`` attribute checks a whole path (motion_planning.path_is_valid)."""
        ignore = tuple(ignore)
        return self._bound_fn(opening_m, lambda: (self._env_manager(ignore),))

    def _bound_fn(self, opening_m: float, managers: Callable[[], tuple]) -> Callable[[np.ndarray], bool]:
        """``managers()`` gives the environment managers at call time (after a set_scene or an
        attach, the current ones)."""

        def is_valid_fn(q: np.ndarray) -> bool:
            return self._valid_against(q, opening_m, managers())

        is_valid_fn.first_invalid = lambda qs: self._first_invalid_against(qs, opening_m, managers())
        return is_valid_fn

    def objects_near(
        self, q: np.ndarray, opening_m: float, distance_m: float, ignore: Iterable[str] = (),
    ) -> tuple[str, ...]:
        """Scene objects and unknown boxes (not the table or floor) within ``distance_m`` metres of
        the robot at ``q``, sorted."""
        ignore = tuple(ignore)
        key = (np.asarray(q, dtype=float).tobytes(), float(opening_m), float(distance_m), ignore)
        near = self._near_known.get(key)
        if near is None:
            static = set(STATIC_NAMES)
            report = self.check(q, opening_m, ignore + STATIC_NAMES, padding_m=max(distance_m, 1e-9))
            near = tuple(sorted({b for _a, b in report.pairs if b in self._env and b not in static}))
            if len(self._near_known) >= KNOWN_STATES_MAX:
                self._near_known.clear()
            self._near_known[key] = near
        return near

    def transit_validity_fn(
        self, q_start: np.ndarray, q_goal: np.ndarray, opening_m: float = MAX_OPENING_M, ignore: Iterable[str] = (),
    ) -> tuple[Callable[[np.ndarray], bool], tuple[str, ...]]:
        """A ``q -> bool`` for a joint-space transit from q_start to q_goal that keeps
        ``transit_clearance_m`` from every scene object, except the objects already that close to the
        robot at q_start or q_goal (a pre-grasp straddles its target; a failed grasp ends at it),
        which are checked for contact only, as are the table and floor. Returns (fn, those objects).

        The margin covers what the exact check cannot see: shortcut paths graze obstacles at zero
        distance, and perceived poses are a few millimetres off.
        """
        ignore = tuple(ignore)
        c = self.transit_clearance_m
        if c <= 0:
            return self.validity_fn(opening_m, ignore), ()
        exempt = tuple(sorted(set(self.objects_near(q_start, opening_m, c, ignore))
                              | set(self.objects_near(q_goal, opening_m, c, ignore))))
        kept = tuple(n for n in self._clear_env if n not in exempt and n not in ignore)
        managers = (self._env_manager(ignore + kept), self._env_manager(ignore + exempt, grown=True))
        return self._bound_fn(opening_m, lambda: managers), exempt

    def check(
        self, q: np.ndarray, opening_m: float = MAX_OPENING_M, ignore: Iterable[str] = (), padding_m: float = 0.0
    ) -> CollisionReport:
        """Every colliding pair at ``q``: (robot body, environment or robot body) names.

        With ``padding_m`` > 0 a pair also counts when its distance is below ``padding_m`` metres.
        """
        if padding_m < 0:
            raise ValueError(f"padding_m must be >= 0, got {padding_m}")
        self._place(q, opening_m)
        ignore = set(ignore) | ({self.attached_name} if self.attached_name else set())
        bodies = self._robot_bodies()
        candidates = [(b.name, b.obj, n, o) for b in bodies for n, o in self._env.items() if n not in ignore]
        candidates += [(a.name, a.obj, b.name, b.obj) for a, b in self._self_collision_pairs()]
        pairs = []
        for name_a, obj_a, name_b, obj_b in candidates:
            if padding_m > 0:
                hit = fcl.distance(obj_a, obj_b, fcl.DistanceRequest(), fcl.DistanceResult()) < padding_m
            else:
                hit = fcl.collide(obj_a, obj_b, fcl.CollisionRequest(), fcl.CollisionResult()) > 0
            if hit:
                pairs.append((name_a, name_b))
        return CollisionReport(bool(pairs), pairs)
