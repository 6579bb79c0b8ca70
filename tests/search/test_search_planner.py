"""plan(): batching, stopping, values, the decision and reproducibility."""

import collections.abc
import dataclasses

import numpy as np
import pytest
from search_testkit import ONE_DIM, CountingEvaluator, MicroHashGame, SequenceGame

from search import RenewalRule, SearchConfig, plan, plan_batch, run_batch
from search.planner import STOPPED_BY_MAX_TRIALS, STOPPED_BY_RENEWAL
from search.renewal import RenewalStep
from search.tree import NO_CHILD, ROOT

SCRIPT = np.random.default_rng(42).uniform(-1.0, 1.0, size=20000)


def _expected_stop(values, config):
    rule = RenewalRule.from_config(config)
    for q in values:
        if rule.update(q) is RenewalStep.STOP:
            return rule.stop_trial, rule.refreshes
    raise AssertionError("script too short")


@pytest.mark.parametrize("max_steps", [20, 200])
def test_k1_and_k64_stop_at_the_same_trial(max_steps):
    stop, refreshes = _expected_stop(SCRIPT, SearchConfig(max_steps=max_steps))
    decisions = {}
    # stop - 1: the stopping trial opens the second batch, so that batch keeps one row.
    for k in (1, 7, 64, stop - 1):
        game = SequenceGame(SCRIPT)
        config = SearchConfig(max_steps=max_steps, batch_size=k)
        d = plan(game, CountingEvaluator(), "s0", config, rng=3)
        decisions[k] = d
        assert d.stopped_by == STOPPED_BY_RENEWAL
        assert d.num_trials == stop
        assert list(d.refreshes) == refreshes
        # Only the trials up to the stop are in the tree; the rest of the batch was dropped.
        assert d.tree.num_children == stop
        np.testing.assert_array_equal(d.trials.value, SCRIPT[:stop])
        assert d.stats.discarded_trials == d.stats.simulated_rows - stop
        assert all(kk == k for _, kk in game.calls)  # one simulate call per batch
    for k in (7, 64, stop - 1):
        # Same seed, same noise stream: the same micros, hence the same decision and tree.
        np.testing.assert_array_equal(decisions[k].trials.micro, decisions[1].trials.micro)
        np.testing.assert_array_equal(decisions[k].micro, decisions[1].micro)
        assert decisions[k].child == decisions[1].child
        assert decisions[k].value == decisions[1].value == SCRIPT[:stop].max()
        for field in ("sub_visits", "sub_value", "sub_best_child", "child_sub", "child_trial"):
            np.testing.assert_array_equal(
                getattr(decisions[k].tree, field), getattr(decisions[1].tree, field), field
            )
    assert decisions[64].stats.discarded_trials > 0


def test_k1_and_k64_agree_across_macros_when_selection_ignores_values():
    # With alpha = 0 the select rule only looks at visits, so virtual visits reproduce the
    # sequential choices exactly, and the micro-determined rewards make the runs identical.
    config = SearchConfig(alpha=0.0, max_steps=60)
    one = plan(MicroHashGame(4), CountingEvaluator(dim=2), "s0", config, rng=11)
    many_game = MicroHashGame(4)
    many = plan(
        many_game,
        CountingEvaluator(dim=2),
        "s0",
        dataclasses.replace(config, batch_size=64),
        rng=11,
    )
    assert one.num_trials == many.num_trials and one.refreshes == many.refreshes
    np.testing.assert_array_equal(one.trials.macro_index, many.trials.macro_index)
    np.testing.assert_array_equal(one.trials.micro, many.trials.micro)
    assert (one.macro_index, one.child) == (many.macro_index, many.child)
    np.testing.assert_array_equal(one.micro, many.micro)
    # Grouping: a batch of 64 over 4 macros is 4 simulate calls, one per macro.
    first_batch = many_game.calls[:4]
    assert sorted(m for m, _ in first_batch) == [0, 1, 2, 3]
    assert sum(k for _, k in first_batch) == 64


def test_one_simulate_call_per_macro_in_each_batch():
    game = MicroHashGame(3)
    d = plan(game, CountingEvaluator(dim=2), "s0", SearchConfig(batch_size=32, max_steps=40), rng=0)
    assert d.stats.simulate_calls == len(game.calls)
    # Split the call log into batches of 32 rows: inside one, every macro appears once.
    rows, batch_macros = 0, []
    for macro, k in game.calls:
        batch_macros.append(macro)
        rows += k
        if rows % 32 == 0:
            assert len(batch_macros) == len(set(batch_macros))
            assert batch_macros == sorted(batch_macros)  # ascending macro index
            batch_macros = []
    assert rows == 32 * d.stats.batches


