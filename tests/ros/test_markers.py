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


def test_markers_are_built_only_for_a_subscriber_and_reach_a_late_one(catalogue, client_node):
    """PlanPublisher draws nothing while /od/markers has no subscriber (the CPU it costs went to
    planning), then the newest plan's markers reach one that subscribes later, as if latched."""
    import threading

    from visualization_msgs.msg import MarkerArray

    from od_grasp_planner.plan_types import TablePlan
    from od_grasp_planner.ros.plan_publisher import PlanPublisher
    from od_grasp_planner.ros.qos import LATCHED
    from od_interfaces_py.msg import GraspPlan

    node = client_node
    publisher = PlanPublisher(node, catalogue, lambda: 10)
    drawn = []
    original = publisher._draw
    publisher._draw = lambda *a: (drawn.append(a[1]), original(*a))
    try:
        scene = Scene([SceneObject(catalogue.names[0], np.array([0.6, 0, 0.05, 0, 0, 0, 1.0]))])
        plans = [TablePlan("od", False, f"plan {k}", scene.names) for k in range(2)]
        for plan in plans:
            publisher.publish(GraspPlan(method="od"), scene, plan, True)
        import time

        time.sleep(0.6)  # more than two polls (MARKER_POLL_S) with nobody listening
        assert drawn == [] and publisher.marker_pub.get_subscription_count() == 0
        got = threading.Event()
        received = []
        node.create_subscription(MarkerArray, "/od/markers", lambda m: (received.append(m), got.set()), LATCHED)
        assert got.wait(10.0), "the late subscriber got no markers"
        assert drawn[-1] is plans[-1] and all(p is plans[-1] for p in drawn)
        assert {m.ns for m in received[-1].markers} >= {"objects"}
    finally:
        publisher.close()
