"""What changed on the table between two observations, and what an observation cannot show.

Fallen-object rule (per the authors' evaluation): an object other than the one being picked is
fallen when, between two observations, it is no longer seen on the table, left the table region
(inside x 0.5..0.8 m, |y| <= 0.15 m before and outside it after), dropped more than 1 cm in z,
or moved more than 0.10 m in x or y. The clear-table loop applies it after every cycle, the fall
predictor to its simulated picks. Poses: scene_files.Scene, metres, world frame.

Relabelled objects: on perceived observations an object can vanish under one name while an object
of a name not seen before appears where it was (two confusable models, e.g. the cube and the long
box sharing a 6 cm face, swap from one frame to the next). An object of ``before`` that is not seen
``after`` is matched to an object that appeared (a name not in ``before``) within
RELABEL_XY_M in x-y and RELABEL_Z_M in z of it, nearest first, one to one; a matched object is
the same physical object seen under another name: not fallen, unless it left the table region
(its centre may shift by up to the models' size difference, so the drop and move tests do not
apply). Ground-truth observations never change names, so for them the rule is the authors'.
"""

from __future__ import annotations

import numpy as np

from od_grasp_planner.scene_files import Scene

FALLEN_X_RANGE_M = (0.5, 0.8)
FALLEN_Y_LIMIT_M = 0.15
FALLEN_DROP_Z_M = 0.01
FALLEN_MOVE_XY_M = 0.10
RELABEL_XY_M = 0.05
RELABEL_Z_M = 0.05


def with_hidden(now: Scene, before: Scene, leave_out: str = "") -> Scene:
    """``now`` plus the objects of ``before`` it does not show (except ``leave_out``), at their
    ``before`` poses, and ``before``'s unknown boxes.

    For the motions planned on an observation taken with the arm in view (the carry after the
    lift, the way home after a failed grasp): an object the arm hides from the camera is still
    there, and a path planned without it sweeps it off the table. Kept where it was last seen is
    the conservative guess; one that really fell is only a phantom obstacle for one motion.
    """
    seen = set(now.names)
    hidden = [o for o in before.objects if o.name not in seen and o.name != leave_out]
    return Scene([*now.objects, *hidden], [*now.unknown, *before.unknown])


def matches_prediction(observed: Scene, predicted: Scene, tolerance_m: float) -> bool:
    """True when ``observed`` holds exactly the objects of ``predicted``, each within
    ``tolerance_m`` metres (Euclidean, position) of its predicted pose."""
    if sorted(observed.names) != sorted(predicted.names):
        return False
    where = {o.name: o.pose for o in predicted.objects}
    return all(np.linalg.norm(o.pose[:3] - where[o.name][:3]) <= tolerance_m for o in observed.objects)


def _in_fallen_region(pose: np.ndarray) -> bool:
    return FALLEN_X_RANGE_M[0] <= pose[0] <= FALLEN_X_RANGE_M[1] and abs(pose[1]) <= FALLEN_Y_LIMIT_M


def relabelled(before: Scene, after: Scene, exclude: str | None = None) -> dict[str, str]:
    """{name in ``before`` -> name in ``after``} for objects seen under a new name (module docstring)."""
    names_before = set(before.names)
    appeared = [o for o in after.objects if o.name not in names_before]
    vanished = [o for o in before.objects if o.name != exclude and o.name not in set(after.names)]
    if not appeared or not vanished:
        return {}
    a = np.array([o.pose[:3] for o in appeared])
    v = np.array([o.pose[:3] for o in vanished])
    dxy = np.linalg.norm(v[:, None, :2] - a[None, :, :2], axis=2)
    close = (dxy <= RELABEL_XY_M) & (np.abs(v[:, None, 2] - a[None, :, 2]) <= RELABEL_Z_M)
    matches: dict[str, str] = {}
    used: set[int] = set()
    for i, j in sorted(zip(*np.nonzero(close), strict=True), key=lambda ij: dxy[ij]):
        if vanished[i].name not in matches and j not in used:
            matches[vanished[i].name] = appeared[j].name
            used.add(j)
    return matches


def fallen_objects(before: Scene, after: Scene, exclude: str | None = None) -> list[str]:
    """Objects of ``before`` (other than ``exclude``) that fell by the rule in the module docstring."""
    seen_after = {o.name: o.pose for o in after.objects}
    renamed = relabelled(before, after, exclude)
    fallen = []
    for obj in before.objects:
        if obj.name == exclude:
            continue
        if obj.name in renamed:
            if _in_fallen_region(obj.pose) and not _in_fallen_region(seen_after[renamed[obj.name]]):
                fallen.append(obj.name)
            continue
        pose = seen_after.get(obj.name)
        if pose is None:
            fallen.append(obj.name)
            continue
        left = _in_fallen_region(obj.pose) and not _in_fallen_region(pose)
        dropped = obj.pose[2] - pose[2] > FALLEN_DROP_Z_M
        moved = np.max(np.abs(pose[:2] - obj.pose[:2])) > FALLEN_MOVE_XY_M
        if left or dropped or moved:
            fallen.append(obj.name)
    return fallen
