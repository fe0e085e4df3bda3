"""The OD and GR planning pipelines and the od-plan command line."""

import json
from dataclasses import replace

import numpy as np
import pytest

from od_grasp_planner import planning_cli
from od_grasp_planner.configuration_planning import ConfigurationParams
from od_grasp_planner.outcomes import ErrorCode, InvalidInput
from od_grasp_planner.pipeline import PlannerContext, PlannerParams, plan_table
from od_grasp_planner.robot_description import HOME_JOINTS
from od_grasp_planner.scene_files import Scene, SceneObject, load_scene_file, parse_scene_text
from tests.conftest import published_scene_files

# A cube standing on the long box (lying flat), and a free cylinder.
STACK = """dingshuji 0.62 0.0 0.05 0 0 0 1
mofang 0.62 0.0 0.11 0 0 0 1
leshi 0.70 -0.10 0.123 0 0 0 1
"""


@pytest.fixture(scope="module")
def context():
    fast = ConfigurationParams(planning_check_budget=10_000)
    return PlannerContext.create(params=PlannerParams(configuration=fast))


def test_od_takes_the_supported_object_before_its_support(context):
    scene = parse_scene_text(STACK, context.catalogue)
    plan = plan_table(scene, "od", HOME_JOINTS, context)
    assert plan.success, plan.reason
    order = plan.order
    assert order.index("mofang") < order.index("dingshuji")
    i, j = scene.names.index("dingshuji"), scene.names.index("mofang")
    assert plan.matrix[i, j] > plan.matrix[j, i]
    assert plan.candidate.object_name != "dingshuji"
    assert plan.trials >= 1 and plan.pick.q_pregrasp.shape == (6,)
    assert plan.code == ErrorCode.NONE and set(plan.pick.motions) == {"pregrasp", "approach"}
    pre, approach = plan.pick.motions["pregrasp"], plan.pick.motions["approach"]
    np.testing.assert_allclose(pre.end, plan.pick.q_pregrasp)
    np.testing.assert_allclose(approach.start, pre.end)  # each motion starts where the previous one ends
    assert pre.speed_fraction == context.params.motion.speed_fraction
    assert set(plan.timings_s) == {"candidates", "obstruction", "order", "configuration", "total"}


def test_gr_has_no_order_but_a_grasp(context):
    plan = plan_table(parse_scene_text(STACK, context.catalogue), "gr", HOME_JOINTS, context)
    assert plan.success and plan.matrix is None and plan.order == []


def test_bad_requests(context):
    scene = parse_scene_text(STACK, context.catalogue)
    cases = [(("best", HOME_JOINTS, scene), ErrorCode.INVALID_REQUEST, "unknown method"),
             (("od", np.full(6, np.nan), scene), ErrorCode.INVALID_START_STATE, "6 finite"),
             (("od", HOME_JOINTS[:5], scene), ErrorCode.INVALID_START_STATE, "6 finite"),
             (("od", HOME_JOINTS, Scene([SceneObject("teapot", np.array([0.6, 0, 0.1, 0, 0, 0, 1.0]))])),
              ErrorCode.UNKNOWN_OBJECT, "unknown object"),
             (("od", HOME_JOINTS, Scene([SceneObject("leshi", np.array([np.nan, 0, 0.1, 0, 0, 0, 1.0]))])),
              ErrorCode.INVALID_POSE, "non-finite")]
    for (method, start, table), code, words in cases:
        with pytest.raises(InvalidInput, match=words) as refused:
            plan_table(table, method, start, context)
        assert refused.value.code == code
    empty = plan_table(Scene(), "od", HOME_JOINTS, context)
    assert not empty.success and empty.code == ErrorCode.NO_OBJECTS and "no objects" in empty.reason


def test_excluded_grasps_are_not_tried_again(context):
    scene = parse_scene_text(STACK, context.catalogue)
    first = plan_table(scene, "gr", HOME_JOINTS, context)
    again = plan_table(scene, "gr", HOME_JOINTS, context,
                       excluded_grasps={(first.candidate.object_name, first.candidate.grasp_id)})
    assert (again.candidate.object_name, again.candidate.grasp_id) != (first.candidate.object_name,
                                                                       first.candidate.grasp_id)


