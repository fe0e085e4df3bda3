"""Grasp order search: the exact solver against brute force (n <= 9) and the previous branch and
bound (n <= 15), its bound, the gap of the anytime mode, greedy, validation."""

import itertools

import numpy as np
import pytest

from od_grasp_planner.order_search import BRUTE_FORCE_MAX_N, _Bounds, _split, order_cost, plan_order
from tests.unit import reference_order_search


def _brute_force(matrix: np.ndarray) -> float:
    """Minimum J over all n! orders, evaluated directly from the definition (vectorised over orders)."""
    n = matrix.shape[0]
    square = matrix[:, :n] * (1.0 - np.eye(n))
    perms = np.array(list(itertools.permutations(range(n))))
    costs = np.zeros(len(perms))
    for t in range(n):
        for s in range(t + 1, n):
            costs += square[perms[:, t], perms[:, s]]
    constant = matrix[:, n].sum() if matrix.shape[1] == n + 1 else 0.0
    return float(costs.min() + constant)


def _random_matrix(rng: np.random.Generator, n: int, density: float, unknown: bool = False) -> np.ndarray:
    m = rng.random((n, n)) * (rng.random((n, n)) < density)
    np.fill_diagonal(m, 0.0)
    if unknown:
        m = np.hstack([m, rng.random((n, 1))])
    return m


def test_order_cost_sums_the_upper_triangle_in_order():
    m = np.array([[0.0, 1.0, 2.0], [3.0, 0.0, 4.0], [5.0, 6.0, 0.0]])
    assert order_cost(m, [0, 1, 2]) == pytest.approx(1 + 2 + 4)
    assert order_cost(m, [2, 1, 0]) == pytest.approx(6 + 5 + 3)
    assert order_cost(m, [1, 0, 2]) == pytest.approx(3 + 4 + 2)


def test_unknown_column_adds_a_constant():
    m = np.array([[0.0, 1.0, 0.5], [0.0, 0.0, 0.25]])
    assert order_cost(m, [0, 1]) == pytest.approx(1.0 + 0.75)
    assert order_cost(m, [1, 0]) == pytest.approx(0.0 + 0.75)
    result = plan_order(m)
    assert result.order == [1, 0] and result.cost == pytest.approx(0.75) and result.optimal


def test_diagonal_is_ignored():
    m = np.array([[9.0, 1.0], [0.0, 9.0]])
    assert order_cost(m, [1, 0]) == 0.0
    assert plan_order(m).order == [1, 0]


@pytest.mark.parametrize("n", range(1, 10))
def test_exact_solver_matches_brute_force(n):
    rng = np.random.default_rng(100 + n)
    for trial in range(12 if n < 8 else 3):
        density = (0.3, 0.7, 1.0)[trial % 3]
        m = _random_matrix(rng, n, density, unknown=trial % 2 == 1)
        result = plan_order(m, time_limit_s=10.0)
        assert result.optimal
        assert sorted(result.order) == list(range(n))
        assert result.cost == pytest.approx(order_cost(m, result.order), abs=1e-12)
        assert result.cost == pytest.approx(_brute_force(m), abs=1e-9)


@pytest.mark.parametrize("n", range(2, 16))
def test_exact_solver_matches_the_previous_branch_and_bound(n):
    rng = np.random.default_rng(200 + n)
    for trial in range(6 if n <= 12 else 2):
        m = _random_matrix(rng, n, (0.4, 1.0)[trial % 2], unknown=trial % 3 == 0)
        result = plan_order(m, time_limit_s=10.0)
        reference = reference_order_search.plan_order(m, time_limit_s=10.0)
        assert result.optimal and reference.optimal
        assert result.cost == pytest.approx(reference.cost, abs=1e-9)
        assert result.lower_bound == result.cost and result.gap == 0.0


@pytest.mark.parametrize("n", [5, 9])
def test_the_reference_order_is_kept_among_equal_optima(n):
    # Zero matrix: every order costs 0; greedy gives 0..n-1, as the previous solver returned.
    assert plan_order(np.zeros((n, n))).order == list(range(n))
    rng = np.random.default_rng(n)
    for _ in range(20):  # sparse matrices have many ties; where greedy + swaps is optimal, it is the answer
        m = _random_matrix(rng, n, 0.15)
        reference = reference_order_search.plan_order(m, time_limit_s=10.0)
        start = reference_order_search._improve_by_swaps(m, reference_order_search.greedy_order(m))
        if order_cost(m, start) <= reference.cost + 1e-12:
            assert plan_order(m).order == reference.order == start


