"""RViz markers on bare messages."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("rclpy")

from od_grasp_planner.plan_types import GraspCandidate  # noqa: E402
from od_grasp_planner.ros.markers import obstruction_colour, plan_markers  # noqa: E402
from od_grasp_planner.scene_files import Scene, SceneObject  # noqa: E402
from od_grasp_planner.transforms import pose_to_matrix  # noqa: E402

pytestmark = pytest.mark.ros


def test_colour_runs_from_green_to_red():
    free, half, full = obstruction_colour(0.0), obstruction_colour(0.5), obstruction_colour(3.0)
    assert (free.r, free.g) == (0.0, 1.0) and (full.r, full.g) == (1.0, 0.0)
    assert half.r == pytest.approx(0.5) and half.g == pytest.approx(0.5)


def test_markers_for_objects_candidates_and_the_chosen_grasp(catalogue):
    from visualization_msgs.msg import Marker

    names = catalogue.names[:2]
    scene = Scene([SceneObject(n, np.array([0.6 + 0.1 * i, 0, 0.05, 0, 0, 0, 1.0])) for i, n in enumerate(names)])
    grasp = pose_to_matrix(np.array([0.6, 0, 0.1, 0, 0.7071068, 0, 0.7071068]))  # approach = world -z
    candidates = [GraspCandidate(names[0], k, grasp, 0.06, obstruction=0.2 * k) for k in range(4)]
    out = plan_markers(scene, catalogue, candidates, candidates[0], max_candidates=3).markers
    assert out[0].action == Marker.DELETEALL
    objects = [m for m in out if m.ns == "objects"]
    assert len(objects) == 2 and objects[0].scale.z == pytest.approx(catalogue.get(names[0]).size[2])
    arrows = [m for m in out if m.ns == "candidates"]
    assert len(arrows) == 3  # capped
    tail, tip = arrows[0].points
    assert tip.z == pytest.approx(0.1) and tail.z == pytest.approx(0.1 + candidates[0].approach_distance_m)
    assert arrows[2].color.r > arrows[1].color.r > arrows[0].color.r  # more obstructed, redder
    chosen = [m for m in out if m.ns == "chosen"]
    assert len(chosen) == 3 and chosen[0].type == Marker.ARROW
    pads_y = sorted(m.pose.position.y for m in chosen[1:])
    assert pads_y[1] - pads_y[0] == pytest.approx(0.06, abs=1e-6)
