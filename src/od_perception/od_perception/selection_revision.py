"""Second looks at the greedy selection (object_selection): conflicts and confusable cans.

- ``revise_conflicts``: each accepted object is re-scored in the context of all the others (their
  claimed points and volumes). One whose score falls below 0.9 of the score it was accepted with
  took points or space a later object explains better (a long can standing in for a short one by
  reaching into the box below it): it is selected again among its own and the unused models'
  guesses, and the better of the two stays.
- ``revise_confusable_pairs``: for accepted cans X at A and Y at B whose radii differ by less than
  ``radius_tolerance_m`` (only their lengths tell them apart), the best guesses of Y near A and of
  X near B are accepted in turn in the context of the others; the swap stays when the two scores
  sum to more than the current pair's. Greedy order can give the longer can a stack of two
  shorter ones and the shorter one the longer can's place.
- ``revise_splits``: an accepted object next to points nothing explains (at least
  ``unknown_min_points`` within 2 cm of its surface) may be standing in for two objects, e.g. the
  long can for a short can standing on a thicker one when the long can itself is not on the table.
  Each of the three unused models with the best guesses near it goes first in turn, the best
  second guess given it follows (in the context of the others); the best pair replaces it when
  their scores sum to more than its own.
- ``revise_substitutions``: each accepted object is compared, in the context of all the others,
  with the best acceptable guess of the unused models near it; the better one stays. Greedy
  order can accept a model for an object before the right model's guesses are visited with the
  claims as they end up (the long box for a cube whose far side is hidden, the short can for
  the thicker can under a cube), and no other revision compares an accepted object with a model
  nobody took.
"""

from __future__ import annotations

import itertools

import numpy as np

from od_grasp_planner.object_catalogue import ObjectModel
from od_perception.object_selection import HypothesisScorer, Selected, best_this_round
from od_perception.residual_explanation import unexplained_mask

_CONFLICT_RATIO = 0.9
_SWAP_RATIO = 0.8  # swapped guesses must rank at least this share of the pair's score to be tried
_SPLIT_NEAR_M = 0.02  # unexplained points this close to an accepted object's surface make it a split suspect
_SPLIT_FIRSTS = 3  # models whose best nearby guess is tried as the first of a split
_SUBSTITUTE_POSES_PER_MODEL = 4  # refined poses per unused model a substitution looks at


def revise_conflicts(scorer: HypothesisScorer) -> int:
    """Second look at each accepted object in the context of all the others.

    An object whose score, re-evaluated with every other accepted object's claims and volume,
    falls below ``_CONFLICT_RATIO`` of the score it was accepted with (it took points or space that
    a later object explains better, e.g. a long can standing in for a short one by reaching into the
    box below it) is selected again among its own and the unused models' guesses; the better of
    the two stays. Returns how many objects were replaced.
    """
    replaced = 0
    for i in range(len(scorer.accepted)):
        current = scorer.accepted.pop(i)
        scorer.recompute_claims()
        in_context = scorer.evaluate(current.name, current.world_from_object)
        keep = Selected(current.name, current.world_from_object, current.evaluation)
        if in_context.score < _CONFLICT_RATIO * current.evaluation.score:
            used = {s.name for s in scorer.accepted}
            pool = {n: c for n, c in scorer.candidates.items() if n not in used}
            best = best_this_round(scorer, pool)
            if best is not None and best[0].score > in_context.score:
                keep = Selected(best[1], best[2], best[0])
                replaced += keep.name != current.name or not np.allclose(keep.world_from_object,
                                                                         current.world_from_object)
        scorer.accepted.insert(i, keep)
        scorer.recompute_claims()
    return replaced


def _confusable(a: ObjectModel, b: ObjectModel, radius_tolerance_m: float) -> bool:
    """Two cans whose radii differ by less than the fitting tolerance, or two boxes with a face of
    the same size within it (only their lengths differ: a cube's face can stand for the end of a
    long box whose length is hidden, in a shadow or behind another object)."""
    if a.shape == b.shape == "cylinder":
        return abs(a.radius - b.radius) <= radius_tolerance_m
    if a.shape == b.shape == "box":
        faces_a = [sorted(pair) for pair in itertools.combinations(a.half_extents, 2)]
        faces_b = [sorted(pair) for pair in itertools.combinations(b.half_extents, 2)]
        return any(np.all(np.abs(np.subtract(fa, fb)) <= radius_tolerance_m / 2) for fa in faces_a for fb in faces_b)
    return False


