"""The soak's memory figures are per process incarnation: a restarted node starts a new baseline."""

import os

from od_grasp_sim.soak_memory import MemoryLog, rss_kib


def test_growth_is_measured_from_the_warm_up_of_each_incarnation():
    log = MemoryLog(warmup_goals=2, min_goals=2, window=1)
    for kib in (100, 200, 210, 220):  # warm-up: 100 -> 200; then +10 %
        log.sample("planner_node", 11, kib)
    for kib in (300, 300, 300):  # restarted: too short for a figure
        log.sample("planner_node", 12, kib)
    log.sample("planner_node", 13, None)  # gone: ignored
    report = log.report()["planner_node"]
    assert [r["pid"] for r in report] == [11, 12]
    assert report[0] == {"pid": 11, "goals": 4, "baseline_kib": 200, "last_kib": 220, "peak_kib": 220,
                         "growth_percent": 10.0}
    assert report[1]["growth_percent"] is None
    assert log.growth_percent() == {"planner_node": 10.0}


def test_rss_of_this_process_and_of_none():
    assert rss_kib(os.getpid()) > 0
    assert rss_kib(2**22 + 12345) is None


def test_windows_of_medians_keep_one_swing_from_deciding():
    log = MemoryLog(warmup_goals=1, min_goals=6, window=3)
    for kib in (100, 130, 100, 100, 100, 70, 100):  # one high and one low sample: no growth
        log.sample("sim_node", 5, kib)
    assert log.report()["sim_node"][0]["growth_percent"] == 0.0 and log.growth_percent() == {"sim_node": 0.0}
