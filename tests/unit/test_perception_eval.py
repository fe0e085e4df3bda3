"""od-perception-eval: JSON summary, renderer choice, argument errors."""

import json

import pytest

from od_grasp_sim.perception_eval_cli import main

KEYS = {"scenes", "objects", "identified", "false_ids", "unknown", "position_error_mm", "rotation_error_deg", "time_s"}


def test_synthetic_eval_json_summary(capsys):
    assert main(["--scenes", "2", "--seed", "1", "--objects", "4", "--renderer", "synthetic", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert KEYS <= set(out)
    assert out["renderer"] == "synthetic" and out["scenes"] == 2
    assert 0 < out["objects"] <= 8 and out["identified"] == out["objects"] and out["false_ids"] == 0
    assert out["position_error_mm"]["median"] < 5.0 and out["rotation_error_deg"]["median"] < 3.0
    assert set(out["time_s"]) == {"median", "p95"} and out["time_s"]["p95"] >= out["time_s"]["median"] > 0


def test_text_output(capsys):
    assert main(["--scenes", "1", "--objects", "2", "--renderer", "synthetic"]) == 0
    text = capsys.readouterr().out
    assert "identified" in text and "position_error_mm" in text


def test_bullet_renderer_one_scene_names_its_camera(capsys):
    pytest.importorskip("od_grasp_sim.scene_generation")
    assert main(["--scenes", "1", "--objects", "3", "--seed", "2", "--json", "--camera-model", "ideal"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["renderer"] == "bullet" and out["scenes"] == 1 and out["camera"]["model"] == "ideal"
    assert "noise" not in out["camera"]
    assert out["identified"] >= out["objects"] - 1 and out["false_ids"] == 0
    assert main(["--scenes", "1", "--objects", "3", "--seed", "2", "--json"]) == 0  # sim.yaml's camera
    out = json.loads(capsys.readouterr().out)
    assert out["camera"]["model"] == "kinect_v1" and out["camera"]["noise"]["axial_base_m"] == 0.0012


@pytest.mark.parametrize("argv", [["--scenes", "0"], ["--objects", "7"], ["--noise-std-m", "-1"],
                                  ["--noise-std-m", "0.001"], ["--second-view", "always", "--renderer", "synthetic"]])
def test_bad_arguments_exit_2(argv, capsys):
    assert main(argv) == 2
    assert "od-perception-eval" in capsys.readouterr().err