def _best_rank_near(scorer: HypothesisScorer, name: str, centre: np.ndarray, radius_m: float) -> float:
    """Highest ranking score of model ``name``'s guesses within ``radius_m`` of ``centre`` (-inf if none)."""
    scores = [c.rank_score for c in scorer.candidates.get(name, [])
              if np.linalg.norm(c.hypothesis.world_from_object[:3, 3] - centre) <= radius_m]
    return max(scores, default=-np.inf)


def _best_near(scorer: HypothesisScorer, names: list[str], centre: np.ndarray, radius_m: float,
               per_model: int | None = None, lazy: bool = True) -> Selected | None:
    """The best acceptable guess among models ``names`` whose initial centre is within ``radius_m``
    (best_this_round's ``per_model`` and ``lazy``)."""
    pool = {n: [c for c in scorer.candidates.get(n, [])
                if np.linalg.norm(c.hypothesis.world_from_object[:3, 3] - centre) <= radius_m] for n in names}
    pool = {n: c for n, c in pool.items() if c}
    best = best_this_round(scorer, pool, per_model, lazy) if pool else None
    return Selected(best[1], best[2], best[0]) if best is not None else None


def revise_confusable_pairs(scorer: HypothesisScorer) -> int:
    """Try swapping the models of every pair of accepted cans of nearly equal radius.

    Greedy order can give the longer can a stack of two shorter ones (a short can standing on
    another) and the shorter one the longer can's place. For accepted cans X at A and Y at B, the
    best guesses of Y near A and of X near B (within half the longer can plus 2 cm) are accepted in
    turn in the context of all other accepted objects; the swap stays when the two scores sum to
    more than the current pair's, evaluated the same way. A pair is only tried when the swapped
    guesses' ranking scores reach 0.8 of the pair's accepted scores. Returns how many were swapped.
    """
    swapped = 0
    n = len(scorer.accepted)
    for i in range(n):
        for j in range(i + 1, n):
            a, b = scorer.accepted[i], scorer.accepted[j]
            ma, mb = scorer.models[a.name].model, scorer.models[b.name].model
            if not _confusable(ma, mb, scorer.params.radius_tolerance_m):
                continue
            reach = float(max(np.linalg.norm(ma.half_extents), np.linalg.norm(mb.half_extents))) + 0.02
            # Cheap bound first: the ranking scores of the swapped guesses (no ICP).
            bound = _best_rank_near(scorer, b.name, a.world_from_object[:3, 3], reach) + _best_rank_near(
                scorer, a.name, b.world_from_object[:3, 3], reach)
            if bound < _SWAP_RATIO * (a.evaluation.score + b.evaluation.score):
                continue
            others = [s for k, s in enumerate(scorer.accepted) if k not in (i, j)]
            totals, pairs = [], []
            for first, second in (((a.name, a), (b.name, b)), ((b.name, a), (a.name, b))):
                scorer.accepted = list(others)
                scorer.recompute_claims()
                chosen = []
                for name, place in (first, second):
                    if name == place.name:
                        sel = Selected(name, place.world_from_object, scorer.evaluate(name, place.world_from_object))
                    else:
                        sel = _best_near(scorer, [name], place.world_from_object[:3, 3], reach)
                    if sel is None:
                        break
                    scorer.accept(sel.name, sel.world_from_object, sel.evaluation)
                    chosen.append(sel)
                totals.append(sum(x.evaluation.score for x in chosen) if len(chosen) == 2 else -np.inf)
                pairs.append(chosen)
            keep = pairs[1] if totals[1] > totals[0] else [a, b]
            swapped += keep is pairs[1]
            scorer.accepted = others[:i] + [keep[0]] + others[i:j - 1] + [keep[1]] + others[j - 1:]
            scorer.recompute_claims()
    return swapped


