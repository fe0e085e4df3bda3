"""Objects outside the catalogue (issue 18): primitive names, scene files, grasps, drops, a pick."""

from __future__ import annotations

import numpy as np
import pytest

from od_grasp_planner.grasp_database import GraspDatabase
from od_grasp_planner.object_catalogue import (
    CatalogueError,
    parse_catalogue,
    primitive_model,
    primitive_name,
)
from od_grasp_planner.scene_files import format_scene, load_scene_file, parse_scene_text
from tests.conftest import published_scene_files


def test_a_primitive_name_describes_its_model(catalogue):
    name = primitive_name("t9", "box", (45, 80, 120), 150)
    assert name == "unknown-t9-box-45x80x120mm-150g"
    model = catalogue.get(name)
    assert name in catalogue and name not in catalogue.names
    assert model.shape == "box" and np.allclose(model.size, [0.045, 0.080, 0.120]) and model.mass == 0.15
    cylinder = catalogue.get("unknown-p1-cylinder-50x60mm")
    assert (cylinder.shape, cylinder.radius, cylinder.height, cylinder.mass) == ("cylinder", 0.025, 0.06, 0.1)
    assert np.allclose(cylinder.half_extents, [0.025, 0.025, 0.03])


@pytest.mark.parametrize("name", ["unknown-t1-box-45x45mm", "unknown-t1-box-0x45x45mm", "unknown-T1-box-4x4x4mm",
                                  "unknown-t1-sphere-40mm", "unknown-t1-cylinder-50x60mm-0g",
                                  "unknown-t1-box-45x45x99999mm", "unknown_0", "unknown-t1-box-4x4x4mm-x"])
def test_malformed_primitive_names_are_unknown_objects(catalogue, name):
    assert primitive_model(name) is None and name not in catalogue
    with pytest.raises(KeyError, match="unknown object"):
        catalogue.get(name)


def test_catalogue_names_cannot_take_the_primitive_prefix():
    entry = {"name": "unknown-1-box-60x60x60mm", "id": 1, "shape": "box", "size": [0.06, 0.06, 0.06],
             "mass": 0.1, "friction": 1.0}
    with pytest.raises(CatalogueError, match="reserved"):
        parse_catalogue({"objects": [entry]})


def test_old_scene_files_parse_unchanged_and_a_primitive_line_round_trips(catalogue):
    for path in published_scene_files(3)[:10] + published_scene_files(4)[:10]:
        scene = load_scene_file(path, catalogue)
        assert all(n in catalogue.names for n in scene.names)
    text = "leshi 0.65 0.0 0.123 0 0 0 1\nunknown-t5-cylinder-80x110mm-250g 0.6 0.1 0.075 0 0 0 1\n"
    scene = parse_scene_text(text, catalogue)
    assert scene.names == ["leshi", "unknown-t5-cylinder-80x110mm-250g"]
    assert parse_scene_text(format_scene(scene), catalogue).names == scene.names
    with pytest.raises(ValueError, match="unknown object"):
        parse_scene_text("unknown-t5-cylinder-80mm 0.6 0.1 0.075 0 0 0 1\n", catalogue)


def test_grasps_of_a_primitive_are_generated_once_per_size_and_deterministic(catalogue, tmp_path):
    database = GraspDatabase({}, cache_dir=tmp_path)
    first = database.for_object("unknown-a-box-45x45x100mm-80g")
    again = GraspDatabase({}, cache_dir=tmp_path / "other").for_object("unknown-b-box-45x45x100mm")
    assert len(first) > 50 and first.object_name == "unknown-a-box-45x45x100mm-80g"
    assert again.object_name == "unknown-b-box-45x45x100mm"
    assert np.array_equal(first.object_from_grasp, again.object_from_grasp)
    assert database.for_object("unknown-c-box-45x45x100mm").object_from_grasp is first.object_from_grasp
    assert list(tmp_path.glob("primitive-box-45x45x100mm-*.npz"))


