"""Model surface samples and exact primitive distances."""

import numpy as np
import pytest

from od_grasp_planner.object_catalogue import load_catalogue
from od_grasp_planner.transforms import make_transform
from od_perception.object_models import model_clouds, sample_model, signed_distance

CAT = load_catalogue()


@pytest.mark.parametrize("name", [m.name for m in CAT])
def test_samples_lie_on_the_surface_with_outward_unit_normals(name):
    cloud = sample_model(CAT.get(name), 0.004)
    assert np.abs(cloud.distance(cloud.points)).max() < 1e-9
    assert np.allclose(np.linalg.norm(cloud.normals, axis=1), 1.0)
    # Moving a sample outwards along its normal puts it outside by that much.
    assert np.allclose(signed_distance(cloud.model, cloud.points + 0.002 * cloud.normals), 0.002, atol=1e-9)
    nearest = np.sort(np.linalg.norm(cloud.points[:200, None] - cloud.points[None], axis=2), axis=1)[:, 1]
    assert np.median(nearest) == pytest.approx(0.004, rel=0.35)


def test_signed_distance_values():
    cyl = CAT.get("wangwang")  # r 0.032, h 0.09
    pts = np.array([[0, 0, 0], [0.05, 0, 0], [0, 0, 0.05], [0.042, 0, 0.055]])
    assert signed_distance(cyl, pts) == pytest.approx([-0.032, 0.018, 0.005, np.hypot(0.01, 0.01)])
    cube = CAT.get("mofang")
    assert signed_distance(cube, np.array([[0, 0, 0], [0.04, 0, 0]])) == pytest.approx([-0.03, 0.01])


def test_visible_samples_face_the_viewpoint_and_cache_is_reused():
    clouds = model_clouds(CAT, 0.004)
    assert model_clouds(CAT, 0.004) is clouds
    cube = clouds["mofang"]
    pose = make_transform(translation=np.array([0.65, 0.0, 0.05]))
    pts, nrm = cube.visible_samples(pose, np.array([0.65, 0.0, 1.0]))
    assert np.all(nrm[:, 2] > 0.99) and np.allclose(pts[:, 2], 0.08)
    with pytest.raises(ValueError, match="positive"):
        sample_model(CAT.get("mofang"), 0.0)