class _BatchHashGame(MicroHashGame):
    """MicroHashGame that can also play a mixed-macro batch in one call."""

    def __init__(self, num_macros=3):
        super().__init__(num_macros)
        self.batch_calls = []

    def simulate_batch(self, state, macros, micros):
        self.batch_calls.append(len(micros))
        shift = 3.0 * np.asarray(macros, dtype=float)
        reward = np.tanh(np.sin(7.0 * micros[:, 0] + shift) + np.cos(5.0 * micros[:, 1]))
        nxt = [(m, tuple(u)) for m, u in zip(macros, micros)]
        return nxt, reward, np.ones(len(micros), dtype=bool)


@pytest.mark.parametrize("k", [1, 7, 32])
def test_simulate_batch_is_one_call_per_batch_and_changes_no_decision(k):
    config = SearchConfig(batch_size=k, max_steps=40)
    per_macro = plan(MicroHashGame(3), CountingEvaluator(dim=2), "s0", config, rng=3)
    game = _BatchHashGame(3)
    batched = plan(game, CountingEvaluator(dim=2), "s0", config, rng=3)
    assert game.calls == []  # simulate itself is never called
    assert game.batch_calls == [k] * batched.stats.batches
    assert batched.stats.simulate_calls == batched.stats.batches
    assert batched.num_trials == per_macro.num_trials
    np.testing.assert_array_equal(batched.trials.micro, per_macro.trials.micro)
    np.testing.assert_array_equal(batched.trials.value, per_macro.trials.value)
    assert batched.macro_index == per_macro.macro_index
    np.testing.assert_array_equal(batched.micro, per_macro.micro)


def test_simulate_batch_output_is_checked():
    class Short(_BatchHashGame):
        def simulate_batch(self, state, macros, micros):
            nxt, r, t = super().simulate_batch(state, macros, micros)
            return nxt[:-1], r[:-1], t[:-1]

    with pytest.raises(ValueError, match="simulate_batch") as e:
        plan(Short(3), CountingEvaluator(dim=2), "s0", SearchConfig(batch_size=4), rng=0)
    # What came back, and what should have.
    assert "returned 3 states, rewards (3,) and terminal (3,)" in str(e.value)
    assert "should return 4 states, rewards (4,) and terminal (4,)" in str(e.value)


@pytest.mark.parametrize("k", [1, 4])
@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_a_non_finite_reward_is_reported(k, bad):
    class Bad(_BatchHashGame):
        def simulate_batch(self, state, macros, micros):
            nxt, r, t = super().simulate_batch(state, macros, micros)
            r = np.array(r, dtype=float)
            r[-1] = bad
            return nxt, r, t

    with pytest.raises(ValueError, match="non-finite rewards"):
        plan(Bad(3), CountingEvaluator(dim=2), "s0", SearchConfig(batch_size=k), rng=0)


class _ContinuationGame:
    """Macro 0 ends the game (reward 0.3); macro 1 does not (reward 0.1, state 'mid');
    macro 2 reaches a non-terminal state without macros (reward 0.2, state 'dead')."""

    micro_space = ONE_DIM

    def macros(self, state):
        return () if state == "dead" else (0, 1, 2)

    def simulate(self, state, macro, micros):
        k = len(micros)
        reward = {0: 0.3, 1: 0.1, 2: 0.2}[macro]
        nxt = {0: "end", 1: "mid", 2: "dead"}[macro]
        return [nxt] * k, np.full(k, reward), np.full(k, macro == 0)


@pytest.mark.parametrize("k", [1, 3])
def test_terminal_trials_have_no_continuation(k):
    # Q('mid', .) differs by macro: the continuation is its max, 0.9.
    evaluator = CountingEvaluator(q_table={"end": 5.0, "mid": [0.2, 0.9, 0.4], "dead": 5.0})
    config = SearchConfig(max_steps=5, gamma=0.9, batch_size=k)
    d = plan(_ContinuationGame(), evaluator, "s0", config, rng=0)
    trials = d.trials
    for macro, value in ((0, 0.3), (1, 0.1 + 0.9 * 0.9), (2, 0.2)):
        rows = trials.macro_index == macro
        np.testing.assert_allclose(trials.value[rows], value)
        # The tree keeps each trial's own reward and terminal flag, not its value.
        assert np.all(trials.reward[rows] == {0: 0.3, 1: 0.1, 2: 0.2}[macro])
        assert np.all(trials.terminal[rows] == (macro == 0))
    # The evaluator was never asked about a terminal state or a state without macros.
    asked = {s for call in evaluator.q_calls[1:] for s in call}
    assert asked == {"mid"}
    assert evaluator.q_calls[0] == ["s0"]
    # The best is macro 1 through its continuation value 0.91 > 0.3.
    assert d.macro_index == 1 and d.value == pytest.approx(0.91)


