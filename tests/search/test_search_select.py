"""The UCB-like macro select rule against hand-computed cases."""

import math

import numpy as np
import pytest

from search.select import select_batch, select_macro, ucb_scores


def test_scores_match_hand_computation():
    values = np.array([0.5, 0.2, 0.9])
    visits = np.array([4, 1, 5])  # sum = 10
    scores = ucb_scores(values, visits, alpha=0.95)
    expected = [
        0.95 * 0.5 + 0.05 * math.sqrt(10 / 4),  # 0.5540569
        0.95 * 0.2 + 0.05 * math.sqrt(10 / 1),  # 0.3481139
        0.95 * 0.9 + 0.05 * math.sqrt(10 / 5),  # 0.9257107
    ]
    np.testing.assert_allclose(scores, expected, rtol=0, atol=1e-12)
    assert select_macro(values, visits, alpha=0.95) == 2
    # With more weight on exploration the rarely visited macro 1 wins:
    # 0.25 + 0.5 * 1.5811 = 1.0406, 0.1 + 0.5 * 3.1623 = 1.6811, 0.45 + 0.5 * 1.4142 = 1.1571.
    assert select_macro(values, visits, alpha=0.5) == 1


def test_alpha_one_is_greedy_and_alpha_zero_is_count_based():
    values = np.array([0.1, 0.7, 0.3])
    visits = np.array([1, 8, 2])
    assert select_macro(values, visits, alpha=1.0) == 1
    assert select_macro(values, visits, alpha=0.0) == 0  # least visited


def test_unvisited_first_lowest_index():
    values = np.array([0.9, -1.0, 5.0, -1.0])
    visits = np.array([3, 0, 0, 2])
    scores = ucb_scores(values, visits, alpha=0.95)
    assert np.isinf(scores[1]) and np.isinf(scores[2])
    assert select_macro(values, visits, alpha=0.95) == 1  # not 2, although its value is higher
    assert select_macro(values, np.zeros(4, dtype=int), alpha=0.95) == 0


def test_ties_go_to_lowest_index():
    assert select_macro(np.array([0.3, 0.3, 0.3]), np.array([2, 2, 2]), alpha=0.95) == 0
    assert select_macro(np.array([0.1, 0.3, 0.3]), np.array([2, 2, 2]), alpha=0.95) == 1


def test_batch_uses_virtual_visits_hand_computed():
    # values [0.1, 0], visits [1, 1], alpha 0.5:
    # 1st: 0.05 + 0.5*sqrt(2)   = 0.757 vs 0.5*sqrt(2) = 0.707  -> 0 (visits [2, 1])
    # 2nd: 0.05 + 0.5*sqrt(3/2) = 0.662 vs 0.5*sqrt(3) = 0.866  -> 1 (visits [2, 2])
    # 3rd: 0.05 + 0.5*sqrt(2)   = 0.757 vs 0.707               -> 0
    got = select_batch(np.array([0.1, 0.0]), np.array([1, 1]), alpha=0.5, k=3)
    assert got.tolist() == [0, 1, 0]
    # From nothing: unvisited 0 then unvisited 1, then ties -> 0, then the bonus -> 1.
    got = select_batch(np.zeros(2), np.zeros(2, dtype=int), alpha=0.5, k=4)
    assert got.tolist() == [0, 1, 0, 1]


def test_batch_does_not_touch_the_callers_visits():
    visits = np.array([1, 1])
    select_batch(np.array([0.1, 0.0]), visits, alpha=0.5, k=5)
    assert visits.tolist() == [1, 1]


def test_batch_with_alpha_zero_equals_sequential_selection():
    rng = np.random.default_rng(0)
    values = rng.uniform(-1, 1, size=5)
    visits = rng.integers(0, 4, size=5)
    sequential, v = [], visits.copy()
    for _ in range(40):
        a = select_macro(values, v, alpha=0.0)
        sequential.append(a)
        v[a] += 1
    assert select_batch(values, visits, alpha=0.0, k=40).tolist() == sequential
    # And k = 1 is select_macro, whatever alpha.
    assert select_batch(values, visits, alpha=0.95, k=1)[0] == select_macro(values, visits, 0.95)


def test_bad_input():
    with pytest.raises(ValueError):
        select_macro(np.zeros(0), np.zeros(0, dtype=int), alpha=0.5)
    with pytest.raises(ValueError):
        ucb_scores(np.zeros(2), np.zeros(3), alpha=0.5)
    with pytest.raises(ValueError):
        select_batch(np.zeros(2), np.zeros(2), alpha=0.5, k=0)