def test_od_plan_json(tmp_path, capsys):
    path = tmp_path / "stack.txt"
    path.write_text(STACK)
    assert planning_cli.main([str(path), "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert set(doc) >= {"method", "objects", "obstruction_matrix", "order", "order_cost", "order_optimal", "grasp",
                        "timings_s"}
    assert doc["obstruction_matrix"]["names"] == ["dingshuji", "mofang", "leshi"]
    values = doc["obstruction_matrix"]["values"]
    assert len(values) == 3 and all(len(r) == 3 for r in values)
    assert doc["grasp"]["object"] in doc["order"] and len(doc["grasp"]["tip_pose"]) == 7
    assert len(doc["grasp"]["joints"]) == 6 and doc["grasp"]["trials"] >= 1
    assert set(doc["timings_s"]) == {"candidates", "obstruction", "order", "configuration"}


@pytest.mark.parametrize("text, where", [
    ("leshi 1 2\n", ":1:"),
    ("leshi 0.6 0 0.1 0 0 0 1\nbanana 0 0 0 0 0 0 1\n", ":2:"),
    ("leshi 0.6 0 0.1 0.5 0 0 1\n", "quaternion"),
])
def test_od_plan_bad_input_exits_2_with_one_line(tmp_path, capsys, text, where):
    path = tmp_path / "bad.txt"
    path.write_text(text)
    assert planning_cli.main([str(path)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and str(path) in err and where in err


@pytest.mark.slow
@pytest.mark.parametrize("n", [3, 4])
def test_every_published_scene_plans(context, n):
    quick = replace(context, params=PlannerParams(configuration=ConfigurationParams(planning_check_budget=8_000,
                                                                                    max_trials=20)))
    found = 0
    for path in published_scene_files(n):
        scene = load_scene_file(path, context.catalogue)
        plan = plan_table(scene, "od", HOME_JOINTS, quick)
        assert plan.matrix.shape == (n, n + 1) and np.all(np.isfinite(plan.matrix)), path
        assert sorted(plan.order) == sorted(scene.names)
        found += plan.success
    assert found >= 45, f"only {found} of 50 published {n}-object scenes got a grasp"


def test_pads_that_would_close_on_the_support_are_not_tried(context):
    from od_grasp_planner.candidates import closing_region_clear, select_candidates

    # mofang (6 cm cube, bottom at z = 0.185) stands on binggan (a can of radius 3.5 cm). The pads
    # reach 35 mm beyond the tip: a top grasp with the tip at the cube's centre squeezes the can's
    # rim too; one 3 cm higher does not.
    scene = parse_scene_text("binggan 0.60 0.0 0.1025 0 0 0 1\nmofang 0.60 0.0 0.215 0 0 0 1\n", context.catalogue)
    cands = [c for c in select_candidates(scene, context.catalogue, context.database) if c.object_name == "mofang"]
    clear = closing_region_clear(cands, scene, context.catalogue)
    z = np.array([c.world_from_grasp[2, 3] for c in cands])
    top = np.array([c.approach[2] < -0.99 for c in cands])
    assert (top & (z < 0.22)).any() and (top & (z > 0.24)).any()
    assert not clear[top & (z < 0.22)].any()
    assert clear[top & (z > 0.24)].all()
    assert not clear[z < 0.19].any()  # every grasp below the cube's centre line reaches the can


def test_a_cans_turn_about_its_axis_does_not_change_its_candidates(context):
    from od_grasp_planner.candidates import select_candidates
    from od_grasp_planner.transforms import matrix_to_quaternion, rotation_about_axis

    lying = rotation_about_axis(np.array([1.0, 0.0, 0.0]), np.pi / 2)  # axis along world -y
    poses = []
    for turn in (0.0, 0.7, 2.1):
        r = lying @ rotation_about_axis(np.array([0.0, 0.0, 1.0]), turn)
        poses.append(np.concatenate([[0.62, 0.0, 0.043], matrix_to_quaternion(r)]))
    sets = []
    for pose in poses:
        cands = select_candidates(Scene([SceneObject("weiquan", pose)]), context.catalogue, context.database)
        sets.append(np.stack([c.world_from_grasp for c in cands]))
    assert all(s.shape == sets[0].shape and np.allclose(s, sets[0], atol=1e-9) for s in sets[1:])
    closing = sets[0][:, :3, 1]
    assert np.any(np.abs(closing[:, 2]) < 1e-6)  # fingers closing horizontally across the lying can
