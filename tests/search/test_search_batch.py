"""Searches side by side (``search.plan_batch``, ``search.run_batch``): each root searched as
``plan`` searches it alone, with the calls of a round merged."""

import dataclasses

import numpy as np
import pytest

from search import Call, SearchConfig, plan, plan_batch, plan_steps, run_batch, run_steps
from search.examples.putting import HeuristicEvaluator, PuttingGame, random_start


def _roots(n, seed=0):
    rng = np.random.default_rng(seed)
    return [random_start(rng, guard_on_line=bool(i % 2)) for i in range(n)]


def _same(a, b):
    assert a.macro_index == b.macro_index
    np.testing.assert_array_equal(a.micro, b.micro)
    assert a.value == b.value
    assert a.num_trials == b.num_trials
    assert a.refreshes == b.refreshes
    assert a.stopped_by == b.stopped_by
    np.testing.assert_array_equal(a.macro_values, b.macro_values)
    np.testing.assert_array_equal(a.visit_counts, b.visit_counts)
    np.testing.assert_array_equal(a.robust_values, b.robust_values)
    np.testing.assert_array_equal(a.tree.child_micro, b.tree.child_micro)


class MergingPutting(PuttingGame):
    """The putting game, declaring that its simulations may be merged; it counts merged
    calls and makes each one as the plain game would (row for row the same outcomes)."""

    merge_key = "putting"

    def __init__(self, log):
        self.log = log
        self.alone = 0  # calls made one by one (a group of one)

    def simulate(self, *args):
        self.alone += 1
        return super().simulate(*args)

    def simulate_noisy(self, *args):
        self.alone += 1
        return super().simulate_noisy(*args)

    def simulate_merged(self, calls):
        self.log.append(len(calls))
        return [getattr(PuttingGame, method)(game, *args) for game, method, args in calls]


class BatchPolicy(HeuristicEvaluator):
    """The putting heuristic with ``policy_batch``; counts q and policy_batch calls."""

    def __init__(self):
        self.q_sizes, self.policy_batches = [], []

    def q(self, states, macros_per_state):
        self.q_sizes.append(len(states))
        return super().q(states, macros_per_state)

    def policy_batch(self, states, macros_per_state):
        self.policy_batches.append(len(states))
        return [self.policy(s, m) for s, m in zip(states, macros_per_state)]


CONFIGS = {
    "paper": SearchConfig(),
    "batched K=8": SearchConfig(batch_size=8, max_steps=30),
    "robust": SearchConfig(batch_size=8, max_steps=30, robust=6, robust_candidates=3),
    "robust across macros": SearchConfig(
        batch_size=8, max_steps=30, robust=4, robust_candidates=2, robust_across_macros=True
    ),
    "robust halving": SearchConfig(
        batch_size=8,
        max_steps=30,
        robust=4,
        robust_candidates=5,
        robust_across_macros=True,
        robust_halving=2,
    ),
    "depth 2": SearchConfig(batch_size=4, max_steps=10, depth=2, depth2_trials=3),
    "capped": SearchConfig(batch_size=8, max_trials=12),
}


@pytest.mark.parametrize("name", list(CONFIGS))
def test_plan_batch_decides_as_plan_does_root_by_root(name):
    config = CONFIGS[name]
    roots = _roots(6)
    game, ev = PuttingGame(), HeuristicEvaluator()
    alone = [plan(game, ev, s, config, rng=100 + i) for i, s in enumerate(roots)]
    together = plan_batch(game, ev, roots, config, rngs=[100 + i for i in range(6)])
    assert len(together) == len(roots)
    for a, b in zip(alone, together):
        _same(a, b)


def test_a_round_is_one_q_call_and_one_merged_simulation_for_every_root():
    roots = _roots(5, seed=1)
    config = SearchConfig(batch_size=8, max_steps=30, robust=4, robust_candidates=2)
    ev = BatchPolicy()
    log = []
    games = [MergingPutting(log) for _ in roots]
    together = plan_batch(games, ev, roots, config, rngs=list(range(5)))
    plain, heuristic = PuttingGame(), HeuristicEvaluator()
    alone = [plan(plain, heuristic, s, config, rng=i) for i, s in enumerate(roots)]
    for a, b in zip(alone, together):
        _same(a, b)
    # The first round asks every root's prior in one q call, the second every policy in one
    # policy_batch call; later rounds merge what the unfinished roots still simulate.
    assert ev.q_sizes[0] == 5
    assert ev.policy_batches == [5]
    assert max(log) == 5
    calls_alone = sum(d.stats.simulate_calls + d.stats.noisy_simulate_calls for d in alone)
    assert len(log) < calls_alone / 2
    # Every simulation made, none twice: merged, or alone where a round had only one.
    assert sum(log) + sum(g.alone for g in games) == calls_alone


def test_games_that_do_not_declare_a_merge_key_are_called_one_by_one():
    roots = _roots(3, seed=2)

    class Counting(PuttingGame):
        calls = 0

        def simulate(self, *a):
            Counting.calls += 1
            return super().simulate(*a)

    config = SearchConfig(batch_size=8, max_steps=20)
    decisions = plan_batch(Counting(), HeuristicEvaluator(), roots, config, rngs=[0, 1, 2])
    assert Counting.calls == sum(d.stats.simulate_calls for d in decisions)