def revise_splits(points: np.ndarray, scorer: HypothesisScorer) -> int:
    """Replace an accepted object by two unused models when they explain its region better.

    Only objects with at least ``unknown_min_points`` unexplained points within 2 cm of their
    surface are tried (a stand-in for two objects leaves the part it cannot cover). Guesses of
    unused models within half the object's diagonal plus 5 cm of its centre are considered: the
    best of each of the top three models goes first, the best other one given it second, in the
    context of all other accepted objects; the best pair stays when its scores sum to more than
    the object's own score in that context. Returns how many objects were split.
    """
    params = scorer.params
    split = 0
    i = 0
    free = unexplained_mask(points, scorer)  # the same until a split is accepted
    while i < len(scorer.accepted):
        current = scorer.accepted[i]
        t = current.world_from_object
        near = scorer.models[current.name].distance((points[free] - t[:3, 3]) @ t[:3, :3]) < _SPLIT_NEAR_M
        unused = [n for n in scorer.candidates if n not in {s.name for s in scorer.accepted}]
        if int(near.sum()) < params.unknown_min_points or len(unused) < 2:
            i += 1
            continue
        others = scorer.accepted[:i] + scorer.accepted[i + 1:]
        scorer.accepted = list(others)
        scorer.recompute_claims()
        own = scorer.evaluate(current.name, t).score
        reach = float(np.linalg.norm(scorer.models[current.name].model.half_extents)) + 0.05
        # Each unused model's best guess near it goes first in turn (greedy order alone would put
        # the thicker can on top of the stack, where the top cap says a can ends), then the best
        # second one given it.
        firsts = [f for f in (_best_near(scorer, [n], t[:3, 3], reach) for n in unused) if f is not None]
        chosen, best_total = [], -np.inf
        for first in sorted(firsts, key=lambda f: -f.evaluation.score)[:_SPLIT_FIRSTS]:
            scorer.accepted = [*others, first]
            scorer.recompute_claims()
            second = _best_near(scorer, [n for n in unused if n != first.name], t[:3, 3], reach)
            if second is not None and first.evaluation.score + second.evaluation.score > best_total:
                chosen, best_total = [first, second], first.evaluation.score + second.evaluation.score
        if chosen and best_total > own:
            scorer.accepted = others[:i] + chosen + others[i:]
            split += 1
            i += 2
            scorer.recompute_claims()
            free = unexplained_mask(points, scorer)
        else:
            scorer.accepted = others[:i] + [current] + others[i:]
            i += 1
        scorer.recompute_claims()
    return split


def revise_substitutions(scorer: HypothesisScorer) -> int:
    """Replace an accepted object by an unused model's guess that explains its place better.

    For each accepted object X (centre c, half diagonal r): with every other accepted object's
    claims and volume in place, X's own score is recomputed, and when the best ranking score of
    the unused models' guesses within r + 2 cm of c reaches ``_SWAP_RATIO`` of it (a cheap bound,
    no ICP), those guesses are selected among (object_selection.best_this_round, up to
    ``_SUBSTITUTE_POSES_PER_MODEL`` refined poses per model and without the lazy stop: a guess
    ranked low can refine to the best score, and a second look can afford more than the first
    round); the best one replaces X when it scores higher.
    Returns how many objects were replaced.
    """
    replaced = 0
    for i in range(len(scorer.accepted)):
        current = scorer.accepted[i]
        unused = [n for n in scorer.candidates if n not in {s.name for s in scorer.accepted}]
        if not unused:
            break
        centre = current.world_from_object[:3, 3]
        reach = float(np.linalg.norm(scorer.models[current.name].model.half_extents)) + 0.02
        others = scorer.accepted[:i] + scorer.accepted[i + 1:]
        scorer.accepted = list(others)
        scorer.recompute_claims()
        own = scorer.evaluate(current.name, current.world_from_object)
        keep = current
        if max(_best_rank_near(scorer, n, centre, reach) for n in unused) >= _SWAP_RATIO * own.score:
            best = _best_near(scorer, unused, centre, reach, _SUBSTITUTE_POSES_PER_MODEL, lazy=False)
            if best is not None and best.evaluation.score > own.score:
                keep = best
                replaced += 1
        scorer.accepted = others[:i] + [keep] + others[i:]
        scorer.recompute_claims()
    return replaced
