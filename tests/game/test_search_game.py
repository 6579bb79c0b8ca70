"""The nine-ball MacroGame (ninepool_ti.game.search_game): mixed-macro batches, the vectorised
referee on real shots, and that batching never changes what the planner decides."""

import numpy as np
import pytest
from helpers import random_micros

from ninepool_ti import make_table
from ninepool_ti.game import HeuristicEvaluator, rules
from ninepool_ti.game.runout import random_break
from ninepool_ti.game.search_game import NineBall
from search import BatchMacroGame, NoisyMacroGame, SearchConfig, plan

T = make_table("9ft")


@pytest.fixture(scope="module")
def state():
    g = 0
    while True:  # the first post-break position with the cue ball up and 3+ macros
        s, _ = random_break(np.random.default_rng([5, g]), T)
        g += 1
        game = NineBall(T)
        root = game.root(s.balls, s.on_table)
        if s.on_table[0] and s.ball_on > 0 and len(game.macros(root)) >= 3:
            return root


def _same(a, b):
    np.testing.assert_array_equal(a[1], b[1])
    np.testing.assert_array_equal(a[2], b[2])
    for x, y in zip(a[0], b[0]):
        np.testing.assert_array_equal(x.balls, y.balls)
        np.testing.assert_array_equal(x.on_table, y.on_table)
        assert (x.omega is None) == (y.omega is None)
        if x.omega is not None:
            assert [m.name for m in x.omega] == [m.name for m in y.omega]


def test_a_mixed_batch_is_the_per_macro_calls_row_by_row(state):
    game = NineBall(T)
    assert isinstance(game, BatchMacroGame) and isinstance(game, NoisyMacroGame)
    om = game.macros(state)[:3]
    micros = random_micros(30, 0)
    owner = np.arange(30) % 3
    mixed = game.simulate_batch(state, [om[i] for i in owner], micros)
    for i in range(3):
        rows = np.nonzero(owner == i)[0]
        alone = game.simulate(state, om[i], micros[rows])
        _same(
            ([mixed[0][r] for r in rows], mixed[1][rows], mixed[2][rows]),
            alone,
        )
    assert game.shots_simulated == 60


def test_rewards_are_the_referees_on_simulated_shots(state):
    from ninepool_ti.game.search_game import micros_to_actions
    from ninepool_ti.physics.shots import simulate_shots

    game = NineBall(T)
    om = game.macros(state)
    k = 256
    owner = np.arange(k) % len(om)
    micros = random_micros(k, 1)
    acts = micros_to_actions([om[i] for i in owner], micros)
    on = np.repeat(state.on_table[None], k, 0)
    res = simulate_shots(np.repeat(state.balls[None], k, 0), on, acts, table=T)
    verdicts = rules.judge_batch(res, on)
    _, rewards, terminal = game.simulate_batch(state, [om[i] for i in owner], micros)
    np.testing.assert_array_equal(rewards, [rules.reward(v) for v in verdicts])
    np.testing.assert_array_equal(terminal, [not v.continues for v in verdicts])
    assert (rewards == 0).any() and (rewards == -1).any()  # pots and misses both occur


def test_noisy_batches_are_a_function_of_the_seed(state):
    game = NineBall(T, noise="fastfiz")
    om = game.macros(state)[:2]
    rows = [om[0], om[1]] * 8
    micros = random_micros(16, 2)
    a = game.simulate_noisy_batch(state, rows, micros, seed=11)
    b = game.simulate_noisy_batch(state, rows, micros, seed=11)
    c = game.simulate_noisy_batch(state, rows, micros, seed=12)
    _same(a, b)
    assert not all(np.array_equal(x.balls, y.balls) for x, y in zip(a[0], c[0]))


class _PerMacroOnly:
    """NineBall with simulate_batch hidden: the planner falls back to one call per macro."""

    def __init__(self, game):
        self._g = game
        self.micro_space = game.micro_space

    def macros(self, s):
        return self._g.macros(s)

    def simulate(self, s, m, u):
        return self._g.simulate(s, m, u)


def test_plan_is_the_same_with_or_without_simulate_batch(state):
    config = SearchConfig(batch_size=16, max_steps=30)
    fresh = lambda: NineBall(T).root(state.balls, state.on_table)  # noqa: E731
    game = NineBall(T)
    batched = plan(game, HeuristicEvaluator(), fresh(), config, rng=4)
    grouped = plan(_PerMacroOnly(NineBall(T)), HeuristicEvaluator(), fresh(), config, rng=4)
    assert batched.stats.simulate_calls == batched.stats.batches
    assert grouped.stats.simulate_calls > grouped.stats.batches
    assert batched.num_trials == grouped.num_trials
    np.testing.assert_array_equal(batched.trials.value, grouped.trials.value)
    assert batched.macro_index == grouped.macro_index
    np.testing.assert_array_equal(batched.micro, grouped.micro)