def test_terminal_trials_have_no_continuation_at_depth_two():
    # The second level searches from 'mid' only; a terminal trial (macro 0) or one reaching a
    # state without macros (macro 2) is worth its reward alone, though the evaluator would
    # rate 'end' and 'dead' at 5.
    evaluator = CountingEvaluator(q_table={"end": 5.0, "mid": 0.9, "dead": 5.0})
    config = SearchConfig(max_steps=5, gamma=0.9, depth=2, depth2_trials=4, batch_size=4)
    d = plan(_ContinuationGame(), evaluator, "s0", config, rng=0)
    trials = d.trials
    for macro, value in ((0, 0.3), (2, 0.2)):
        assert np.all(trials.value[trials.macro_index == macro] == value)
    assert np.all(trials.value[trials.macro_index == 1] > 0.1)  # 'mid' has a continuation


def test_evaluator_is_batched_over_the_next_states_of_a_batch():
    evaluator = CountingEvaluator(q_table={"mid": 0.9})
    d = plan(_ContinuationGame(), evaluator, "s0", SearchConfig(batch_size=16), rng=0)
    # One call for the root, then at most one per batch.
    assert d.stats.q_calls == len(evaluator.q_calls) <= 1 + d.stats.batches
    assert max(len(call) for call in evaluator.q_calls[1:]) > 1


class _LazyMacros(collections.abc.Sequence):
    """A game's Omega(s') that counts how often its items are read (len is free)."""

    reads = 0

    def __len__(self):
        return 3

    def __getitem__(self, i):
        _LazyMacros.reads += 1
        return (0, 1, 2)[i]


class _LazyNextGame(_ContinuationGame):
    """_ContinuationGame whose 'mid' macros are lazy, or a generator when ``gen``."""

    def __init__(self, gen=False):
        self.gen = gen

    def macros(self, state):
        if state == "mid":
            return (m for m in (0, 1, 2)) if self.gen else _LazyMacros()
        return super().macros(state)


def test_next_state_macros_are_passed_on_unread():
    # A lazy sequence of Omega(s') reaches the evaluator as it is: an evaluator that needs only
    # its length (nine-ball's reads difficulties) makes the search read no item. A game whose
    # macros are a one-shot iterable is still served.
    _LazyMacros.reads = 0
    evaluator = CountingEvaluator(q_table={"mid": 0.9})
    d = plan(_LazyNextGame(), evaluator, "s0", SearchConfig(max_steps=5, batch_size=4), rng=0)
    assert d.macro_index == 1 and _LazyMacros.reads == 0
    assert d.value == pytest.approx(0.1 + 0.95 * 0.9)
    d2 = plan(
        _LazyNextGame(gen=True), evaluator, "s0", SearchConfig(max_steps=5, batch_size=4), rng=0
    )
    assert d2.macro_index == 1 and d2.value == d.value


def test_sub_node_values_are_the_max_of_their_children_and_the_decision_is_argmax():
    game = MicroHashGame(5)
    d = plan(game, CountingEvaluator(default=-0.5, dim=2), "s0", SearchConfig(max_steps=30), rng=5)
    tree = d.tree
    for a, sub in enumerate(tree.subs_of(ROOT)):
        kids = tree.children_of(int(sub))
        assert len(kids) == d.visit_counts[a] > 0
        assert d.macro_values[a] == tree.child_value[kids].max()
    assert d.macro_index == int(np.argmax(d.macro_values))
    best_kids = tree.children_of(int(tree.subs_of(ROOT)[d.macro_index]))
    assert d.child == best_kids[np.argmax(tree.child_value[best_kids])]
    np.testing.assert_array_equal(d.micro, tree.child_micro[d.child])
    assert d.value == d.macro_values.max() == d.trials.value.max()
    assert d.reward == tree.child_reward[d.child] and d.terminal
    assert d.next_state == tree.child_next_state[d.child]
    assert d.macro == game.macros("s0")[d.macro_index]


