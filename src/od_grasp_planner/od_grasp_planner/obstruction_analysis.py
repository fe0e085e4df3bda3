"""Obstruction degree (OD) of grasp candidates by the other objects, and the obstruction matrix.

After Zhao et al. 2021 (their code). For candidate P of object i with approach a and pre-grasp
position p (world, metres), and an obstacle j (another scene object; the table is not one):
- test point ``c = p + TEST_POINT_OFFSET_M * a`` (3 cm ahead of the pre-grasp along the approach);
- if c lies inside j: ``OD(P, j) = 1``;
- else 75 rays leave c: the axis -a, and two cones at 10 and 20 degrees about -a, each sampled at
  azimuths 0, 10, ..., 360 degrees (37 rays per cone; 0 and 360 coincide, as in the reference, so
  1 + 37 + 37 = 75; azimuth 0 along normalize(a x z_world), so the rays depend on the approach
  only, not on the roll); ``d`` = the smallest distance along any ray to j's surface (exact
  ray-primitive intersection, ray_casting); ``OD(P, j) = OD_BASE ** d`` with OD_BASE = 0.01 and d
  in metres (1 at contact, 0.63 at 10 cm), 0 when no ray hits.
Unknown obstacles (Scene.unknown, world axis-aligned boxes) form one extra column n: the maximum
OD over those boxes. Obstruction matrix ``M[i][j]`` = mean over i's candidates of OD(P, j)
(``M[i][i] = 0``; a row of zeros for an object without candidates). Total obstruction of a
candidate ``T(P) = sum_j OD(P, j)`` over the n + 1 columns.

Vectorised: (candidate, obstacle) pairs whose covering balls all miss the 20-degree ray cone are
culled (a ball-cone test grown by 1 um, so no hit is lost); the rest are intersected as pairs x rays,
per primitive type in chunks of pairs. Adjacent candidates with the same object, test point and
approach (roll variants) share one cast.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from operator import attrgetter

import numpy as np

from od_grasp_planner.object_catalogue import Catalogue
from od_grasp_planner.plan_types import GraspCandidate
from od_grasp_planner.ray_casting import first_hit_box, first_hit_cylinder, points_in_box, points_in_cylinder
from od_grasp_planner.scene_files import Scene
from od_grasp_planner.transforms import quaternion_to_matrix

TEST_POINT_OFFSET_M = 0.03
OD_BASE = 0.01
CONE_ANGLES_DEG = (10.0, 20.0)
CONE_AZIMUTH_STEP_DEG = 10.0


def ray_directions() -> np.ndarray:
    """(75, 3) unit ray directions in a candidate's cone frame (x = approach; see cone_frames):
    -x, then the 10 and 20 degree cones."""
    dirs = [np.array([[-1.0, 0.0, 0.0]])]
    az = np.deg2rad(np.arange(0.0, 360.0 + 1e-9, CONE_AZIMUTH_STEP_DEG))
    for cone in np.deg2rad(CONE_ANGLES_DEG):
        ring = [-np.cos(cone) * np.ones_like(az), np.sin(cone) * np.cos(az), np.sin(cone) * np.sin(az)]
        dirs.append(np.stack(ring, axis=1))
    return np.concatenate(dirs)


RAY_DIRECTIONS = ray_directions()
# Ray parameters are computed in single precision (about 1e-7 relative, well below a micrometre
# here): twice as fast as double, and OD = 0.01 ** d changes by under 1e-6 of itself.
_RAY_DTYPE = np.float32
# The hot path skips the two repeated 360-degree rays: the minimum over the rays is the same.
_RAYS_T = np.ascontiguousarray(np.unique(RAY_DIRECTIONS.round(12), axis=0).T, dtype=_RAY_DTYPE)  # (3, 73)
_MAX_CONE_RAD = np.deg2rad(max(CONE_ANGLES_DEG))
_SIN_CONE, _COS_CONE = np.sin(_MAX_CONE_RAD), np.cos(_MAX_CONE_RAD)
_SPHERES = 3  # culling balls per obstacle
_PRE_CULL_MIN_OBSTACLES = 8  # below this many obstacles the enclosing-ball pre-cull does not pay


@dataclass(frozen=True, eq=False)
class ObstructionReport:
    """Result of analyse_obstruction.

    Attributes:
        names: scene object names, the row / column order of ``matrix``.
        matrix: (n, n + 1) M[i][j] = mean OD of i's candidates by j; column n = unknown obstacles.
        candidate_od: (K, n + 1) OD(P, j) per candidate (same order as ``candidates``).
        totals: (K,) T(P).
        candidates: the input candidates with ``obstruction`` = T(P).
        no_candidates: names of scene objects without any candidate (their rows are zero).
    """

    names: list[str]
    matrix: np.ndarray
    candidate_od: np.ndarray
    totals: np.ndarray
    candidates: list[GraspCandidate]
    no_candidates: list[str]


@dataclass(frozen=True)
class _Obstacles:
    is_cylinder: np.ndarray  # (m,) bool
    rotation: np.ndarray  # (m, 3, 3) world_from_obstacle rotation
    centre: np.ndarray  # (m, 3) world
    half: np.ndarray  # (m, 3) half extents (cylinder: r, r, h/2)
    column: np.ndarray  # (m,) matrix column
    sphere_centres: np.ndarray  # (m, S, 3) world centres of spheres covering each obstacle
    sphere_radius: np.ndarray  # (m,) their common radius
    enclosing_radius: np.ndarray  # (m,) a ball about the centre holding the spheres, grown by 1 um


def _obstacles(scene: Scene, catalogue: Catalogue) -> _Obstacles:
    n = len(scene.objects)
    models = [catalogue.get(o.name) for o in scene.objects]
    poses = np.array([o.pose for o in scene.objects], dtype=float).reshape(-1, 7)
    unknown = list(scene.unknown)
    is_cyl = np.array([m.shape == "cylinder" for m in models] + [False] * len(unknown), dtype=bool)
    rot = np.concatenate([quaternion_to_matrix(poses[:, 3:]), np.broadcast_to(np.eye(3), (len(unknown), 3, 3))])
    centre = np.array([*poses[:, :3], *(np.asarray(c, dtype=float) for c, _ in unknown)]).reshape(-1, 3)
    half = np.array([m.half_extents for m in models] + [np.asarray(h, dtype=float) for _, h in unknown]).reshape(-1, 3)
    if np.any(half <= 0) or not np.all(np.isfinite(half)) or not np.all(np.isfinite(centre)):
        raise ValueError("obstacles must have finite centres and positive half extents")
    column = np.array(list(range(n)) + [n] * len(unknown), dtype=int)
    # Cover each obstacle by _SPHERES balls along its longest axis (cylinder: its axis): slab l of
    # half length L / S around offset (2 l - S + 1) L / S lies in a ball of radius |cross half, L / S|.
    axis = np.where(is_cyl, 2, np.argmax(half, axis=1))
    long_half = half[np.arange(len(half)), axis]
    cross = np.where(is_cyl, half[:, 0], np.sqrt(np.maximum(np.sum(half**2, axis=1) - long_half**2, 0.0)))
    radius = np.hypot(cross, long_half / _SPHERES)
    offsets = (2 * np.arange(_SPHERES) - _SPHERES + 1) / _SPHERES  # (S,)
    axis_world = rot[np.arange(len(half)), :, axis]  # (m, 3)
    spheres = centre[:, None, :] + offsets[None, :, None] * (long_half[:, None] * axis_world)[:, None, :]
    enclosing = (_SPHERES - 1) / _SPHERES * long_half + radius + 1e-6
    return _Obstacles(is_cyl, rot, centre, half, column, spheres, radius, enclosing)


def cone_frames(approach: np.ndarray) -> np.ndarray:
    """(K, 3, 3) frames for the ray cones: x = approach a (K, 3), y = normalize(a x z_world) (a x x_world
    when a is nearly vertical), z = x cross y. The cone azimuths count from y: they depend on the
    approach only, not on the gripper's roll, so roll variants of a grasp share their rays."""
    a = approach / np.linalg.norm(approach, axis=1, keepdims=True)
    ref = np.where(np.abs(a[:, 2:3]) < 0.99, np.array([0.0, 0.0, 1.0]), np.array([1.0, 0.0, 0.0]))
    y = _cross(a, ref)
    y /= np.linalg.norm(y, axis=1, keepdims=True)
    frames = np.empty((len(a), 3, 3))
    frames[:, :, 0], frames[:, :, 1], frames[:, :, 2] = a, y, _cross(a, y)
    return frames


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Row-wise a x b for (K, 3) arrays, the products and differences np.cross forms (so the same
    bits, zero signs included), without its axis handling."""
    out = np.empty_like(a)
    a0, a1, a2, b0, b1, b2 = a[:, 0], a[:, 1], a[:, 2], b[:, 0], b[:, 1], b[:, 2]
    np.subtract(a1 * b2, a2 * b1, out=out[:, 0])
    np.subtract(a2 * b0, a0 * b2, out=out[:, 1])
    np.subtract(a0 * b1, a1 * b0, out=out[:, 2])
    return out


_CULL_MARGIN_M = 1e-6  # the culling tests keep every ball within this of the cone (rounding)


def _balls_meet_cone(d2: np.ndarray, along: np.ndarray, radius: np.ndarray) -> np.ndarray:
    """Elementwise: a ball of ``radius`` whose centre is at squared distance ``d2`` from a cone's
    apex and at ``along`` from it along the cone's axis meets the ray cone (half angle A).

    The ball meets the cone when it holds the apex (d <= rho) or the angle between axis and
    centre is at most A + asin(rho / d), i.e. ``along >= cos A sqrt(d^2 - rho^2) - sin A rho``;
    squared (both sides non-negative): ``s >= 0`` and ``s^2 >= cos^2 A (d^2 - rho^2)`` with
    ``s = along + sin A rho``. Every side is grown by _CULL_MARGIN_M (metres; rounding is ~1e-15
    here), so no ball within the cone is lost: culling changes which pairs are cast, never a value.
    """
    s = along + (_SIN_CONE * radius + _CULL_MARGIN_M)
    out = s * s >= _COS_CONE * _COS_CONE * (d2 - radius * radius) - _CULL_MARGIN_M
    out &= s >= 0.0
    out |= d2 <= (radius + _CULL_MARGIN_M) ** 2
    return out


def _all_balls_meet_cone(centres: np.ndarray, radius: np.ndarray, apex: np.ndarray, approach: np.ndarray,
                         apex_along: np.ndarray, apex_sq: np.ndarray) -> np.ndarray:
    """(K, B) _balls_meet_cone for every (candidate cone, ball) pair: balls (B, 3) centres and
    (B,) radii, cones at apex (K, 3) about -approach (K, 3). The squared distances and the
    distances along the axis come from two (K, 3) x (3, B) products:
    ``|c - p|^2 = |c|^2 - 2 p.c + |p|^2`` and ``along = -(c - p).a = p.a - c.a``."""
    d2 = _single_thread_product(apex, centres.T)
    d2 *= -2.0
    d2 += np.einsum("ij,ij->i", centres, centres)[None, :]
    d2 += apex_sq[:, None]
    along = apex_along[:, None] - _single_thread_product(approach, centres.T)
    return _balls_meet_cone(d2, along, radius[None, :])


def _cone_reaches(obs: _Obstacles, apex: np.ndarray, approach: np.ndarray) -> np.ndarray:
    """(K, m) bool: some culling ball of obstacle m meets the ray cone of candidate k (up to
    _CULL_MARGIN_M: a superset of the pairs any ray hits).

    From _PRE_CULL_MIN_OBSTACLES obstacles on, the _SPHERES balls of an obstacle are tested only
    where one ball enclosing them all meets the cone (_spheres_meet_cone).
    """
    m, n_s = obs.sphere_centres.shape[:2]
    apex_along = np.einsum("ij,ij->i", apex, approach)
    apex_sq = np.einsum("ij,ij->i", apex, apex)
    if m < _PRE_CULL_MIN_OBSTACLES:  # every (candidate, ball) pair at once
        reach = _all_balls_meet_cone(obs.sphere_centres.reshape(m * n_s, 3), np.repeat(obs.sphere_radius, n_s),
                                     apex, approach, apex_along, apex_sq).reshape(len(apex), m, n_s)
        out = reach[:, :, 0].copy()
        for s in range(1, n_s):
            out |= reach[:, :, s]
        return out
    big = _all_balls_meet_cone(obs.centre, obs.enclosing_radius, apex, approach, apex_along, apex_sq)
    k_idx, m_idx = np.nonzero(big)
    big[k_idx, m_idx] = _spheres_meet_cone(obs, apex, approach, k_idx, m_idx)
    return big


def _spheres_meet_cone(obs: _Obstacles, apex: np.ndarray, approach: np.ndarray, k_idx: np.ndarray,
                       m_idx: np.ndarray) -> np.ndarray:
    """(P,) bool: some culling ball of obstacle m_idx[p] meets the cone of candidate k_idx[p]."""
    v = obs.sphere_centres[m_idx] - apex[k_idx, None, :]  # (P, S, 3)
    a = approach[k_idx]
    d2 = v[:, :, 0] * v[:, :, 0] + v[:, :, 1] * v[:, :, 1] + v[:, :, 2] * v[:, :, 2]
    along = -(v[:, :, 0] * a[:, 0:1] + v[:, :, 1] * a[:, 1:2] + v[:, :, 2] * a[:, 2:3])
    small = _balls_meet_cone(d2, along, obs.sphere_radius[m_idx, None])
    hit = small[:, 0].copy()
    for s in range(1, small.shape[1]):  # explicit ORs: numpy reductions over a short last axis are slow
        hit |= small[:, s]
    return hit


_CAST_CHUNK = 512  # pairs per ray kernel call: its (chunk, 73) float32 temporaries stay in the cache


def _pair_od(obs: _Obstacles, k_idx: np.ndarray, m_idx: np.ndarray, rot_k: np.ndarray, c_k: np.ndarray) -> np.ndarray:
    """OD for (candidate, obstacle) pairs: (P,) values in [0, 1].

    Pairs are split by the obstacle's primitive first, and each part is cast in chunks of
    _CAST_CHUNK pairs (the same elementwise operations on the same values as one call, so the
    same bits, with temporaries small enough to stay in the cache).
    """
    od = np.zeros(len(k_idx))
    cyl = obs.is_cylinder[m_idx]
    for is_cyl in (False, True):
        sel = np.flatnonzero(cyl == is_cyl)
        if len(sel) == 0:
            continue
        k_sel, m_sel = k_idx[sel], m_idx[sel]
        r_m_t = np.swapaxes(obs.rotation[m_sel], 1, 2)  # obstacle_from_world
        o = np.matmul(r_m_t, (c_k[k_sel] - obs.centre[m_sel])[:, :, None])[:, :, 0]
        local_rot = np.matmul(r_m_t, rot_k[k_sel]).astype(_RAY_DTYPE)
        h = obs.half[m_sel]
        o_ray, h_ray = o.astype(_RAY_DTYPE), h.astype(_RAY_DTYPE)
        d = np.empty(len(sel), dtype=_RAY_DTYPE)
        for start in range(0, len(sel), _CAST_CHUNK):
            part = slice(start, start + _CAST_CHUNK)
            dirs = np.matmul(local_rot[part], _RAYS_T)  # (chunk, 3, 73), obstacle frame
            if is_cyl:
                d[part] = first_hit_cylinder(o_ray[part], dirs, h_ray[part, 0], h_ray[part, 2]).min(axis=1)
            else:
                d[part] = first_hit_box(o_ray[part], dirs, h_ray[part]).min(axis=1)
        inside = points_in_cylinder(o, h[:, 0], h[:, 2]) if is_cyl else points_in_box(o, h)
        d = d.astype(float)
        hit = np.isfinite(d)
        od[sel] = np.where(inside, 1.0, np.where(hit, OD_BASE ** np.where(hit, d, 0.0), 0.0))
    return od


def _with_obstruction(candidates: list[GraspCandidate], totals: list[float]) -> list[GraspCandidate]:
    """[dataclasses.replace(c, obstruction=t)] for the pairs, built directly (replace() costs ~3 us
    a call); a candidate whose T(P) is already recorded is reused as it is (frozen records)."""
    new, set_attr, cls = object.__new__, object.__setattr__, GraspCandidate
    out = []
    append = out.append
    for candidate, total in zip(candidates, totals, strict=True):
        if candidate.obstruction == total:
            append(candidate)
        elif type(candidate) is cls:
            record = new(cls)
            fields = candidate.__dict__.copy()
            fields["obstruction"] = total
            set_attr(record, "__dict__", fields)
            append(record)
        else:
            append(dataclasses.replace(candidate, obstruction=total))
    return out


# OpenBLAS (numpy's BLAS here) runs a matrix product of m x k by k x n on more than one thread
# above m n k = 65536 * 4; with the cores shared, the extra thread made a 20-object analysis 2-3x
# slower, and its split gave other last bits than one thread.
_BLAS_SINGLE_THREAD_MNK = 65536 * 4


def _single_thread_product(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a @ b (2-D float arrays) in blocks of rows small enough for one BLAS thread: one call (the
    plain product) up to _BLAS_SINGLE_THREAD_MNK, so the result does not depend on the thread count."""
    m, k = a.shape
    rows = max(1, _BLAS_SINGLE_THREAD_MNK // max(1, k * b.shape[1]))
    if rows >= m:
        return a @ b
    return np.concatenate([a[i : i + rows] @ b for i in range(0, m, rows)])


def analyse_obstruction(scene: Scene, catalogue: Catalogue, candidates: list[GraspCandidate]) -> ObstructionReport:
    """OD of every candidate by every other object, the obstruction matrix and T(P).

    Args:
        scene: objects (unique names) with world poses, and unknown boxes.
        catalogue: their models.
        candidates: world-frame candidates of scene objects (select_candidates).
    Returns:
        ObstructionReport (see its attributes).
    Raises:
        ValueError: duplicate scene names, or a candidate for an object not in the scene.
    """
    names = scene.names
    n = len(names)
    if len(set(names)) != n:
        raise ValueError(f"scene object names must be unique for obstruction analysis, got {names}")
    index = {name: i for i, name in enumerate(names)}
    owners = list(map(attrgetter("object_name"), candidates))
    missing = sorted(set(owners) - set(index))
    if missing:
        raise ValueError(f"candidates for objects not in the scene: {', '.join(missing)}")
    k = len(candidates)
    candidate_od = np.zeros((k, n + 1))
    cand_obj = np.fromiter(map(index.__getitem__, owners), dtype=int, count=k)
    if k and n:
        obs = _obstacles(scene, catalogue)
        # One (4K, 4) concatenation: the same values as np.array of the list, without its shape discovery.
        world_from_grasp = np.concatenate(list(map(attrgetter("world_from_grasp"), candidates))).reshape(k, 4, 4)
        a = world_from_grasp[:, :3, 0]
        back = np.fromiter(map(attrgetter("approach_distance_m"), candidates), dtype=float, count=k)
        back -= TEST_POINT_OFFSET_M
        c_k = world_from_grasp[:, :3, 3] - back[:, None] * a
        # Neighbours with the same object, test point and approach (roll variants) share one cast.
        key = np.column_stack([c_k, a, cand_obj])
        first = np.ones(k, dtype=bool)
        first[1:] = np.any(key[1:] != key[:-1], axis=1)
        rep = np.flatnonzero(first)
        group = np.cumsum(first) - 1
        unique_od = np.zeros((len(rep), n + 1))
        near = _cone_reaches(obs, c_k[rep], a[rep]) & (obs.column[None, :] != cand_obj[rep, None])
        r_idx, m_idx = np.nonzero(near)
        if len(r_idx):
            od = _pair_od(obs, r_idx, m_idx, cone_frames(a[rep]), c_k[rep])
            column = obs.column[m_idx]
            known = column < n  # (candidate, scene object) pairs are unique
            unique_od[r_idx[known], column[known]] = od[known]
            np.maximum.at(unique_od[:, n], r_idx[~known], od[~known])  # max over unknown boxes
        candidate_od = unique_od[group]
    counts = np.bincount(cand_obj, minlength=n).astype(float)
    indicator = np.zeros((n, k))
    indicator[cand_obj, np.arange(k)] = 1.0
    sums = _single_thread_product(indicator, candidate_od)
    matrix = np.where(counts[:, None] > 0, sums / np.maximum(counts, 1.0)[:, None], 0.0)
    totals = candidate_od.sum(axis=1)
    updated = _with_obstruction(candidates, totals.tolist())
    no_candidates = [name for name, cnt in zip(names, counts, strict=True) if cnt == 0]
    return ObstructionReport(names, matrix, candidate_od, totals, updated, no_candidates)
