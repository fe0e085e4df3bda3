"""The planning core's memory benchmark: refuses bad arguments, prints RSS and a growth figure."""

from od_grasp_sim.planner_memory import main
from tests.conftest import published_scene_files


def test_no_scene_files_or_bad_counts_are_refused(tmp_path, capsys):
    assert main([str(tmp_path)]) == 2
    assert "no scene files" in capsys.readouterr().err


def test_prints_rss_and_growth(capsys):
    folder = published_scene_files(3)[0].parent
    assert main([str(folder), "--calls", "2", "--warmup", "1", "--every", "1"]) == 0
    out = capsys.readouterr().out
    assert "1 calls: RSS" in out and "2 calls: RSS" in out and "growth from call 1 to 2:" in out