def test_micros_are_clipped_to_the_bounds():
    evaluator = CountingEvaluator(means={"only": [0.95]})
    d = plan(SequenceGame(SCRIPT), evaluator, "s0", SearchConfig(max_steps=50), rng=1)
    assert d.trials.micro.max() == 1.0  # many proposals above the bound, clipped to it
    assert d.trials.micro.min() >= -1.0
    x = np.array([[-3.0], [0.5], [2.0]])
    np.testing.assert_array_equal(ONE_DIM.clip(x), [[-1.0], [0.5], [1.0]])
    assert x[0, 0] == -3.0  # a new array by default ...
    assert ONE_DIM.clip(x, out=x) is x and x[2, 0] == 1.0  # ... or in place


def test_unvisited_macro_keeps_its_prior_and_a_star_without_child_plays_the_policy():
    evaluator = CountingEvaluator(means={0: [0.1, 0.1], 1: [0.2, 0.2], 2: [3.0, -3.0]})
    evaluator.q = lambda states, macros: [np.array([0.0, -0.2, 0.9])] * len(states)
    d = plan(MicroHashGame(3), evaluator, "s0", SearchConfig(max_trials=2), rng=0)
    assert d.stopped_by == STOPPED_BY_MAX_TRIALS and d.num_trials == 2
    assert d.stats.simulated_rows == 2
    assert d.visit_counts.tolist() == [1, 1, 0]
    assert d.macro_values[2] == 0.9  # the prior, no child yet
    assert d.macro_index == 2 and d.child == NO_CHILD
    np.testing.assert_array_equal(d.micro, [1.0, -1.0])  # pi clipped to the bounds
    assert np.isnan(d.reward) and d.next_state is None


def test_same_seed_same_decision_other_seed_other_trials():
    config = SearchConfig(max_steps=40, batch_size=4)

    def run(seed):
        return plan(MicroHashGame(3), CountingEvaluator(dim=2), "s0", config, rng=seed)

    a, b, c = run(123), run(123), run(124)
    np.testing.assert_array_equal(a.trials.micro, b.trials.micro)
    np.testing.assert_array_equal(a.micro, b.micro)
    assert (a.macro_index, a.num_trials, a.refreshes) == (b.macro_index, b.num_trials, b.refreshes)
    assert not np.array_equal(a.trials.micro[:5], c.trials.micro[:5])
    # A Generator works too and is reproducible from its own seed.
    g1 = plan(
        MicroHashGame(3), CountingEvaluator(dim=2), "s0", config, rng=np.random.default_rng(9)
    )
    g2 = plan(
        MicroHashGame(3), CountingEvaluator(dim=2), "s0", config, rng=np.random.default_rng(9)
    )
    np.testing.assert_array_equal(g1.trials.micro, g2.trials.micro)


def test_the_papers_defaults():
    config = SearchConfig()
    assert (config.alpha, config.gamma, config.max_steps, config.t_multiplier) == (
        0.95,
        0.95,
        200,
        2.0,
    )
    assert (config.batch_size, config.q_star_init, config.max_trials) == (1, -1.0, None)
    assert (config.robust, config.depth, config.stopping) == (0, 1, "ttest")
    for bad in (
        dict(alpha=1.5),
        dict(batch_size=0),
        dict(depth=3),
        dict(stopping="bayes"),
        dict(robust=-1),
        dict(max_trials=0),
        dict(anytime_alpha=1.0),
    ):
        with pytest.raises(ValueError):
            SearchConfig(**bad)


@pytest.mark.parametrize(
    "bad, says",
    [
        (dict(batch_size=2.5), "batch_size must be an integer, not 2.5"),
        (dict(max_trials=3.5), "max_trials must be an integer or None, not 3.5"),
        (dict(robust=2.5), "robust must be an integer"),
        (dict(robust_halving=1.5), "robust_halving must be an integer"),
        (dict(max_steps=10.5), "max_steps must be an integer"),
        (dict(depth2_trials=True), "depth2_trials must be an integer, not True"),
        (dict(alpha="0.9"), "alpha must be a number, not '0.9'"),
        (dict(gamma=None), "gamma must be a number, not None"),
        (dict(mean_first="no"), "mean_first must be True or False, not 'no'"),
        (dict(robust_across_macros=1), "robust_across_macros must be True or False"),
        (dict(stopping=None), "stopping must be a string"),
    ],
)
def test_a_config_of_the_wrong_type_is_refused_naming_the_field(bad, says):
    with pytest.raises(TypeError, match=f"SearchConfig.{says}"):
        SearchConfig(**bad)