def test_drops_add_test_primitives_and_zero_draws_nothing_more(catalogue):
    from od_grasp_sim.bullet_world import BulletWorld
    from od_grasp_sim.scene_generation import UNKNOWN_TEST_OBJECTS, generate_scene

    with BulletWorld(catalogue, with_robot=False) as world:
        plain = generate_scene(world, 2, np.random.default_rng(4))
        again = generate_scene(world, 2, np.random.default_rng(4), unknown_objects=0)
        mixed = generate_scene(world, 2, np.random.default_rng(4), unknown_objects=2)
    assert format_scene(plain) == format_scene(again)
    assert len(mixed.objects) == 4
    assert sum(n in UNKNOWN_TEST_OBJECTS for n in mixed.names) == 2
    assert all(catalogue.get(n).mass not in (0.1,) for n in mixed.names if n in UNKNOWN_TEST_OBJECTS)


def test_a_primitive_is_an_object_of_its_own_in_the_obstruction_matrix(catalogue):
    from od_grasp_planner.obstruction_analysis import analyse_obstruction

    context_db = GraspDatabase.load(catalogue)
    from od_grasp_planner.candidates import select_candidates

    text = "mofang 0.62 0.06 0.05 0 0 0 1\nunknown-t5-cylinder-80x110mm-250g 0.62 -0.03 0.075 0 0 0 1\n"
    scene = parse_scene_text(text, catalogue)
    candidates = select_candidates(scene, catalogue, context_db)
    assert {c.object_name for c in candidates} == set(scene.names)
    report = analyse_obstruction(scene, catalogue, candidates)
    assert report.matrix.shape == (2, 3) and not np.any(report.matrix[:, 2])  # no unknown-obstacle column entries


@pytest.mark.slow
def test_od_picks_objects_outside_the_catalogue_in_simulation(catalogue):
    from od_grasp_planner.clear_table import clear_table
    from od_grasp_planner.in_process_planner import InProcessPlanner
    from od_grasp_planner.pipeline import PlannerContext
    from od_grasp_planner.robot_description import HOME_JOINTS
    from od_grasp_sim.bullet_world import BulletWorld
    from od_grasp_sim.execution import BulletBackend

    text = ("mofang 0.64 0.08 0.05 0 0 0 1\nunknown-t2-box-90x50x35mm-120g 0.62 -0.06 0.0375 0 0 0.3826834 0.9238795\n"
            "unknown-t4-cylinder-50x60mm-60g 0.70 0.0 0.05 0 0 0 1\n")
    world = BulletWorld(catalogue, seed=0)
    try:
        world.set_joint_positions(HOME_JOINTS)
        world.load_scene(parse_scene_text(text, catalogue))
        world.settle(max_s=1.0)
        result = clear_table(world.object_poses, BulletBackend(world), InProcessPlanner(PlannerContext.create()), "od")
        remaining = world.object_poses()
    finally:
        world.close()
    assert result.success, result.message
    assert sorted(result.picked) == sorted(parse_scene_text(text, catalogue).names) and not result.fallen
    assert not remaining.objects


def test_perception_reports_an_object_outside_the_catalogue_as_its_fitted_primitive(catalogue):
    from od_grasp_planner.object_catalogue import is_primitive_name
    from od_grasp_sim.bullet_world import BulletWorld
    from od_grasp_sim.sim_config import load_sim_config
    from od_perception.perception_params import PerceptionParams
    from od_perception.pose_estimation import estimate_objects

    text = "leshi 0.62 0.08 0.123 0 0 0 1\nunknown-t5-cylinder-80x110mm-250g 0.66 -0.05 0.075 0 0 0 1\n"
    with BulletWorld(catalogue, with_robot=False) as world:
        world.load_scene(parse_scene_text(text, catalogue))
        world.settle(max_s=1.0)
        truth = world.object_poses()
        frame = load_sim_config().make_camera().capture(world.client)
    result = estimate_objects(frame.points_world, catalogue, PerceptionParams(unknown_fit_primitives=True), seed=0)
    by_kind = {is_primitive_name(o.name): o for o in result.objects}
    assert sorted(o.name.startswith("unknown-") for o in result.objects) == [False, True], result.objects
    assert by_kind[False].name == "leshi"
    fitted = catalogue.get(by_kind[True].name)
    assert fitted.shape == "cylinder" and abs(fitted.radius - 0.040) <= 0.003 and abs(fitted.height - 0.110) <= 0.003
    true_centre = truth.get("unknown-t5-cylinder-80x110mm-250g").pose[:3]
    assert np.linalg.norm(by_kind[True].pose[:3] - true_centre) < 0.005
    assert by_kind[True].id == 0 and not result.unknown


