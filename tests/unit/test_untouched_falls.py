"""untouched_falls: a benchmark fall that the table makes by itself is told from one it does not."""

from __future__ import annotations

import json
from dataclasses import replace

import pytest

from od_grasp_planner.object_catalogue import load_catalogue
from od_grasp_sim import scene_generation
from od_grasp_sim.untouched_falls import main, spec_from_record, untouched_falls


@pytest.fixture(scope="module")
def catalogue():
    return load_catalogue()


def test_records_give_back_the_scene_od_bench_ran():
    spec = spec_from_record({"scene": "random-5-12", "objects": 5, "generator": "zhao2021"})
    assert (spec.objects, spec.index, spec.generator, spec.unknown_objects, spec.path) == (5, 12, "zhao2021", 0, None)
    spec = spec_from_record({"scene": "random-catalogue-friction-3-u2-7", "objects": 3,
                             "generator": "catalogue-friction"})
    assert (spec.index, spec.generator, spec.unknown_objects) == (7, "catalogue-friction", 2)
    assert spec_from_record({"scene": "/x/4/9.txt", "objects": 4, "generator": ""}).path.name == "9.txt"


def test_a_pile_that_topples_by_itself_is_told_from_one_that_stands(catalogue, monkeypatch):
    """Drop 4 of seed 0 at N = 3 loses binggan within 1 s untouched when nothing checks that the
    pile is at rest; the default drop of the same seed stands."""
    unchecked = replace(scene_generation.drop_params_for("zhao2021"), rest_check_s=None)
    monkeypatch.setitem(scene_generation.GENERATORS, "unchecked", unchecked)
    toppling = {"scene": "random-unchecked-3-4", "objects": 3, "generator": "unchecked", "method": "od",
                "fallen_names": ["binggan"]}
    [fall] = untouched_falls(toppling, catalogue, seed=0, horizon_s=3.0)
    assert fall.name == "binggan" and fall.untouched_at_s is not None and fall.untouched_at_s <= 3.0
    standing = {"scene": "random-3-4", "objects": 3, "generator": "zhao2021", "method": "od",
                "fallen_names": ["binggan"]}
    assert [f.untouched_at_s for f in untouched_falls(standing, catalogue, seed=0, horizon_s=1.0)] == [None]
    assert untouched_falls({**standing, "fallen_names": []}, catalogue, seed=0) == []


def test_the_command_summarises_per_n_and_refuses_a_missing_directory(tmp_path, capsys):
    assert main([str(tmp_path)]) == 2
    record = {"scene": "random-3-4", "objects": 3, "generator": "zhao2021", "method": "gr", "fallen_names": ["binggan"]}
    (tmp_path / "runs.jsonl").write_text(json.dumps(record) + "\n")
    assert main([str(tmp_path), "--horizon-s", "0.5"]) == 0
    out = capsys.readouterr().out
    assert "gr random-3-4 binggan: stands" in out and "| 3 | gr | 1 | 0 |" in out
    assert main([str(tmp_path), "--horizon-s", "0"]) == 2


def test_a_malformed_runs_file_is_refused_naming_its_line(tmp_path, capsys):
    (tmp_path / "runs.jsonl").write_text('{"scene": "random-3-4", "objects": 3, "generator": "zhao2021", '
                                         '"method": "od", "fallen_names": []}\n{not json\n')
    assert main([str(tmp_path)]) == 2
    assert "runs.jsonl:2: not a run od-bench wrote" in capsys.readouterr().err
    (tmp_path / "runs.jsonl").write_text('{"scene": "random-3-4", "objects": 3, "generator": "nope", '
                                         '"method": "od", "fallen_names": ["leshi"]}\n')
    assert main([str(tmp_path)]) == 2
    assert "runs.jsonl:1:" in capsys.readouterr().err
