"""perception_node on bad clouds: each gives a warning naming the problem and an empty result
(unreadable: nothing published), and the node serves the next cloud."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("rclpy")

from sensor_msgs.msg import PointCloud2, PointField  # noqa: E402

from od_grasp_planner.object_catalogue import load_catalogue  # noqa: E402
from od_grasp_planner.ros import msg_conversions as mc  # noqa: E402
from od_grasp_planner.scene_files import Scene  # noqa: E402
from od_perception.pose_estimation import PerceptionStatus  # noqa: E402
from od_perception.ros.cloud_reading import CloudReadError, read_xyz  # noqa: E402
from od_perception.synthetic_clouds import CameraSpec, render_scene  # noqa: E402
from tests.unit.test_pose_estimation import _obj  # noqa: E402

pytestmark = pytest.mark.ros


def _cloud(points: np.ndarray, datatype=PointField.FLOAT64, order="zyx", extra=True) -> PointCloud2:
    """A cloud with x, y, z of ``datatype`` in ``order``, after a 4-byte 'intensity' field when ``extra``."""
    size = {PointField.FLOAT32: 4, PointField.FLOAT64: 8, PointField.INT16: 2}[datatype]
    fmt = {PointField.FLOAT32: "<f4", PointField.FLOAT64: "<f8", PointField.INT16: "<i2"}[datatype]
    start = 4 if extra else 0
    names = (["intensity"] if extra else []) + list(order)
    formats = (["<f4"] if extra else []) + [fmt] * 3
    offsets = ([0] if extra else []) + [start + size * i for i in range(3)]
    dtype = np.dtype({"names": names, "formats": formats, "offsets": offsets, "itemsize": start + 3 * size})
    data = np.zeros(len(points), dtype=dtype)
    for i, n in enumerate("xyz"):
        data[n] = points[:, i]
    msg = PointCloud2(height=1, width=len(points), point_step=dtype.itemsize, row_step=dtype.itemsize * len(points))
    msg.header.frame_id = "world"
    msg.fields = ([PointField(name="intensity", offset=0, datatype=PointField.FLOAT32, count=1)] if extra else []) + [
        PointField(name=n, offset=offsets[names.index(n)], datatype=datatype, count=1) for n in "xyz"]
    msg.data = data.tobytes()
    return msg


@pytest.fixture(scope="module")
def points():
    scene = Scene([_obj("mofang", (0.62, 0.05)), _obj("binggan", (0.70, -0.06))])
    return render_scene(scene, load_catalogue(), CameraSpec(noise_std_m=0.001), seed=1).points_world


@pytest.fixture
def node(ros_context):
    from od_perception.ros.perception_node import PerceptionNode

    node = PerceptionNode()
    node.published = []
    node.warnings = []
    node.objects_pub.publish = node.published.append
    logger = node.get_logger()
    warn = logger.warning
    node.get_logger = lambda: type("L", (), {"warning": lambda _s, m: (node.warnings.append(m), warn(m)),
                                             "info": lambda _s, m: logger.info(m)})()
    yield node
    node.destroy_node()


def test_fields_in_another_order_and_type_are_read(points):
    for datatype in (PointField.FLOAT64, PointField.FLOAT32):
        np.testing.assert_allclose(read_xyz(_cloud(points, datatype)), points, atol=1e-6)
    np.testing.assert_array_equal(read_xyz(mc.points_to_cloud(points)), points.astype(np.float32))
    with pytest.raises(CloudReadError, match="'x' is INT16"):
        read_xyz(_cloud(points, PointField.INT16))
    short = _cloud(points)
    short.data = short.data[:100]
    with pytest.raises(CloudReadError, match="bytes"):
        read_xyz(short)


def test_bad_clouds_give_empty_results_and_the_next_cloud_is_served(node, points):
    nan = np.full_like(points, np.nan)
    no_table = points[points[:, 2] > 0.03]
    cases = [
        (_cloud(points, PointField.INT16), None, "INT16"),
        (mc.points_to_cloud(nan), PerceptionStatus.NO_VALID_POINTS, "no valid points"),
        (_cloud(no_table), PerceptionStatus.NO_TABLE, "no table"),
    ]
    for msg, status, words in cases:
        node.warnings.clear()
        result = node._process(msg)
        assert (result.status if result is not None else None) == status
        assert any(words in w for w in node.warnings), node.warnings
        published = node.published.pop() if status is not None else None
        if published is not None:  # the status says "nothing could be seen", not "an empty table"
            assert published.objects == [] and published.status == int(status) != published.OK
            assert words in published.message and status.name in published.message
        assert node.published == []
    reps = -(-5_000_000 // len(points))
    big = (points[None] + np.random.default_rng(0).normal(0.0, 3e-4, (reps, 1, 3))).reshape(-1, 3)[:5_000_000]
    node.warnings.clear()
    result = node._process(mc.points_to_cloud(big))  # 5 million points: thinned, perceived, published
    assert result.status == PerceptionStatus.OK and any("max_workspace_points" in w for w in node.warnings)
    assert sorted(o.name for o in node.published.pop().objects) == ["binggan", "mofang"]
    result = node._process(_cloud(points))  # FLOAT64, z y x after another field: served
    assert result.status == PerceptionStatus.OK
    assert sorted(o.name for o in node.published[-1].objects) == ["binggan", "mofang"]
    assert node.published[-1].status == node.published[-1].OK and node.published[-1].message == ""


def test_every_perception_status_is_an_object_array_constant_of_the_same_number():
    from od_interfaces_py.msg import ObjectPoseArray
    from od_perception.ros.perception_node import status_constant

    for status in PerceptionStatus:
        assert status_constant(status) == getattr(ObjectPoseArray, status.name) == int(status)
    assert ObjectPoseArray().status == ObjectPoseArray.OK  # ground truth and old publishers: perceived
