import numpy as np
import pytest

from od_grasp_planner.object_catalogue import CatalogueError, parse_catalogue


def test_default_catalogue_has_the_six_paper_objects(catalogue):
    assert catalogue.names == ["wangwang", "weiquan", "binggan", "leshi", "mofang", "dingshuji"]
    leshi = catalogue.get("leshi")
    assert leshi.shape == "cylinder" and leshi.radius == pytest.approx(0.033)
    assert np.allclose(leshi.half_extents, (0.033, 0.033, 0.103))
    box = catalogue.get("dingshuji")
    assert np.allclose(box.size, (0.06, 0.14, 0.06))
    assert np.allclose(box.main_axis, (0, 1, 0)) and box.is_elongated
    assert not catalogue.get("mofang").is_elongated
    assert catalogue.get("mofang").id == 5


def test_unknown_object_names_the_known_ones(catalogue):
    with pytest.raises(KeyError, match="known objects: wangwang"):
        catalogue.get("teapot")


def test_a_new_primitive_is_one_entry():
    cat = parse_catalogue({"objects": [{"name": "can", "id": 9, "shape": "cylinder", "radius": 0.03, "height": 0.1,
                                        "mass": 0.2, "friction": 0.8}]})
    assert cat.get("can").height == pytest.approx(0.1)


def test_every_problem_is_listed_at_once():
    with pytest.raises(CatalogueError) as err:
        parse_catalogue({"objects": [
            {"name": "a", "id": 1, "shape": "cone", "mass": 1, "friction": 1},
            {"name": "b", "id": 1, "shape": "box", "size": [0.1, -1, 0.1], "mass": 0, "friction": 1},
        ]})
    text = str(err.value)
    assert "'shape' must be one of" in text and "'size' must be three positive" in text and "'mass'" in text


def test_empty_or_malformed_document():
    with pytest.raises(CatalogueError, match="non-empty list"):
        parse_catalogue({"objects": []})
    with pytest.raises(CatalogueError):
        parse_catalogue("not a mapping")