def _visible(catalogue, placements):
    """Camera-facing model samples and normals of catalogue objects at (name, 4x4) placements."""
    from od_grasp_planner.object_catalogue import Catalogue
    from od_perception.object_models import model_clouds

    clouds = model_clouds(Catalogue([catalogue.get(name) for name, _ in placements]))
    camera = np.array([0.25, 0.0, 0.85])
    parts = [clouds[name].visible_samples(pose, camera) for name, pose in placements]
    pts, nrm = np.vstack([p for p, _ in parts]), np.vstack([n for _, n in parts])
    keep = pts[:, 2] > 0.026  # the table's margin is cut away
    return pts[keep], nrm[keep]


def test_a_pile_of_catalogue_objects_is_not_fitted_as_one_primitive(catalogue):
    from od_grasp_planner.transforms import make_transform
    from od_perception.cloud_preprocessing import TablePlane
    from od_perception.primitive_fitting import PrimitiveFit, PrimitiveFitParams, fit_primitive
    from od_perception.unknown_objects import _fit_one_object, has_ledge

    table = TablePlane(np.array([0.0, 0.0, 1.0]), -0.02, 0)
    params = PrimitiveFitParams()
    # The cube on the thin can: one 60 x 60 x 195 mm box to fit_primitive, but the can's side lies
    # 7-19 mm inside that box's faces.
    tower = [("weiquan", make_transform(translation=np.array([0.65, 0.0, 0.02 + 0.0675]))),
             ("mofang", make_transform(translation=np.array([0.65, 0.0, 0.02 + 0.135 + 0.03])))]
    pts, nrm = _visible(catalogue, tower)
    fused = fit_primitive(pts, table.normal, table.offset, params)
    assert fused is not None and fused.shape == "box" and fused.size_mm[-1] > 180
    assert _fit_one_object(pts, nrm, table, params, catalogue, 0.004) is None
    # A can standing on the lying long box, as one 46 x 195 mm cylinder from the table up: the box's
    # top beside the can faces up 6 cm above the table, far below the top; the can alone has no ledge.
    as_one = PrimitiveFit("cylinder", (46, 195), np.array([0.65, 0.04, 0.02 + 0.0975, 0, 0, 0, 1.0]), 0.0, 0.0, 0)
    on_box = [("dingshuji", make_transform(translation=np.array([0.65, 0.0, 0.02 + 0.03]))),
              ("weiquan", make_transform(translation=np.array([0.65, 0.04, 0.02 + 0.06 + 0.0675])))]
    pts, nrm = _visible(catalogue, on_box)
    assert has_ledge(pts, nrm, as_one, table)
    can = PrimitiveFit("cylinder", (46, 135), np.array([0.65, 0.04, 0.02 + 0.0675, 0, 0, 0, 1.0]), 0.0, 0.0, 0)
    pts, nrm = _visible(catalogue, on_box[1:])
    assert not has_ledge(pts, nrm, can, table)
    # One object outside the catalogue is still fitted.
    single = "unknown-t1-box-45x45x100mm-80g"
    pts, nrm = _visible(catalogue, [(single, make_transform(translation=np.array([0.65, 0.0, 0.02 + 0.05])))])
    kept = _fit_one_object(pts, nrm, table, params, catalogue, 0.004)
    assert kept is not None and kept.shape == "box" and not has_ledge(pts, nrm, kept, table)
