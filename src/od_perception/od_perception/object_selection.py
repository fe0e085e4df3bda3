"""Score pose hypotheses against the observed cloud and pick at most one pose per object, greedily.

Score of model m at pose T (counts of points, the observed cloud and the model samples having about
the same spacing):

    score = sum_in (1 - (d / tau)^2) - w (n_free + n_below + n_overlap + n_inside + u n_unseen)

- the sum runs over the n_in observed points not yet claimed by an accepted object whose distance
  d to the posed surface is below tau = ``inlier_distance_m`` (exact primitive distance,
  object_models.signed_distance); the weight prefers the right radius of two cans 2 mm apart;
- n_free: camera-facing model samples where the camera saw through (visibility.RangeImage), or
  saw nothing at all when ``unobserved_is_free`` (an ideal simulated camera returns every surface in
  range);
- n_unseen: otherwise, camera-facing samples in directions without any return that the sensor
  should have seen, weighted by u = ``unobserved_weight``: a structured-light sensor (Kinect) gets
  no return where its projector's light is blocked (the projector shadow beside a nearer object)
  and at grazing incidence, so a sample counts only when it is lit (no observed point nearer the
  projector along the projector's ray to it, visibility.RangeImage from ``projector_position_m``)
  and seen at less than ``_GRAZING_DEG`` from its normal. Without a projector position no unseen
  sample counts. Of two models explaining the same points, the one claiming less surface the
  sensor would have returned wins (a cube's faces are not the end of a long box reaching past the
  table edge);
- n_below: camera-facing samples more than the visibility tolerance below the table plane;
- n_overlap: model samples inside an already accepted object by more than that tolerance;
- n_inside: observed points inside the posed solid by more than that tolerance (the camera cannot
  see into an object: the hypothesis passes through something that was seen).

fitness = n_supported / (n_supported + n_free + n_below); inlier RMSE over the inliers (metres).

Greedy selection. Guesses alike within 4 mm and about 9 degrees are merged; all guesses of a model
are ranked at once by the score above (every third model sample, every second observed point).
Each round, guesses of the models
not yet used are visited in order of ranking score minus the points accepted objects have claimed
since; each is refined by ICP (registration.refine_pose_icp) on the unclaimed observed points near
it (refinement is cached and redone when more than 10 % of its ICP points have been claimed) and
re-scored in full, keeping the unrefined guess if that scores better. At most
``hypotheses_per_model`` distinct refined poses per model are scored, and the visit stops once the
ranking score falls below 0.8 times the best acceptable score found (lazy evaluation). The best one
is accepted when n_in and the score are >= min_inliers (n_in for an elongated object also >= 2/3 of
its smallest face in voxels), fitness >= min_fitness and RMSE <= max_inlier_rmse_m, and its
lowest point is at most 1 cm below the table plane; it claims the points within
``explained_distance_m``. Rounds end when nothing is acceptable. Each
catalogue object is unique, so an accepted model leaves the pool (the one-instance constraint an
assignment solver would enforce; greedy order also lets a cluster of touching objects be explained
by several models in turn), and later objects are scored only on what earlier ones leave.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from od_grasp_planner.object_catalogue import ObjectModel
from od_perception.cloud_preprocessing import TablePlane
from od_perception.object_models import ModelCloud, signed_distance
from od_perception.parallel_work import ordered_map
from od_perception.perception_params import PerceptionParams
from od_perception.pose_hypotheses import MAX_SINK_M, Hypothesis, lowest_height
from od_perception.registration import refine_pose_icp
from od_perception.symmetry import canonical_rotations, rotation_error_modulo_symmetry
from od_perception.view_visibility import ViewVisibility
from od_perception.visibility import RangeImage

_ICP_SOURCE_DISTANCE_M = 0.02  # observed points farther from the initial surface are not registered
_RANKING_STRIDE = 3
_RANKING_POINT_STRIDE = 2
_MERGE_CELL_M = 0.004  # guesses this alike are ranked once
_MERGE_ROTATION = 0.15
_DUPLICATE_DISTANCE_M = 0.003
_DUPLICATE_ANGLE_DEG = 3.0
_MAX_ATTEMPTS_PER_K = 3
_LAZY_RATIO = 0.8
_REREFINE_FRACTION = 0.1
_GRAZING_DEG = 70.0  # samples seen more obliquely may lack a return on a real sensor


@dataclass(frozen=True)
class Evaluation:
    """Score of one posed model (see module docstring)."""

    score: float
    n_inliers: int
    fitness: float
    inlier_rmse_m: float
    local_index: np.ndarray
    local_distance: np.ndarray


@dataclass(frozen=True)
class Selected:
    """An accepted object: name, 4x4 world_from_object and its evaluation."""

    name: str
    world_from_object: np.ndarray
    evaluation: Evaluation


class HypothesisScorer:
    """Evaluates posed models against the observed object points (world frame, metres)."""

    def __init__(
        self,
        points: np.ndarray,
        range_image: RangeImage,
        table: TablePlane,
        models: dict[str, ModelCloud],
        params: PerceptionParams,
        projector_image: RangeImage | None = None,
        views: ViewVisibility | None = None,
    ):
        self.points = points
        self.projector_image = projector_image
        # Every view's range images (view_visibility); by default the one camera (and projector) given.
        self.views = views if views is not None else ViewVisibility([range_image], [projector_image])
        self.tree = cKDTree(points) if len(points) else None
        # Ranking looks at every second observed point only (counts scaled back).
        self.rank_index = np.arange(0, len(points), _RANKING_POINT_STRIDE)
        self.rank_tree = cKDTree(points[self.rank_index]) if len(points) else None
        self.range_image = range_image
        self.table = table
        self.models = models
        self.params = params
        self.camera = range_image.camera
        self.claimed = np.zeros(len(points), dtype=bool)
        self.accepted: list[Selected] = []
        self.candidates: dict[str, list[_Candidate]] = {}  # every ranked guess, by model

    def local_points(self, name: str, world_from_object: np.ndarray) -> np.ndarray:
        """Indices of observed points within the model's bounding sphere (+ 1 cm) of its centre."""
        if self.tree is None:
            return np.zeros(0, dtype=int)
        bound = float(np.linalg.norm(self.models[name].model.half_extents)) + 0.01
        return np.asarray(self.tree.query_ball_point(world_from_object[:3, 3], bound), dtype=int)

    def evaluate(self, name: str, world_from_object: np.ndarray, stride: int = 1) -> Evaluation:
        """Evaluation of model ``name`` at ``world_from_object`` given the objects accepted so far.

        ``stride`` > 1 uses every stride-th model sample (violation counts scaled back): a cheaper
        score for ranking guesses.
        """
        p = self.params
        cloud = self.models[name]
        rot, t = world_from_object[:3, :3], world_from_object[:3, 3]
        idx = self.local_points(name, world_from_object)
        signed = signed_distance(cloud.model, (self.points[idx] - t) @ rot) if len(idx) else np.zeros(0)
        dist = np.abs(signed)
        inlier = (dist < p.inlier_distance_m) & ~self.claimed[idx]
        n_inside = int(np.sum(signed < -p.visibility_tolerance_m))
        n_in = int(inlier.sum())
        support = float(np.sum(1.0 - (dist[inlier] / p.inlier_distance_m) ** 2))
        rmse = float(np.sqrt(np.mean(dist[inlier] ** 2))) if n_in else np.inf
        visible, normals = cloud.visible_samples(world_from_object, self.views.viewpoints, stride)
        cls = self.views.classify(visible, normals, p.visibility_tolerance_m)
        below = self.table.height(visible) < -p.visibility_tolerance_m
        n_sup = int(np.sum((cls == 0) & ~below))
        free = (cls == 2) | ((cls == 3) & p.unobserved_is_free)
        n_free = int(np.sum(free & ~below))
        n_unobserved = int(np.sum(self.unseen(visible, normals, cls) & ~below))
        n_below = int(below.sum())
        n_overlap = 0
        near = self.near_accepted(name, t[None])
        if near:
            samples = cloud.points[::stride] @ rot.T + t
            for other in near:
                o = other.world_from_object
                inside = signed_distance(self.models[other.name].model, (samples - o[:3, 3]) @ o[:3, :3])
                n_overlap += stride * int(np.sum(inside < -p.visibility_tolerance_m))
        fitness = n_sup / max(n_sup + n_free + n_below, 1)
        n_unseen = p.unobserved_weight * n_unobserved
        score = support - p.violation_weight * (stride * (n_free + n_below + n_unseen) + n_overlap + n_inside)
        return Evaluation(float(score), n_in, float(fitness), rmse, idx, dist)

    def near_accepted(self, name: str, centres: np.ndarray) -> list[Selected]:
        """The accepted objects that model ``name`` centred at any of ``centres`` ((M, 3) world,
        metres) can overlap: bounding spheres (radius |half extents|) closer than the sum of the
        radii plus the tolerance (the others cannot hold a sample of it)."""
        if not self.accepted:
            return []
        p = self.params
        radius = float(np.linalg.norm(self.models[name].model.half_extents)) + p.visibility_tolerance_m
        out = []
        for other in self.accepted:
            reach = radius + float(np.linalg.norm(self.models[other.name].model.half_extents))
            gap = np.linalg.norm(centres - other.world_from_object[:3, 3], axis=1)
            if np.any(gap < reach):
                out.append(other)
        return out

    def unseen(self, samples: np.ndarray, normals: np.ndarray, cls: np.ndarray) -> np.ndarray:
        """(K,) mask of camera-facing samples (world frame) without a return that the sensor should
        have returned: lit by the projector and seen within _GRAZING_DEG of their normals (module
        docstring); none when ``unobserved_is_free`` (those count as free) or without a projector."""
        if self.params.unobserved_is_free:
            return np.zeros(len(samples), dtype=bool)
        return self.views.unseen(samples, normals, cls, self.params.visibility_tolerance_m, _GRAZING_DEG)

    def rank(self, name: str, poses: np.ndarray, stride: int) -> tuple[np.ndarray, list[np.ndarray]]:
        """Scores (M,) of model ``name`` at (M, 4, 4) poses, as ``evaluate`` with ``stride`` computes
        them but on every second observed point (counts doubled) and in one vectorised pass, and
        each pose's inlier point indices (among those points)."""
        p = self.params
        cloud = self.models[name]
        m = len(poses)
        rot, t = poses[:, :3, :3], poses[:, :3, 3]
        bound = float(np.linalg.norm(cloud.model.half_extents)) + 0.01
        lists = self.rank_tree.query_ball_point(t, bound) if self.rank_tree is not None else [[] for _ in range(m)]
        counts = np.array([len(x) for x in lists], dtype=int)
        idx = self.rank_index[np.fromiter(itertools.chain.from_iterable(lists), dtype=int, count=int(counts.sum()))]
        hyp = np.repeat(np.arange(m), counts)
        # Object-frame coordinates R^T (p - t): one (n_i, 3) x (3, 3) product per hypothesis on its
        # contiguous block of points (3x faster than a batched product over gathered rotations).
        observed = self.points[idx]
        local = np.empty_like(observed)
        ends = np.cumsum(counts)
        for i, (a, b) in enumerate(zip(ends - counts, ends, strict=True)):
            local[a:b] = (observed[a:b] - t[i]) @ rot[i]
        signed = signed_distance(cloud.model, local)
        near = np.abs(signed) < p.inlier_distance_m
        counted = near & ~self.claimed[idx]
        support = np.bincount(hyp[counted], weights=1.0 - (signed[counted] / p.inlier_distance_m) ** 2, minlength=m)
        n_inside = np.bincount(hyp[signed < -p.visibility_tolerance_m], minlength=m)
        inliers = np.split(idx[near], np.cumsum(np.bincount(hyp[near], minlength=m))[:-1])
        rot_t = np.transpose(rot, (0, 2, 1))
        samples = np.matmul(cloud.points[::stride][None], rot_t) + t[:, None, :]
        normals = np.matmul(cloud.normals[::stride][None], rot_t)
        if len(self.views.cameras) == 1:
            facing = np.einsum("msi,msi->ms", normals, self.camera - samples) > 0.0
        else:
            facing = np.any([np.einsum("msi,msi->ms", normals, c - samples) > 0.0 for c in self.views.positions],
                            axis=0)
        visible, owner = samples[facing], np.nonzero(facing)[0]
        cls = self.views.classify(visible, normals[facing], p.visibility_tolerance_m)
        below = self.table.height(visible) < -p.visibility_tolerance_m
        free = ((cls == 2) | ((cls == 3) & p.unobserved_is_free)) & ~below
        violations = np.bincount(owner[free | below], minlength=m).astype(float)
        unseen = self.unseen(visible, normals[facing], cls) & ~below
        violations += p.unobserved_weight * np.bincount(owner[unseen], minlength=m)
        flat = samples.reshape(-1, 3)
        for other in self.near_accepted(name, t):
            o = other.world_from_object
            inside = signed_distance(self.models[other.name].model, (flat - o[:3, 3]) @ o[:3, :3])
            violations += np.bincount(np.repeat(np.arange(m), samples.shape[1])[inside < -p.visibility_tolerance_m],
                                      minlength=m)
        scale = _RANKING_POINT_STRIDE
        return scale * support - p.violation_weight * (stride * violations + scale * n_inside), inliers

    def min_inliers(self, name: str) -> float:
        """Inliers model ``name`` needs: ``min_inliers``, and for an elongated object (a can, the long
        box) ``min_elongated_face_fraction`` of its smallest face's area in voxels: seen less than
        that, its position along its length is a guess."""
        p = self.params
        model = self.models[name].model
        if not model.is_elongated:
            return float(p.min_inliers)
        half = sorted(model.half_extents)
        face = np.pi * model.radius**2 if model.shape == "cylinder" else 4.0 * half[0] * half[1]
        return max(float(p.min_inliers), p.min_elongated_face_fraction * face / p.voxel_m**2)

    def is_acceptable(self, ev: Evaluation, name: str) -> bool:
        """True when ``ev`` of model ``name`` passes the acceptance test (module docstring)."""
        p = self.params
        return (ev.n_inliers >= self.min_inliers(name) and ev.score >= p.min_inliers and ev.fitness >= p.min_fitness
                and ev.inlier_rmse_m <= p.max_inlier_rmse_m)

    def rests_above_table(self, name: str, world_from_object: np.ndarray) -> bool:
        """False when the posed model's lowest point is more than MAX_SINK_M below the table plane
        (registration can pull a model into the table; a solid object cannot be there)."""
        return lowest_height(self.models[name].model, world_from_object, self.table.normal,
                             self.table.offset) > -MAX_SINK_M

    def accept(self, name: str, world_from_object: np.ndarray, ev: Evaluation) -> None:
        """Record an accepted object and claim the observed points it explains."""
        self.accepted.append(Selected(name, world_from_object, ev))
        self.claimed[ev.local_index[ev.local_distance < self.params.explained_distance_m]] = True

    def recompute_claims(self) -> None:
        """Claims of the currently accepted objects only (after one was removed or replaced)."""
        self.claimed[:] = False
        for sel in self.accepted:
            ev = sel.evaluation
            self.claimed[ev.local_index[ev.local_distance < self.params.explained_distance_m]] = True

    def refine(self, name: str, world_from_object: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """ICP of the unclaimed observed points near the hypothesis onto the model: the refined
        world_from_object and the indices of the observed points registered."""
        idx = self.local_points(name, world_from_object)
        idx = idx[~self.claimed[idx]]
        rot, t = world_from_object[:3, :3], world_from_object[:3, 3]
        idx = idx[self.models[name].distance((self.points[idx] - t) @ rot) < _ICP_SOURCE_DISTANCE_M]
        return refine_pose_icp(self.models[name], self.points[idx], world_from_object, self.views.viewpoints), idx


@dataclass
class _Candidate:
    """A guess with its ranking score and the observed points it explained when ranked."""

    hypothesis: Hypothesis
    rank_score: float
    inliers: np.ndarray
    refined: np.ndarray | None = None
    source: np.ndarray | None = None
    source_claims: int = 0


def _is_duplicate(model: ObjectModel, pose: np.ndarray, seen: list[np.ndarray]) -> bool:
    return any(
        np.linalg.norm(pose[:3, 3] - q[:3, 3]) < _DUPLICATE_DISTANCE_M
        and rotation_error_modulo_symmetry(model, pose[:3, :3], q[:3, :3]) < _DUPLICATE_ANGLE_DEG
        for q in seen
    )


def _distinct(scorer: HypothesisScorer, hypotheses: list[Hypothesis]) -> list[Hypothesis]:
    """One guess per model, centre cell of ``_MERGE_CELL_M`` and canonical orientation cell."""
    out = []
    for name in dict.fromkeys(h.name for h in hypotheses):
        hyps = [h for h in hypotheses if h.name == name]
        poses = np.array([h.world_from_object for h in hyps])
        canon = canonical_rotations(scorer.models[name].model, poses[:, :3, :3]).reshape(len(hyps), 9)
        keys = np.hstack([np.round(poses[:, :3, 3] / _MERGE_CELL_M), np.round(canon / _MERGE_ROTATION)])
        _, first = np.unique(keys.astype(np.int64), axis=0, return_index=True)
        out += [hyps[i] for i in sorted(first)]
    return out


def _rank(scorer: HypothesisScorer, hypotheses: list[Hypothesis]) -> dict[str, list[_Candidate]]:
    grouped: dict[str, list[Hypothesis]] = {}
    for h in _distinct(scorer, hypotheses):
        grouped.setdefault(h.name, []).append(h)
    ranked = ordered_map(lambda item: scorer.rank(item[0], np.array([h.world_from_object for h in item[1]]),
                                                  _RANKING_STRIDE), grouped.items(), scorer.params.worker_threads)
    by_model: dict[str, list[_Candidate]] = {}
    for (name, hyps), (scores, inliers) in zip(grouped.items(), ranked, strict=True):
        by_model[name] = [_Candidate(h, float(sc), inl) for h, sc, inl in zip(hyps, scores, inliers, strict=True)]
    return by_model


@dataclass(frozen=True)
class _Visit:
    """What visiting a candidate computes (a pure function of the round's state): its refined pose
    and registered points (and whether ICP ran for them), and the evaluations of the refined pose
    and the initial guess."""

    refined: np.ndarray
    source: np.ndarray
    fresh: bool
    evaluation: Evaluation
    initial: Evaluation


def _stale(scorer: HypothesisScorer, c: _Candidate) -> bool:
    """True when accepted objects have claimed more than ``_REREFINE_FRACTION`` of the points the
    candidate's cached refinement was registered to since (or it has none): ICP is redone."""
    return c.refined is None or (c.source is not None and (
        int(scorer.claimed[c.source].sum()) - c.source_claims > _REREFINE_FRACTION * max(len(c.source), 1)))


def _visit(scorer: HypothesisScorer, name: str, c: _Candidate) -> _Visit:
    """Refine (or take the cached refinement of) ``c`` and evaluate both poses; changes nothing."""
    fresh = _stale(scorer, c)
    refined, source = scorer.refine(name, c.hypothesis.world_from_object) if fresh else (c.refined, c.source)
    return _Visit(refined, source, fresh, scorer.evaluate(name, refined),
                  scorer.evaluate(name, c.hypothesis.world_from_object))


def best_this_round(
    scorer: HypothesisScorer, by_model: dict[str, list[_Candidate]], per_model: int | None = None,
    lazy: bool = True,
) -> tuple[Evaluation, str, np.ndarray] | None:
    """Refine guesses in order of their ranking score (points claimed so far discounted), at most
    ``per_model`` (default ``hypotheses_per_model``) distinct refined poses per model, until the
    ranking score falls below ``_LAZY_RATIO`` times the best acceptable refined score (with ``lazy``;
    otherwise until it falls below ``min_inliers``); that best one is returned.

    The next ``worker_threads`` candidates that the visit may reach are computed at once on threads
    (parallel_work; pure, the round changes no state they read) and then taken in ranking order
    exactly as one at a time: a candidate the sequential visit would not have reached is dropped
    (its refinement not cached), so the result does not depend on the number of threads.
    """
    p = scorer.params
    limit = per_model or p.hypotheses_per_model
    pool = []
    for name, candidates in by_model.items():
        for c in candidates:
            claims = _RANKING_POINT_STRIDE * int(scorer.claimed[c.inliers].sum())
            pool.append((c.rank_score - claims, name, c))
    pool.sort(key=lambda e: -e[0])
    seen: dict[str, list[np.ndarray]] = {name: [] for name in by_model}
    attempts: dict[str, int] = dict.fromkeys(by_model, 0)
    best: tuple[Evaluation, str, np.ndarray] | None = None

    def stops(estimate: float) -> bool:
        return estimate < p.min_inliers or (lazy and best is not None and estimate < _LAZY_RATIO * best[0].score)

    def skipped(name: str) -> bool:
        return len(seen[name]) >= limit or attempts[name] >= _MAX_ATTEMPTS_PER_K * limit

    i = 0
    while i < len(pool):
        batch = []
        for estimate, name, c in pool[i:]:
            if stops(estimate) or len(batch) == p.worker_threads:
                break
            if not skipped(name):
                batch.append(c)
        visits = dict(zip(map(id, batch), ordered_map(lambda c: _visit(scorer, c.hypothesis.name, c), batch,
                                                      p.worker_threads), strict=True))
        while i < len(pool):
            estimate, name, c = pool[i]
            if stops(estimate):
                return best
            if skipped(name):
                i += 1
                continue
            if id(c) not in visits:
                break  # beyond this batch: compute the next one with the state as it is now
            i += 1
            v = visits[id(c)]
            attempts[name] += 1
            if v.fresh:
                c.refined, c.source = v.refined, v.source
                c.source_claims = int(scorer.claimed[c.source].sum())
            pose = v.refined
            # A pose within 3 mm and 3 degrees of one seen is not a new distinct pose (it does not
            # count towards per_model), but its score still competes: 2.5 mm along a can's axis can
            # move both its caps onto the seen ends.
            if not _is_duplicate(scorer.models[name].model, pose, seen[name]):
                seen[name].append(pose)
            ev = v.evaluation
            # ICP can slide a partly seen object into a neighbour's points: keep the guess if it scores better.
            if v.initial.score > ev.score:
                ev, pose = v.initial, c.hypothesis.world_from_object
            if (scorer.is_acceptable(ev, name) and (best is None or ev.score > best[0].score)
                    and scorer.rests_above_table(name, pose)):
                best = (ev, name, pose)
    return best


def select_objects(
    scorer: HypothesisScorer, hypotheses: list[Hypothesis], max_objects: int | None = None
) -> list[Selected]:
    """Greedy hypothesis selection (see module docstring); returns the accepted objects in order."""
    by_model = _rank(scorer, hypotheses)
    for name, candidates in by_model.items():
        scorer.candidates.setdefault(name, []).extend(candidates)
    limit = len(scorer.accepted) + (max_objects if max_objects is not None else len(by_model))
    while by_model and len(scorer.accepted) < limit:
        best = best_this_round(scorer, by_model)
        if best is None:
            break
        ev, name, pose = best
        scorer.accept(name, pose, ev)
        del by_model[name]
    return scorer.accepted
