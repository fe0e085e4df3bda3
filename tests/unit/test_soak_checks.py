from od_grasp_sim.soak_checks import goal_problems


def test_a_matching_result_has_no_problem():
    assert goal_problems(["a", "b", "c"], ["a", "b"], ["c"], True, [], True) == []
    assert goal_problems(["a", "b"], ["a"], [], False, ["b"], True) == []
    assert goal_problems(["a", "b"], ["a"], [], False, None, False) == []  # the sim restarted: consistency only


def test_results_that_disagree_with_ground_truth():
    assert goal_problems(["a", "b"], [], [], True, ["a", "b"], True) == ["reported cleared but ground truth shows "
                                                                          "['a', 'b']"]
    assert goal_problems(["a", "b"], ["a", "b"], ["a"], True, [], True) == []  # a moved 10 cm (fallen), then picked
    assert goal_problems(["a"], ["a"], [], True, ["a"], True) == [
        "reported picked but still on the table: ['a']", "reported cleared but ground truth shows ['a']"]
    assert goal_problems(["a", "b"], ["a"], [], False, [], True) == [
        "left the table without being reported picked or fallen: ['b']"]
    assert goal_problems(["a", "b"], ["a"], [], False, [], False) == []  # cancelled with b in the hand
    assert goal_problems(["a"], ["x"], [], False, None, False) == ["reported objects that were not on the table: ['x']"]


def test_success_after_the_simulator_was_restarted_is_a_problem():
    """Seen in the 200-goal soak: sim_node killed mid-goal and restarted before the motion's deadline;
    the loop went on in the new, empty world and reported 'table cleared: 0 picked, 1 fallen'."""
    assert goal_problems(["a"], [], ["a"], True, None, False) == [
        "reported cleared although the simulator was restarted during the goal (its table is gone)"]
