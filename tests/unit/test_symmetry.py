"""Symmetry groups, rotation error modulo symmetry and canonical poses."""

import numpy as np
import pytest

from od_grasp_planner.object_catalogue import load_catalogue
from od_grasp_planner.transforms import rotation_about_axis, rpy_to_matrix
from od_perception.symmetry import (
    box_symmetry_rotations,
    canonical_rotation,
    rotation_error_modulo_symmetry,
)

X, Y, Z = np.eye(3)
CAT = load_catalogue()


def _random_rotation(rng):
    return rpy_to_matrix(*rng.uniform(-np.pi, np.pi, 3))


@pytest.mark.parametrize(
    ("half", "count"), [((0.03, 0.03, 0.03), 24), ((0.03, 0.07, 0.03), 8), ((0.01, 0.02, 0.03), 4)]
)
def test_box_symmetry_group_sizes_and_closure(half, count):
    syms = box_symmetry_rotations(np.array(half))
    assert len(syms) == count
    assert np.allclose(np.linalg.det(syms), 1.0)
    keys = {tuple(np.round(s).astype(int).ravel()) for s in syms}
    for a in syms:
        for b in syms:
            assert tuple(np.round(a @ b).astype(int).ravel()) in keys


def test_cylinder_error_ignores_spin_and_flip_but_not_tilt():
    model = CAT.get("leshi")
    rng = np.random.default_rng(0)
    r = _random_rotation(rng)
    spun = r @ rotation_about_axis(Z, 1.234)
    flipped = r @ rotation_about_axis(X, np.pi)
    assert rotation_error_modulo_symmetry(model, spun, r) < 1e-4
    assert rotation_error_modulo_symmetry(model, flipped, r) < 1e-4
    tilted = r @ rotation_about_axis(X, np.radians(10.0))
    assert rotation_error_modulo_symmetry(model, tilted, r) == pytest.approx(10.0, abs=1e-6)


def test_cube_error_is_zero_for_quarter_turns_and_true_angle_otherwise():
    cube = CAT.get("mofang")
    r = _random_rotation(np.random.default_rng(1))
    for axis in (X, Y, Z):
        assert rotation_error_modulo_symmetry(cube, r @ rotation_about_axis(axis, np.pi / 2), r) < 1e-4
    assert rotation_error_modulo_symmetry(cube, r @ rotation_about_axis(Z, np.radians(20)), r) == pytest.approx(20.0)
    # 45 degrees is the largest error about one face axis.
    assert rotation_error_modulo_symmetry(cube, r @ rotation_about_axis(Z, np.radians(60)), r) == pytest.approx(30.0)


def test_long_box_has_x_z_swap_but_not_x_y_swap():
    box = CAT.get("dingshuji")  # 0.06 x 0.14 x 0.06
    r = _random_rotation(np.random.default_rng(2))
    assert rotation_error_modulo_symmetry(box, r @ rotation_about_axis(Y, np.pi / 2), r) < 1e-4
    assert rotation_error_modulo_symmetry(box, r @ rotation_about_axis(Z, np.pi), r) < 1e-4
    assert rotation_error_modulo_symmetry(box, r @ rotation_about_axis(Z, np.pi / 2), r) == pytest.approx(90.0)


@pytest.mark.parametrize("name", [m.name for m in CAT])
def test_canonical_rotation_is_a_rotation_and_the_same_for_equivalent_poses(name):
    model = CAT.get(name)
    rng = np.random.default_rng(3)
    for _ in range(20):
        r = _random_rotation(rng)
        c = canonical_rotation(model, r)
        assert np.allclose(c @ c.T, np.eye(3), atol=1e-9) and np.linalg.det(c) == pytest.approx(1.0)
        assert rotation_error_modulo_symmetry(model, c, r) < 1e-4
        if model.shape == "cylinder":
            other = r @ rotation_about_axis(Z, rng.uniform(0, 2 * np.pi)) @ rotation_about_axis(X, np.pi)
            assert c[2, 2] >= 0.0  # axis points up
        else:
            syms = box_symmetry_rotations(np.asarray(model.half_extents))
            other = r @ syms[rng.integers(len(syms))]
        assert np.allclose(canonical_rotation(model, other), c, atol=1e-9)


def test_upright_cylinder_canonical_x_is_world_x():
    model = CAT.get("wangwang")
    flipped = rotation_about_axis(Y, np.pi) @ rotation_about_axis(Z, 0.7)
    assert np.allclose(canonical_rotation(model, flipped), np.eye(3), atol=1e-9)


def test_bad_rotation_shape_raises():
    with pytest.raises(ValueError, match="3x3"):
        rotation_error_modulo_symmetry(CAT.get("mofang"), np.eye(4), np.eye(3))