def test_run_batch_keeps_at_most_window_generators_in_flight_and_returns_in_order():
    live, peak = [0], [0]

    def steps(i):
        live[0] += 1
        peak[0] = max(peak[0], live[0])
        total = 0
        for k in range(i % 4 + 1):  # generators of different lengths finish out of order
            total += yield Call(lambda x: x * 2, "__call__", (k,))
        live[0] -= 1
        return i, total

    out = run_batch((steps(i) for i in range(10)), window=3)
    assert out == [(i, sum(2 * k for k in range(i % 4 + 1))) for i in range(10)]
    assert peak[0] == 3


def test_run_steps_is_a_direct_run_of_the_same_search():
    root = _roots(1, seed=3)[0]
    game, ev = PuttingGame(), HeuristicEvaluator()
    config = SearchConfig(batch_size=8, robust=4)
    _same(run_steps(plan_steps(game, ev, root, config, rng=9)), plan(game, ev, root, config, rng=9))


def test_bad_batches_say_what_is_wrong():
    roots = _roots(2)
    game, ev = PuttingGame(), HeuristicEvaluator()
    with pytest.raises(ValueError, match="3 games for 2 states"):
        plan_batch([game] * 3, ev, roots)
    with pytest.raises(ValueError, match="1 rngs for 2 states"):
        plan_batch(game, ev, roots, rngs=[0])
    with pytest.raises(ValueError, match="window must be at least 1"):
        run_batch([], window=0)

    def not_a_call():
        yield "simulate"

    with pytest.raises(TypeError, match="yielded str, not a Call"):
        run_batch([not_a_call()])

    class Short(MergingPutting):
        def simulate_merged(self, calls):
            return super().simulate_merged(calls)[:-1]

    with pytest.raises(ValueError, match="simulate_merged returned 1 results for 2 calls"):
        plan_batch([Short([]), Short([])], ev, roots, SearchConfig(batch_size=4), rngs=[0, 1])


def test_a_config_is_not_changed_by_searching_side_by_side():
    config = SearchConfig(batch_size=8, robust=4)
    before = dataclasses.asdict(config)
    plan_batch(PuttingGame(), HeuristicEvaluator(), _roots(2), config, rngs=[0, 1])
    assert dataclasses.asdict(config) == before


class BestQPutting(HeuristicEvaluator):
    """The putting heuristic with ``best_q`` (its ``max_A Q``); logs which states each method
    was asked about."""

    def __init__(self):
        self.q_states, self.best_q_states = [], []

    def q(self, states, macros_per_state):
        self.q_states += [id(s) for s in states]
        return super().q(states, macros_per_state)

    def best_q(self, states, macros_per_state):
        self.best_q_states += [id(s) for s in states]
        return [float(v.max()) for v in super().q(states, macros_per_state)]


class PuttAgain(PuttingGame):
    """The putting game where a stone that stops short of the target, not lost, may be putted
    again: those shots are not terminal, so the search values their next states."""

    def _as_result(self, state, final, reward):
        next_states, reward, _ = super()._as_result(state, final, reward)
        return next_states, reward, (reward > 0) | (reward <= -1.0)


@pytest.mark.parametrize("name", list(CONFIGS))
def test_an_evaluator_with_best_q_is_asked_q_of_what_needs_each_macro_only(name):
    """Where the search needs only a next state's best value it calls ``best_q``: the same
    decisions as with ``q`` alone (best_q is its max here), alone and side by side; ``q`` is
    asked of the roots, and of next states only where a second-level search ranks their
    macros."""
    config = CONFIGS[name]
    roots = _roots(4, seed=5)
    game = PuttAgain()
    plain = [plan(game, HeuristicEvaluator(), s, config, rng=7 + i) for i, s in enumerate(roots)]
    ev = BestQPutting()
    with_best = [plan(game, ev, s, config, rng=7 + i) for i, s in enumerate(roots)]
    for a, b in zip(plain, with_best):
        _same(a, b)
    assert sum(d.stats.best_q_calls for d in with_best) > 0
    ids = {id(s) for s in roots}
    if config.depth == 1:
        assert set(ev.q_states) == ids  # every q call was a root's
    else:
        assert ids < set(ev.q_states)  # the second level's s' too, never their s''
    assert not ids & set(ev.best_q_states)
    merged = BestQPutting()
    together = plan_batch(game, merged, roots, config, rngs=[7 + i for i in range(4)])
    for a, b in zip(plain, together):
        _same(a, b)


def test_a_bad_best_q_says_what_is_wrong():
    root = _roots(1)[0]

    class Short(HeuristicEvaluator):
        def best_q(self, states, macros_per_state):
            return [0.0] * (len(states) - 1)

    class NaN(HeuristicEvaluator):
        def best_q(self, states, macros_per_state):
            return [float("nan")] * len(states)

    with pytest.raises(ValueError, match=r"evaluator.best_q returned shape \(\d+,\), want"):
        plan(PuttAgain(), Short(), root, SearchConfig(batch_size=8), rng=0)
    with pytest.raises(ValueError, match="evaluator.best_q returned non-finite values"):
        plan(PuttAgain(), NaN(), root, SearchConfig(batch_size=8), rng=0)