def test_numpy_numbers_and_flags_are_taken():
    config = SearchConfig(batch_size=np.int64(4), alpha=np.float32(0.9), mean_first=np.bool_(1))
    d = plan(SequenceGame(SCRIPT), CountingEvaluator(), "s0", config, rng=0)
    assert d.num_trials > 0
    with pytest.raises(TypeError, match="max_steps must be an integer, not inf"):
        SearchConfig(max_steps=float("inf"))
    with pytest.raises(ValueError, match="t_multiplier must be finite"):
        SearchConfig(t_multiplier=float("nan"))
    with pytest.raises(ValueError, match="q_star_init must be finite"):
        SearchConfig(q_star_init=float("-inf"))
    with pytest.raises(ValueError, match="t_multiplier must be >= 0"):
        SearchConfig(t_multiplier=-1.0)


def test_misused_entry_points_say_what_they_take():
    game, ev = SequenceGame(SCRIPT), CountingEvaluator()
    with pytest.raises(TypeError, match=r"config must be a search.SearchConfig .* not dict"):
        plan(game, ev, "s0", {"batch_size": 4}, rng=0)
    with pytest.raises(TypeError, match="rng must be a seed .* not -1"):
        plan(game, ev, "s0", rng=-1)
    with pytest.raises(TypeError, match="rng must be a seed .* not 2.5"):
        plan(game, ev, "s0", rng=2.5)
    with pytest.raises(TypeError, match=r"rngs \(a sequence\), not int"):
        plan_batch(game, ev, ["s0", "s1"], rngs=0)
    with pytest.raises(TypeError, match="sequence of states, not int"):
        plan_batch(game, ev, 2, rngs=[0])
    with pytest.raises(TypeError, match=r"search generators \(search.plan_steps"):
        run_batch([plan(SequenceGame(SCRIPT), ev, "s0", rng=0)])
    with pytest.raises(TypeError, match="micro_space must be a search.MicroSpace"):
        plan(object(), ev, "s0", rng=0)


def test_a_seed_sequence_gives_the_same_decision_each_time_and_is_left_as_given():
    ss = np.random.SeedSequence(77)
    config = SearchConfig(max_steps=40, batch_size=4)
    a = plan(MicroHashGame(3), CountingEvaluator(dim=2), "s0", config, rng=ss)
    b = plan(MicroHashGame(3), CountingEvaluator(dim=2), "s0", config, rng=ss)
    c = plan(MicroHashGame(3), CountingEvaluator(dim=2), "s0", config, rng=77)
    assert ss.n_children_spawned == 0
    np.testing.assert_array_equal(a.trials.micro, b.trials.micro)
    np.testing.assert_array_equal(a.trials.micro, c.trials.micro)  # as its own seed gives


class _TwoTupleGame(SequenceGame):
    def simulate(self, state, macro, micros):
        states, rewards, _ = super().simulate(state, macro, micros)
        return states, rewards


class _OneStateGame(SequenceGame):
    def simulate(self, state, macro, micros):
        _, rewards, terminal = super().simulate(state, macro, micros)
        return 7, rewards, terminal


def test_a_simulate_of_the_wrong_shape_is_named():
    ev = CountingEvaluator()
    with pytest.raises(TypeError, match=r"game.simulate must return \(next_states, rewards, "):
        plan(_TwoTupleGame(SCRIPT), ev, "s0", rng=0)
    with pytest.raises(TypeError, match="game.simulate must return a sequence of 1 next states"):
        plan(_OneStateGame(SCRIPT), ev, "s0", rng=0)


class _BrokenGame(SequenceGame):
    def simulate(self, state, macro, micros):
        states, rewards, terminal = super().simulate(state, macro, micros)
        return states[:-1], rewards, terminal


def test_bad_game_or_evaluator_output_is_reported():
    with pytest.raises(ValueError, match="empty"):
        plan(SequenceGame(SCRIPT, macros=()), CountingEvaluator(), "s0", rng=0)
    with pytest.raises(ValueError, match="simulate"):
        plan(_BrokenGame(SCRIPT), CountingEvaluator(), "s0", rng=0)
    bad_q = CountingEvaluator()
    bad_q.q = lambda states, macros: [np.zeros(2) for _ in states]
    with pytest.raises(ValueError, match="evaluator.q"):
        plan(SequenceGame(SCRIPT), bad_q, "s0", rng=0)
    bad_pi = CountingEvaluator(dim=2)
    with pytest.raises(ValueError, match="policy"):
        plan(SequenceGame(SCRIPT), bad_pi, "s0", rng=0)


def test_the_noise_stream_is_the_generators_own_sequence_however_chunked():
    from search.planner import _NormalStream

    stream = _NormalStream(np.random.default_rng(9), 5, block=16)
    chunks = [stream.take(k) for k in (1, 3, 16, 40, 1, 7)]
    np.testing.assert_array_equal(
        np.concatenate(chunks), np.random.default_rng(9).standard_normal((68, 5))
    )