def test_child_bounds_never_exceed_the_best_completion():
    # Admissibility of h: f + row_R(j) + h(R without j) <= the cheapest order starting with j.
    rng = np.random.default_rng(11)
    n = 7
    perms = np.array(list(itertools.permutations(range(n))))
    for trial in range(10):
        square, _ = _split(_random_matrix(rng, n, (0.4, 1.0)[trial % 2]))
        costs = np.zeros(len(perms))
        for t in range(n):
            for s in range(t + 1, n):
                costs += square[perms[:, t], perms[:, s]]
        _step, child = _Bounds.of(square).layer_terms(np.zeros(1, dtype=np.int64), np.zeros(1), n)
        for j in range(n):
            assert child[0, j] <= costs[perms[:, 0] == j].min() + 1e-12


def test_brute_force_range_and_search_range_meet():
    rng = np.random.default_rng(5)
    for n in (BRUTE_FORCE_MAX_N, BRUTE_FORCE_MAX_N + 1):
        m = _random_matrix(rng, n, 1.0)
        assert plan_order(m).cost == pytest.approx(_brute_force(m), abs=1e-9)


def test_stopped_search_reports_a_valid_lower_bound_and_gap():
    rng = np.random.default_rng(9)
    m = _random_matrix(rng, 14, 1.0, unknown=True)
    exact = plan_order(m, time_limit_s=10.0)
    stopped = plan_order(m, time_limit_s=1e-9)  # stops after the first layer
    assert exact.optimal
    assert stopped.lower_bound <= exact.cost + 1e-9 <= stopped.cost + 2e-9
    assert stopped.gap == pytest.approx(0.0 if stopped.optimal else stopped.cost - stopped.lower_bound)
    big = plan_order(_random_matrix(rng, 40, 1.0), time_limit_s=0.02)
    assert not big.optimal and 0.0 < big.gap < big.cost and big.lower_bound > 0.0


def test_branch_and_bound_beats_greedy_when_greedy_is_wrong():
    # Row sums 1.3, 0.55, 0.6: greedy takes 1 first and pays 0.55 + 0.5 = 1.05;
    # the optimum [2, 1, 0] pays 0.6 + 0.3 = 0.9.
    m = np.array([[0.0, 0.8, 0.5], [0.3, 0.0, 0.25], [0.5, 0.1, 0.0]])
    greedy = reference_order_search.greedy_order(m)
    result = plan_order(m)
    assert greedy[0] == 1 and order_cost(m, greedy) == pytest.approx(1.05)
    assert result.order == [2, 1, 0] and result.cost == pytest.approx(0.9) and result.optimal


def test_anytime_mode_returns_a_valid_permutation_when_out_of_time():
    rng = np.random.default_rng(7)
    m = _random_matrix(rng, 40, 1.0)
    result = plan_order(m, time_limit_s=0.02)
    assert not result.optimal
    assert sorted(result.order) == list(range(40))
    assert result.cost == pytest.approx(order_cost(m, result.order))
    assert result.cost <= order_cost(m, reference_order_search.greedy_order(m)) + 1e-9
    assert result.lower_bound <= result.cost and result.gap == pytest.approx(result.cost - result.lower_bound)


def test_empty_and_single_object():
    assert plan_order(np.zeros((0, 0))).order == []
    one = plan_order(np.array([[0.0, 0.4]]))
    assert one.order == [0] and one.cost == pytest.approx(0.4) and one.optimal


@pytest.mark.parametrize(
    "bad",
    [np.zeros((2, 4)), np.zeros(3), np.array([[0.0, np.nan], [0.0, 0.0]])],
)
def test_bad_matrices_raise_value_error(bad):
    with pytest.raises(ValueError):
        plan_order(bad)


def test_bad_order_and_time_limit_raise_value_error():
    m = np.zeros((3, 3))
    with pytest.raises(ValueError, match="permutation"):
        order_cost(m, [0, 0, 1])
    with pytest.raises(ValueError, match="time_limit_s"):
        plan_order(m, time_limit_s=0.0)


def test_six_objects_are_solved_exactly():
    rng = np.random.default_rng(3)
    m = _random_matrix(rng, 6, 0.5, unknown=True)
    result = plan_order(m)  # speed is measured by core_benchmark, not here
    assert result.optimal and sorted(result.order) == list(range(6))
